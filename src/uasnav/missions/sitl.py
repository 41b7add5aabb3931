"""The SITL backend: the simulator as its own process, reached the way a real drone is.

The simulator runs as ``python -m uasnav.missions.sim_process`` (real time x
``sim.speed_factor``); the agent talks to it through MAVSDK over UDP on 127.0.0.1, via
:class:`~uasnav.missions.mavlink_relay.MavlinkRelay` (which records ``telemetry.tlog`` and is
the link-loss switch), and reads the camera's MJPEG stream. The failsafe watch listens on the
relay's tap, which keeps hearing the vehicle after the cut.

If the simulator process exits by itself (a crash, a ``kill -9``), every wait on the vehicle ends
at once (``MavsdkVehicle``'s ``vehicle_gone``), take-off included, and the run ends ``error``
naming the exit code (:func:`simulator_ended`).

The simulator process is always stopped (bounded teardown: SIGINT, then SIGTERM, then SIGKILL,
:data:`TEARDOWN_STEP_S` apart at most).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from uasnav.errors import SimError
from uasnav.link.frame_source import open_frame_source
from uasnav.link.mavsdk_vehicle import MavsdkVehicle
from uasnav.missions.backend import MissionBackend, MissionLink, VehicleFailsafe
from uasnav.missions.mavlink_relay import MavlinkRelay
from uasnav.missions.plan import MissionPlan
from uasnav.sim.simulator import SimConfig

_log = logging.getLogger(__name__)

SIM_READY_TIMEOUT_S = 180.0
TEARDOWN_STEP_S = 10.0
#: wall seconds the failsafe watch allows at x1 (divided by the speed factor)
FAILSAFE_WATCH_S = 180.0
CONNECT_TIMEOUT_S = 30.0


@dataclass
class SimProcess:
    """A running simulator process and the URLs it announced (``camera_stream``, ``mavsdk`` ...)."""

    process: subprocess.Popen[str]
    urls: dict[str, str]
    log_path: Path
    #: what the camera draws (``flat`` | ``3d``): the config's scene
    scene: str = "flat"


def _start_sim_process(config: SimConfig, out: Path) -> SimProcess:
    """Start the simulator process and wait for its ready line; it is stopped on any failure."""
    from uasnav.missions.sim_process import PARENT_PID_ENV, READY_PREFIX

    config_path = out / "sim_config.json"
    config_path.write_text(config.model_dump_json(indent=2) + "\n", encoding="utf-8")
    log_path = out / "sim.log"
    log_file = log_path.open("w", encoding="utf-8")
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    env[PARENT_PID_ENV] = str(os.getpid())  # it dies with this process (sim_process.py)
    process = subprocess.Popen(
        [sys.executable, "-m", "uasnav.missions.sim_process", str(config_path)],
        stdout=subprocess.PIPE,
        stderr=log_file,
        text=True,
        env=env,
        start_new_session=True,  # Ctrl-C in the terminal reaches the runner, which stops the sim itself
    )
    log_file.close()
    lines: queue.Queue[str] = queue.Queue()

    def pump() -> None:
        # Reads stdout to EOF (a full pipe would block the simulator), handing lines over.
        assert process.stdout is not None
        for line in process.stdout:
            lines.put(line.rstrip("\n"))

    threading.Thread(target=pump, name="sim-stdout", daemon=True).start()
    try:
        urls = _wait_until_ready(process, lines, log_path, READY_PREFIX)
        return SimProcess(process, urls, log_path, config.scene)
    except BaseException:  # not ready, or interrupted while waiting: nobody else will stop it
        stop_process(process)
        raise


def _wait_until_ready(
    process: subprocess.Popen[str], lines: queue.Queue[str], log_path: Path, prefix: str
) -> dict[str, str]:
    """The URLs of the simulator's ready line (SimError if it exits or is not ready in time)."""
    deadline = time.monotonic() + SIM_READY_TIMEOUT_S
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=0.2)
        except queue.Empty:
            if process.poll() is not None:
                raise SimError(
                    f"the simulator process exited with code {process.returncode} before it was ready; see {log_path}"
                ) from None
            continue
        if line.startswith(prefix):
            return json.loads(line[len(prefix) :])  # type: ignore[no-any-return]
    raise SimError(f"the simulator was not ready within {SIM_READY_TIMEOUT_S:.0f} s; see {log_path}")


