"""A MAVLink flood must not starve the physics (issue 11, #13).

The endpoint spends at most a wall-time budget per control cycle on incoming traffic (a share of
the cycle's wall period when paced); what it does not read waits in, and overflows from, the
kernel's socket buffer. Judged in counted terms with a deterministic cost per message (a fake
wall clock), and in simulated terms against a real flood, relative to a baseline of the same run.
Figures: ``benchmarks/mavlink_flood.py``.
"""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2
from sitl_support import free_udp_port, running_sim

from uasnav.sim.mavlink_endpoint import MavlinkConfig
from uasnav.sim.simulator import SimConfig, Simulator

COST_S = 0.001  # wall time each handled message "costs" under the fake clock
FLOOD = 200  # datagrams queued (the kernel's default UDP buffer holds 256 this small)


def _flood_packet() -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=77, srcComponent=1)
    return bytes(mav.param_request_read_encode(1, 1, b"MIS_TAKEOFF_ALT", -1).pack(mav))


def _arm_packet() -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
    return bytes(mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav))


def test_link_budget_bounds_each_cycle_and_commands_behind_a_flood_still_run() -> None:
    config = SimConfig(
        camera=False,
        mavlink=MavlinkConfig(api_local_port=0, api_remote_port=free_udp_port(), gcs_enabled=False),
    )
    with Simulator(config) as sim, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
        endpoint = sim.endpoint
        assert endpoint is not None
        attacker.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        now = [0.0]
        endpoint.wall_clock = lambda: now[0]
        real_handle = endpoint._handle

        def costly(entry, msg, address):  # every message costs COST_S of (fake) wall time
            now[0] += COST_S
            real_handle(entry, msg, address)

        endpoint._handle = costly  # type: ignore[method-assign]
        target = ("127.0.0.1", endpoint.api_port)
        packet = _flood_packet()
        for _ in range(FLOOD):
            attacker.sendto(packet, target)
        attacker.sendto(_arm_packet(), target)  # a real command, behind the whole flood
        time.sleep(0.2)  # let the kernel deliver (loopback: microseconds)
        link = endpoint.stats.links["api"]
        budget_s = 0.25 / 60.0  # a share of a 60 Hz cycle (a larger one than the default: more per cycle)
        sim._link_budget_s = lambda: budget_s  # type: ignore[method-assign]  # as when paced at x1
        per_cycle: list[int] = []
        for _ in range(FLOOD + 1):  # bounded: at least one message a cycle
            before = link.messages_received
            sim.step()  # services the link (within the budget), then one physics cycle
            per_cycle.append(link.messages_received - before)
            if sim.commander.armed:
                break
        assert sim.commander.armed, "the command behind the flood was never handled"
        # Counted: no cycle handled more than its budget allows (plus the one datagram in flight).
        assert max(per_cycle) <= math.floor(budget_s / COST_S) + 1
        assert min(per_cycle) >= 1  # and every cycle made progress on the queue
        assert sum(per_cycle) == FLOOD + 1  # all of it, in order, the command last
        assert endpoint.stats.budget_exhausted >= len(per_cycle) - 1
        assert sim.cycles == len(per_cycle)  # the physics advanced every cycle, none skipped
        assert sim.time_s == pytest.approx(len(per_cycle) / 60.0)
        # Unbudgeted (lockstep, or link_wall_share=None): one poll takes all of a burst.
        for _ in range(250):
            attacker.sendto(packet, target)
        time.sleep(0.2)
        before, started = link.messages_received, now[0]
        endpoint.handle_incoming(link_time_s=sim.time_s)
        assert link.messages_received - before == 250
        assert now[0] - started == pytest.approx(250 * COST_S)  # 60 cycles' worth of budget in one


