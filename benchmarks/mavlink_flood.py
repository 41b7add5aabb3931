"""Does a MAVLink flood starve the physics? Figures in one run (prints them; asserts nothing).

The simulator runs paced at ``--speed`` (camera off) on its own thread while a separate process
floods its API link with valid MAVLink packets (PARAM_REQUEST_READ: each one parsed, handled and
answered) as fast as it can. Three phases of ``--seconds`` each, in the same run:

1. no flood: the baseline speed (simulated seconds per wall second);
2. flood, link budgeted (``MavlinkConfig.link_wall_share``: ``--share``, default the config's);
3. flood, unbudgeted (``link_wall_share=None``: only the 256-datagram count bound, as before
   issue 11), for comparison.

Printed per phase: the achieved speed as a ratio of the baseline, the flood rate (datagrams per
second sent), how many the vehicle handled, the process's CPU seconds per wall second, and the
wall share spent in incoming MAVLink (preemption on a loaded machine counts there too). The machine is shared and noisy:
compare ratios, and read them with the load average printed beside them.

    nice -n 10 python benchmarks/mavlink_flood.py [--seconds 10] [--speed 1]
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time

_SENDER = """
import socket, sys, time
from pymavlink.dialects.v20 import common as mavlink2
mav = mavlink2.MAVLink(None, srcSystem=77, srcComponent=1)
packet = bytes(mav.param_request_read_encode(1, 1, b"MIS_TAKEOFF_ALT", -1).pack(mav))
target, until = ("127.0.0.1", int(sys.argv[1])), time.monotonic() + float(sys.argv[2])
sent = 0
with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
    while time.monotonic() < until:
        for _ in range(100):
            sock.sendto(packet, target)
        sent += 100
print(sent)
"""


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def phase(speed: float, seconds: float, *, flood: bool, share: float | None) -> dict[str, float]:
    from uasnav.sim.mavlink_endpoint import MavlinkConfig
    from uasnav.sim.simulator import SimConfig, Simulator

    mavlink = MavlinkConfig(
        api_local_port=0,
        api_remote_port=_free_port(),
        gcs_local_port=0,
        gcs_remote_port=_free_port(),
        link_wall_share=share,
    )
    config = SimConfig(mavlink=mavlink, camera=False, speed_factor=speed)
    with Simulator(config) as sim:
        assert sim.endpoint is not None
        sim.start()
        time.sleep(1.0)  # settle
        link = sim.endpoint.stats.links["api"]
        received0 = link.datagrams_received
        link_wall0 = sim.endpoint.stats.incoming_wall_s
        sim0, wall0, cpu0 = sim.time_s, time.monotonic(), time.process_time()
        sender = None
        if flood:
            sender = subprocess.Popen(
                [sys.executable, "-c", _SENDER, str(sim.endpoint.api_port), str(seconds)],
                stdout=subprocess.PIPE,
                text=True,
            )
            sent = int(sender.communicate(timeout=seconds + 60)[0].strip() or 0)
        else:
            time.sleep(seconds)
            sent = 0
        wall = time.monotonic() - wall0
        cpu = time.process_time() - cpu0
        advanced = sim.time_s - sim0
        received = link.datagrams_received - received0
        exhausted = sim.endpoint.stats.budget_exhausted
    return {
        "speed": advanced / wall,
        "sent_per_s": sent / wall,
        "handled_per_s": received / wall,
        "handled_share": received / sent if sent else float("nan"),
        "budget_exhausted": float(exhausted),
        "cpu_share": cpu / wall,
        "link_share": (sim.endpoint.stats.incoming_wall_s - link_wall0) / wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=10.0, help="wall seconds per phase")
    parser.add_argument("--speed", type=float, default=1.0, help="simulator speed factor")
    parser.add_argument("--share", type=float, default=None, help="link_wall_share (default: the config's)")
    args = parser.parse_args()
    print(f"load average before: {', '.join(f'{v:.2f}' for v in os.getloadavg())}; speed x{args.speed:g}")
    from uasnav.sim.mavlink_endpoint import MavlinkConfig

    share = args.share if args.share is not None else MavlinkConfig().link_wall_share
    base = phase(args.speed, args.seconds, flood=False, share=share)
    budgeted = phase(args.speed, args.seconds, flood=True, share=share)
    unbudgeted = phase(args.speed, args.seconds, flood=True, share=None)
    print(
        f"{'phase':34s} {'sim/wall':>9s} {'vs base':>8s} {'flood/s':>9s} {'handled/s':>10s} {'handled':>8s}"
        f" {'CPU/wall':>9s} {'link/wall':>9s}"
    )
    for name, figures in (
        ("no flood (baseline)", base),
        (f"flood, link budget {share:g} of a cycle", budgeted),
        ("flood, unbudgeted (before)", unbudgeted),
    ):
        print(
            f"{name:34s} {figures['speed']:9.3f} {figures['speed'] / base['speed']:8.3f} "
            f"{figures['sent_per_s']:9.0f} {figures['handled_per_s']:10.0f} "
            f"{figures['handled_share']:8.1%} {figures['cpu_share']:9.2f} {figures['link_share']:9.2f}"
        )
    print(f"budget cut reads short in {budgeted['budget_exhausted']:.0f} cycles of the budgeted flood")
    print(f"load average after: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