def stop_process(process: subprocess.Popen[str]) -> int | None:
    """SIGINT, then SIGTERM, then SIGKILL, each with a bounded wait; returns the exit code."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if process.poll() is not None:
            break
        with contextlib.suppress(ProcessLookupError):
            process.send_signal(sig)
        try:
            process.wait(timeout=TEARDOWN_STEP_S)
        except subprocess.TimeoutExpired:
            _log.warning("simulator process ignored %s", signal.Signals(sig).name)
    if process.stdout is not None:
        process.stdout.close()
    return process.poll()


@contextlib.contextmanager
def sitl_simulator(
    plan: MissionPlan, out: Path, *, relay_port: int, stream_port: int = 0
) -> Iterator[SimProcess]:
    """The simulator process for ``plan``, sending MAVLink to ``relay_port``; stopped on exit."""
    from uasnav.missions.sim_process import mission_sim_config

    config = mission_sim_config(
        plan,
        api_local_port=0,  # bound by the simulator itself: nobody needs to know it in advance
        api_remote_port=relay_port,
        stream_port=stream_port,
        log_dir=str(out / "sim"),
    )
    sim = _start_sim_process(config, out)
    try:
        yield sim
    finally:
        code = stop_process(sim.process)
        _log.info("simulator process stopped (exit code %s)", code)


def simulator_ended(sim: SimProcess) -> str | None:
    """Why the simulator process ended by itself (its exit code, and the signal that killed it), or None."""
    code = sim.process.poll()
    if code is None:
        return None
    how = f"killed by {signal.Signals(-code).name}" if code < 0 and -code in signal.valid_signals() else ""
    return (
        f"the simulator process exited during the flight (exit code {code}{', ' + how if how else ''}); "
        f"the vehicle is gone, see {sim.log_path}"
    )


class SitlBackend(MissionBackend):
    """See the module docstring."""

    mode = "sitl"

    @property
    def label(self) -> str:
        return f"sitl x{self.plan.spec.sim.speed_factor:g}"

    def _open(self, stack: contextlib.ExitStack) -> MissionLink:
        relay = stack.enter_context(MavlinkRelay(tlog_path=self.out / "telemetry.tlog"))
        sim = stack.enter_context(sitl_simulator(self.plan, self.out, relay_port=relay.vehicle_port))
        self.report.extra["sim_urls"] = sim.urls
        self.report.extra["scene"] = sim.scene
        camera_url = sim.urls.get("camera_stream")
        if camera_url is None:
            raise SimError(f"the simulator offers no camera stream (urls: {sim.urls})")
        # A simulator that dies ends any wait on the vehicle at once (a take-off would wait out its
        # timeout: issue 18), and the run ends ``error`` naming its exit code (runner.py).
        vehicle = MavsdkVehicle(relay.agent_url, vehicle_gone=lambda: simulator_ended(sim))
        stack.callback(vehicle.close)
        vehicle.connect(timeout_s=CONNECT_TIMEOUT_S)
        camera = open_frame_source(camera_url, open_timeout_s=CONNECT_TIMEOUT_S)
        stack.callback(camera.close)
        speed_factor = self.plan.spec.sim.speed_factor

        def watch_failsafe() -> VehicleFailsafe:
            # The agent lost the vehicle; watch (through the tap) what its failsafe does.
            deadline = time.monotonic() + FAILSAFE_WATCH_S / max(speed_factor, 1.0)
            while relay.vehicle_armed is not False and time.monotonic() < deadline:
                time.sleep(0.5)
            after = [c for c in relay.stats.mode_changes if c.after_cut]
            return VehicleFailsafe(
                mode=after[0].mode if after else relay.vehicle_mode,
                modes=tuple(c.mode for c in after),
                reason=relay.vehicle_failsafe_reason,
            )

        return MissionLink(
            vehicle=vehicle,
            frames=camera,
            cut_link=relay.cut,
            watch_failsafe=watch_failsafe,
            ground_truth_path=self.out / "sim" / "ground_truth.csv",
            vehicle_process_ended=lambda: simulator_ended(sim),
        )

    def _close(self) -> None:
        files = self.report.files
        files["tlog"] = "telemetry.tlog" if (self.out / "telemetry.tlog").is_file() else ""
        files["sim_tlog"] = "sim/flight.tlog" if (self.out / "sim" / "flight.tlog").is_file() else ""


__all__ = ["SimProcess", "SitlBackend", "sitl_simulator", "stop_process"]
