"""The simulator as its own process, set up for a mission.

Two ways to call it::

    python -m uasnav.missions.sim_process CONFIG.json
    python -m uasnav.missions.sim_process --mission NAME|FILE [--bind 0.0.0.0] [--remote HOST]
        [--api-port 14540] [--stream-port 8080] [--speed 1] [--log-dir DIR]

The first is what the SITL runner uses (a JSON :class:`~uasnav.sim.simulator.SimConfig` with free
ports and the log folder). The second is for a separate agent (``uasnav fly``, a Docker
compose service): it builds or finds the mission's world and puts the vehicle on the ground over
the mission's start landmark, north-facing, GPS as the mission says. ``uasnav sim`` runs the same
simulator interactively, at the world origin.

Once the simulator is up, one line ``UASNAV_SIM_READY {json urls}`` goes to stdout;
SIGINT/SIGTERM stop it cleanly (logs flushed, sockets closed).
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
from pathlib import Path
from typing import Any

READY_PREFIX = "UASNAV_SIM_READY "


def mission_sim_config(
    spec: Any,
    world_dir: Path,
    *,
    bind_host: str = "127.0.0.1",
    remote_host: str = "127.0.0.1",
    api_local_port: int = 14580,
    api_remote_port: int = 14540,
    gcs: bool = False,
    stream_port: int = 0,
    log_dir: str | None = None,
    speed_factor: float | None = None,
) -> dict[str, Any]:
    """The SimConfig (as JSON data) that flies ``spec``: its world, condition and start landmark."""
    from uasnav.world import load_world

    start = load_world(world_dir).grid.landmark(spec.start)
    return {
        "world": str(world_dir),
        "condition": spec.condition_name,
        "speed_factor": spec.sim.speed_factor if speed_factor is None else speed_factor,
        "gps": spec.sim.gps,
        "renderer": spec.sim.renderer,
        "stream_port": stream_port,
        "stream_host": bind_host,
        "mavlink": {
            "bind_host": bind_host,
            "remote_host": remote_host,
            "api_local_port": api_local_port,
            "api_remote_port": api_remote_port,
            "gcs_enabled": gcs,
        },
        "log_dir": log_dir,
        "seed": spec.seed,
        "params": dict(spec.sim.params),
        "start_position_enu_m": [start.center_east_m, start.center_north_m, 0.0],
        "start_heading_deg": 0.0,
        # Rendering costs a core on a CPU machine: render no faster than the agent can use.
        "camera_rate_hz": spec.sim.camera_rate_hz
        if spec.sim.camera_rate_hz is not None
        else max(5.0, 2.0 * spec.vision.frame_rate_hz),
    }


def _config_from_args(argv: list[str]) -> dict[str, Any]:
    if len(argv) == 1 and not argv[0].startswith("-"):
        return json.loads(Path(argv[0]).read_text(encoding="utf-8"))  # type: ignore[no-any-return]
    from uasnav.missions.agent_setup import ensure_world
    from uasnav.missions.spec import resolve_mission

    parser = argparse.ArgumentParser(prog="python -m uasnav.missions.sim_process", description=__doc__)
    parser.add_argument("--mission", required=True)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--bind", default="127.0.0.1")
    parser.add_argument("--remote", default="127.0.0.1", help="where the agent (MAVSDK) listens")
    parser.add_argument("--api-port", type=int, default=14540)
    parser.add_argument("--api-local-port", type=int, default=14580)
    parser.add_argument("--gcs", action="store_true", help="also the ground-station link (18570 -> 14550)")
    parser.add_argument("--stream-port", type=int, default=8080)
    parser.add_argument("--speed", type=float, default=None)
    parser.add_argument("--log-dir", default=None)
    args = parser.parse_args(argv)
    spec = resolve_mission(args.mission, args.overrides)
    return mission_sim_config(
        spec,
        ensure_world(spec, progress=True),
        bind_host=args.bind,
        remote_host=args.remote,
        api_local_port=args.api_local_port,
        api_remote_port=args.api_port,
        gcs=args.gcs,
        stream_port=args.stream_port,
        log_dir=args.log_dir,
        speed_factor=args.speed,
    )


def main(argv: list[str]) -> int:
    from uasnav.errors import UasnavError
    from uasnav.sim.simulator import SimConfig, Simulator

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        data = _config_from_args(argv)
        config = SimConfig.model_validate(data)
    except UasnavError as error:
        print(f"uasnav sim_process: error: {error}", file=sys.stderr)
        return 2
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    with Simulator(config) as sim:
        print(READY_PREFIX + json.dumps(sim.urls()), flush=True)
        sim.run(None, stop=stop)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