def test_a_flood_on_one_link_does_not_lock_out_the_other() -> None:
    config = SimConfig(
        camera=False,
        mavlink=MavlinkConfig(
            api_local_port=0,
            api_remote_port=free_udp_port(),
            gcs_local_port=0,
            gcs_remote_port=free_udp_port(),
        ),
    )
    with Simulator(config) as sim, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        endpoint = sim.endpoint
        assert endpoint is not None and endpoint.gcs_port is not None
        now = [0.0]
        endpoint.wall_clock = lambda: now[0]
        real_handle = endpoint._handle

        def costly(entry, msg, address):
            now[0] += COST_S
            real_handle(entry, msg, address)

        endpoint._handle = costly  # type: ignore[method-assign]
        for _ in range(FLOOD):
            sender.sendto(_flood_packet(), ("127.0.0.1", endpoint.api_port))
        sender.sendto(_arm_packet(), ("127.0.0.1", endpoint.gcs_port))  # the ground station's command
        time.sleep(0.2)
        sim._link_budget_s = lambda: 3 * COST_S  # type: ignore[method-assign]
        sim.step()  # one cycle: the links are read in turns, one datagram each
        assert sim.commander.armed, "a flood on the API link locked the GCS link out"
        assert endpoint.stats.links["api"].messages_received <= 3


def test_paced_simulator_budgets_a_share_of_each_cycle() -> None:
    with running_sim(speed_factor=2.0) as sim:
        share = sim.config.mavlink.link_wall_share
        assert share is not None and sim._link_budget_s() == pytest.approx(share / (60.0 * 2.0))
    with Simulator(
        SimConfig(camera=False, mavlink=MavlinkConfig(api_local_port=0, gcs_enabled=False))
    ) as sim:
        assert sim._link_budget_s() is None  # lockstep: simulated time does not depend on the wall
    with pytest.raises(ValueError, match="link_wall_share"):  # pydantic wraps the ConfigError
        MavlinkConfig(link_wall_share=0.0)


_SENDER = """
import socket, sys, time
packet, target = bytes.fromhex(sys.argv[1]), ("127.0.0.1", int(sys.argv[2]))
until, sent = time.monotonic() + float(sys.argv[3]), 0
with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
    while sent < 400_000 and time.monotonic() < until:  # bounded in count and time
        sock.sendto(packet, target)
        sent += 1
print(sent)
"""


def _speed_over(sim: Simulator, seconds: float, sender: subprocess.Popen[str] | None = None) -> float:
    start_sim, start_wall = sim.time_s, time.monotonic()
    if sender is None:
        time.sleep(seconds)
    else:
        sender.communicate(timeout=seconds + 60)
    return (sim.time_s - start_sim) / (time.monotonic() - start_wall)


@pytest.mark.sitl
def test_physics_keeps_advancing_under_a_real_flood() -> None:
    """Simulated seconds per wall second during a flood, against the same run's baseline.

    At ``--speed 1`` the budgeted loop still sleeps between cycles, so the scheduler serves it
    even on a loaded machine: 1.00 of the baseline with the budget, 0.45-0.71 without it, at load
    7-10 (``benchmarks/mavlink_flood.py``); beside 4 busy processes the budget still keeps it
    above 0.7 (``make test-loaded``), which the unbudgeted loop does not reach.
    """
    with running_sim(speed_factor=1.0) as sim:
        assert sim.endpoint is not None
        time.sleep(0.5)
        baseline = _speed_over(sim, 2.0)
        sender = subprocess.Popen(
            [sys.executable, "-c", _SENDER, _flood_packet().hex(), str(sim.endpoint.api_port), "3.0"],
            stdout=subprocess.PIPE,
            text=True,
        )
        flooded = _speed_over(sim, 3.0, sender)
        assert sim.running
        assert flooded >= 0.7 * baseline, (
            f"{flooded:.2f} simulated s per wall s under flood, {baseline:.2f} before"
        )
        assert sim.endpoint.stats.budget_exhausted > 0  # the budget did cut reads short
        after = _speed_over(sim, 1.0)
        assert after >= 0.7 * baseline  # and it recovers
