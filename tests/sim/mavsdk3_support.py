"""Running the official MAVSDK-Python (gRPC, ``mavsdk<4``) examples against ``uasnav sim``.

MAVSDK-Python 3.x cannot live beside the 4.x binding this project uses, so it has its own
virtual environment (``make mavsdk3``: ``.venv-mavsdk3`` with PyPI ``mavsdk==3.15.3``, which
ships ``mavsdk_server``); ``UASNAV_MAVSDK3_PYTHON`` names another interpreter. Without one the
tests skip, saying so.

The examples are run unmodified as subprocesses, each against a fresh simulator at PX4 SITL's
home. They connect to ``udp://:14540`` and start ``mavsdk_server`` on its gRPC port 50051, both
fixed: run them one at a time, in their own network namespace where ports may be taken
(``unshare -n``). Every process started here is ended (its whole process group), every wait is
bounded.
"""

from __future__ import annotations

import contextlib
import csv
import os
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from pymavlink import mavutil
from sitl_support import sim_process

from uasnav.sim.telemetry_log import read_tlog

REPO = Path(__file__).parents[2]
EXAMPLES = REPO / "tests" / "third_party" / "mavsdk_python_examples"
PX4_HOME = {"PX4_HOME_LAT": "47.397742", "PX4_HOME_LON": "8.545594", "PX4_HOME_ALT": "488"}
PX4_HOME_DEG = (47.397742, 8.545594, 488.0)
GCS_PORT = 14550


def mavsdk3_python() -> Path | None:
    """The interpreter with ``mavsdk<4`` installed, or None."""
    named = os.environ.get("UASNAV_MAVSDK3_PYTHON")
    candidate = Path(named) if named else REPO / ".venv-mavsdk3" / "bin" / "python"
    return candidate if candidate.is_file() and os.access(candidate, os.X_OK) else None


requires_mavsdk3 = pytest.mark.skipif(
    mavsdk3_python() is None,
    reason="MAVSDK-Python 3.x (gRPC) is not installed: run `make mavsdk3` (PyPI mavsdk==3.15.3 into "
    ".venv-mavsdk3) or set UASNAV_MAVSDK3_PYTHON",
)


@dataclass
class ExampleRun:
    returncode: int | None  # None: stopped by the test (an example that runs forever)
    output: str
    log_dir: Path
    sim_exit: int
    sim_output: str

    def ground_truth(self) -> list[dict[str, str]]:
        with (self.log_dir / "ground_truth.csv").open(newline="") as handle:
            return list(csv.DictReader(handle))


def _end_group(process: subprocess.Popen[str], timeout_s: float = 10.0) -> None:
    """SIGINT the example's process group (mavsdk_server is in it), then SIGKILL; bounded."""
    if process.poll() is not None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)  # a mavsdk_server left behind
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGINT)
    with contextlib.suppress(subprocess.TimeoutExpired):
        process.wait(timeout_s)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout_s)


def _wait_landed_and_disarmed(timeout_s: float) -> bool:
    """Listen on the ground-station link until the vehicle is disarmed on the ground (bounded)."""
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{GCS_PORT}", dialect="common")
    try:
        deadline = time.monotonic() + timeout_s
        armed, on_ground = True, False
        while time.monotonic() < deadline:
            msg = conn.recv_match(type=["HEARTBEAT", "EXTENDED_SYS_STATE"], blocking=True, timeout=1.0)
            if msg is None or msg.get_srcSystem() != 1:
                continue
            if msg.get_type() == "HEARTBEAT":
                armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            else:
                on_ground = msg.landed_state == mavutil.mavlink.MAV_LANDED_STATE_ON_GROUND
            if not armed and on_ground:
                return True
        return False
    finally:
        conn.close()


def run_example(
    name: str,
    log_dir: Path,
    *,
    timeout_s: float,
    run_for_s: float | None = None,
    coroutine: str | None = None,
    wait_landed_s: float = 0.0,
    sim_args: tuple[str, ...] = (),
) -> ExampleRun:
    """Run example ``name`` against a fresh ``uasnav sim`` (see the module docstring).

    ``run_for_s``: stop an example that never ends after that many seconds. ``coroutine``: run
    the file as a module and await this coroutine of it (for an upstream file whose
    ``__main__`` block calls a function it does not define). ``wait_landed_s``: afterwards, give
    the vehicle up to that long to land and disarm (the simulator keeps running meanwhile).
    """
    python = mavsdk3_python()
    assert python is not None, "requires_mavsdk3 should have skipped this test"
    example = EXAMPLES / name
    args = ["--no-camera", "--log-dir", str(log_dir), *sim_args]
    with sim_process(args, {**os.environ, **PX4_HOME}) as sim:
        sim.wait_for_banner()
        if coroutine is None:
            command = [str(python), str(example)]
        else:
            command = [
                str(python),
                "-c",
                "import asyncio, runpy, sys; module = runpy.run_path(sys.argv[1], run_name='example'); "
                "asyncio.run(module[sys.argv[2]]())",
                str(example),
                coroutine,
            ]
        output_path = log_dir / f"{Path(name).stem}.out"
        with output_path.open("w") as out:
            process = subprocess.Popen(
                command, stdout=out, stderr=subprocess.STDOUT, text=True, cwd=log_dir, start_new_session=True
            )
            try:
                try:
                    process.wait(run_for_s if run_for_s is not None else timeout_s)
                    returncode: int | None = process.returncode
                except subprocess.TimeoutExpired:
                    if run_for_s is None:
                        raise AssertionError(f"{name} did not finish within {timeout_s} s") from None
                    returncode = None
            finally:
                _end_group(process)
        if wait_landed_s > 0:
            _wait_landed_and_disarmed(wait_landed_s)
        sim_exit = sim.stop(signal.SIGINT)
        sim_output = sim.output
    return ExampleRun(returncode, output_path.read_text(errors="replace"), log_dir, sim_exit, sim_output)


def lost_to_mavsdks_offboard_race(run: ExampleRun) -> bool:
    """Whether MAVSDK refused ``offboard.start()`` itself (NO_SETPOINT_SET) without asking the vehicle.

    MAVSDK's Offboard drops its setpoint on any heartbeat not in Offboard mode that arrives
    between ``set_*()`` and ``start()`` (``OffboardImpl::process_heartbeat``): a 1 Hz heartbeat,
    as on PX4 SITL, falls in that window now and then when the machine is loaded. The vehicle
    then received no request for Offboard (``DO_SET_MODE`` to main mode 6) at all.
    """
    if "NO_SETPOINT_SET" not in run.output:
        return False
    tlog = run.log_dir / "flight.tlog"
    messages = read_tlog(tlog) if tlog.is_file() else []
    asked = any(
        m.get_type() == "COMMAND_LONG"
        and m.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE
        and round(m.param2) == 6
        for m in messages
    )
    return not asked


def column(rows: list[dict[str, str]], name: str) -> list[float]:
    return [float(r[name]) for r in rows]


def yaw_wrap_deg(angle_deg: float) -> float:
    return (angle_deg + 180.0) % 360.0 - 180.0


__all__ = [
    "EXAMPLES",
    "PX4_HOME",
    "PX4_HOME_DEG",
    "ExampleRun",
    "column",
    "lost_to_mavsdks_offboard_race",
    "mavsdk3_python",
    "requires_mavsdk3",
    "run_example",
    "yaw_wrap_deg",
]
