"""The simulator as its own process, set up for a mission.

Two ways to call it::

    python -m uasnav.missions.sim_process CONFIG.json
    python -m uasnav.missions.sim_process --mission NAME|FILE [--bind 0.0.0.0] [--remote HOST]
        [--api-port 14540] [--api-local-port 14580] [--stream-port 8080] [--gcs] [--speed 1] [--log-dir DIR]

The first is what the SITL backend uses (a :class:`~uasnav.sim.simulator.SimConfig` as JSON,
``model_dump_json``: ports bound by the simulator itself, the log folder). The second is for a separate agent (``uasnav fly``, a Docker
compose service): it builds or finds the mission's world and puts the vehicle on the ground over
the mission's start landmark, north-facing, GPS as the mission says. ``uasnav sim`` runs the same
simulator interactively, at the world origin.

Once the simulator is up, one line ``UASNAV_SIM_READY {json urls}`` goes to stdout;
SIGINT/SIGTERM stop it cleanly (logs flushed, sockets closed).

Started by a mission (``UASNAV_PARENT_PID`` in its environment: the agent's pid), it never
outlives the agent: the kernel sends it SIGTERM when the agent dies (``PR_SET_PDEATHSIG``, even
after a ``kill -9``), and a watch on its parent pid stops it where that is not available. Either
way it stops as on SIGTERM: logs closed, ports released. A stop that has not ended the process
within :data:`STOP_DEADLINE_S` (a teardown stuck in a C call, say) ends it anyway, after writing
every thread's stack to its log: an orphaned simulator must not fly on.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from uasnav import ports
from uasnav.missions.plan import MissionPlan
from uasnav.missions.spec import MissionSpec
from uasnav.sim.mavlink_endpoint import MavlinkConfig
from uasnav.sim.simulator import SimConfig
from uasnav.sim.world_scene import flown_scene

READY_PREFIX = "UASNAV_SIM_READY "
#: the environment variable holding the pid of the agent that started this simulator
PARENT_PID_ENV = "UASNAV_PARENT_PID"


#: wall seconds from a stop signal to the process's end, however its teardown goes (it takes < 1 s)
STOP_DEADLINE_S = 20.0


#: PX4's default COM_DL_LOSS_T: seconds without a ground-station heartbeat before NAV_DLL_ACT
DATA_LINK_LOSS_TIMEOUT_S = 10.0


def mission_params(spec: MissionSpec) -> dict[str, float]:
    """The PX4 parameters a mission sets on its vehicle: the failsafes a deployment configures, then ``sim.params``.

    Both link failsafes are set, as on a real drone: offboard loss (``COM_OBL_RC_ACT``: the agent
    stops streaming setpoints) and data-link loss (``NAV_DLL_ACT`` after ``COM_DL_LOSS_T``: the
    agent's heartbeats stop, e.g. it died before offboard started and the vehicle would hover at
    its take-off altitude forever). Both land, or return with GPS when the mission's failsafe is
    ``return``. ``sim.params`` overrides any of them.
    """
    from uasnav.sim.failsafes import DataLinkLossAction, OffboardLossAction

    can_return = spec.sim.gps and spec.failsafe == "return"
    base: dict[str, float] = {
        "COM_OBL_RC_ACT": float(OffboardLossAction.RETURN if can_return else OffboardLossAction.LAND),
        "NAV_DLL_ACT": float(DataLinkLossAction.RETURN if can_return else DataLinkLossAction.LAND),
        "COM_DL_LOSS_T": DATA_LINK_LOSS_TIMEOUT_S,
    }
    return {**base, **spec.sim.params}


def mission_sim_config(
    plan: MissionPlan,
    *,
    bind_host: str = ports.LOOPBACK,
    remote_host: str = ports.LOOPBACK,
    api_local_port: int = ports.API_VEHICLE_PORT,
    api_remote_port: int = ports.API_CLIENT_PORT,
    gcs: bool = False,
    stream_port: int = 0,
    log_dir: str | None = None,
    speed_factor: float | None = None,
) -> SimConfig:
    """The simulator that flies ``plan``: its world, condition and start landmark, north-facing."""
    spec, start = plan.spec, plan.start
    return SimConfig(
        world=str(plan.world_dir),
        condition=spec.condition_name,
        speed_factor=spec.sim.speed_factor if speed_factor is None else speed_factor,
        gps=spec.sim.gps,
        renderer=spec.sim.renderer,
        scene=flown_scene(plan.world, spec.sim.scene, spec.sim.renderer),
        stream_port=stream_port,
        stream_host=bind_host,
        mavlink=MavlinkConfig(
            bind_host=bind_host,
            remote_host=remote_host,
            api_local_port=api_local_port,
            api_remote_port=api_remote_port,
            gcs_enabled=gcs,
        ),
        log_dir=log_dir,
        seed=spec.seed,
        params=mission_params(spec),
        start_position_enu_m=(start.center_east_m, start.center_north_m, 0.0),
        start_heading_deg=0.0,
        camera_pitch_deg=spec.sim.camera_pitch_deg,
        # Rendering costs a core on a CPU machine: render no faster than the agent can use.
        camera_rate_hz=spec.sim.camera_rate_hz
        if spec.sim.camera_rate_hz is not None
        else max(5.0, 2.0 * spec.vision.frame_rate_hz),
    )


def _config_from_args(argv: list[str]) -> SimConfig:
    if len(argv) == 1 and not argv[0].startswith("-"):
        return SimConfig.model_validate_json(Path(argv[0]).read_text(encoding="utf-8"))
    from uasnav.missions.plan import resolve_plan
    from uasnav.missions.spec import resolve_mission
    from uasnav.sim.commands import add_link_arguments

    parser = argparse.ArgumentParser(prog="python -m uasnav.missions.sim_process", description=__doc__)
    parser.add_argument("--mission", required=True)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    add_link_arguments(parser)
    parser.add_argument(
        "--gcs",
        action="store_true",
        help=f"also the ground-station link ({ports.GCS_VEHICLE_PORT} -> {ports.GCS_CLIENT_PORT})",
    )
    parser.add_argument("--speed", type=float, default=None)
    parser.add_argument("--log-dir", default=None)
    args = parser.parse_args(argv)
    spec = resolve_mission(args.mission, args.overrides)
    return mission_sim_config(
        resolve_plan(spec, progress=True),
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
    import json
    import os

    from pydantic import ValidationError

    from uasnav.errors import UasnavError
    from uasnav.signals import (
        die_with_parent,
        end_within_deadline_once_stopped,
        stop_on_signals,
        watch_parent,
    )
    from uasnav.sim.simulator import Simulator

    parent_text = os.environ.get(PARENT_PID_ENV, "")
    parent_pid = int(parent_text) if parent_text.isdigit() else None
    if parent_pid is not None:
        die_with_parent(parent_pid)  # first: a kill -9 of the agent from here on ends this process too
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        config = _config_from_args(argv)
    except (UasnavError, ValidationError, OSError) as error:
        print(f"uasnav sim_process: error: {error}", file=sys.stderr)
        return 2
    with stop_on_signals() as stop:
        if parent_pid is not None:
            watch_parent(parent_pid, stop)
        end_within_deadline_once_stopped(stop, STOP_DEADLINE_S, parent_pid=parent_pid)
        with Simulator(config) as sim:
            print(READY_PREFIX + json.dumps(sim.urls()), flush=True)
            sim.run(None, stop=stop)
        if stop.signal_name is not None:
            logging.getLogger(__name__).info("stopped by %s", stop.signal_name)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
