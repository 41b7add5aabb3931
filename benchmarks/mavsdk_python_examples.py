"""Run MAVSDK's official Python examples unmodified against ``uasnav sim`` and print the table of
docs/sitl-mavlink.md ("MAVSDK-Python examples").

Each example gets a fresh simulator (``--no-camera``, PX4 SITL's home, a log folder) and is
judged by what the vehicle did (``ground_truth.csv``), not only by its exit code. The gRPC
examples (``mavsdk`` 3.15.3, ``tests/third_party/mavsdk_python_examples``) need ``make mavsdk3``;
the 4.x ones (``tests/third_party/mavsdk_examples``) run with this interpreter. The examples use
the fixed ports 14540, 14550 and 50051: run it in its own network namespace:

    unshare -n sh -c 'ip link set lo up && python benchmarks/mavsdk_python_examples.py'
    ... --only do_orbit,goto        # a few of them; --out DIR keeps every run's logs

About 15 minutes for all of them (their own sleeps, at real time).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GRPC = REPO / "tests" / "third_party" / "mavsdk_python_examples"
NEW = REPO / "tests" / "third_party" / "mavsdk_examples"
HOME_ENV = {"PX4_HOME_LAT": "47.397742", "PX4_HOME_LON": "8.545594", "PX4_HOME_ALT": "488"}
HOME = (47.397742, 8.545594)
Rows = list[dict[str, str]]


def _enu(lat: float, lon: float) -> tuple[float, float]:
    """East, north (m) from PX4 SITL's home (flat-Earth: examples stay within a few hundred metres)."""
    north = math.radians(lat - HOME[0]) * 6_371_008.8
    east = math.radians(lon - HOME[1]) * 6_371_008.8 * math.cos(math.radians(HOME[0]))
    return east, north


def _near(rows: Rows, east: float, north: float, up: float | None, within_m: float) -> bool:
    for r in rows:
        e, n, u = float(r["east_m"]), float(r["north_m"]), float(r["up_m"])
        if math.hypot(e - east, n - north) < within_m and (up is None or abs(u - up) < within_m):
            return True
    return False


def _max_up(rows: Rows) -> float:
    return max(float(r["up_m"]) for r in rows)


def _landed(rows: Rows) -> bool:
    return rows[-1]["armed"] == "0" and rows[-1]["on_ground"] == "1"


def _orbit_seconds(rows: Rows, east: float, north: float, radius_m: float = 10.0) -> float:
    """Simulated seconds spent in Orbit within 0.5 m of the circle."""
    total, last = 0.0, None
    for r in rows:
        t = float(r["time_s"])
        on = (
            r["mode"] == "ORBIT"
            and abs(math.hypot(float(r["east_m"]) - east, float(r["north_m"]) - north) - radius_m) < 0.5
        )
        if on and last is not None:
            total += t - last
        last = t if on else None
    return total


def _modes(rows: Rows) -> list[str]:
    modes = [r["mode"] for r in rows]
    return [m for i, m in enumerate(modes) if i == 0 or modes[i - 1] != m]


Check = Callable[[str, Rows], str | None]  # (output, ground truth) -> None if it passed, else why


@dataclass(frozen=True)
class Example:
    name: str
    check: Check
    grpc: bool = True
    run_for_s: float | None = None  # an example that never ends is stopped after this
    wait_landed_s: float = 0.0
    coroutine: str | None = None  # the upstream __main__ calls a function it does not define
    needs_url: bool = False  # 4.x examples take the connection URL as their argument
    note: str = ""


def _ok(condition: bool, why: str) -> str | None:
    return None if condition else why


EXAMPLES = [
    Example("takeoff_and_land.py", lambda out, r: _ok(_max_up(r) > 2.0 and _landed(r), "no take-off and landing"), wait_landed_s=40),
    Example("telemetry_takeoff_and_land.py", lambda out, r: _ok(_max_up(r) > 9.0 and _landed(r) and "Flight mode: LAND" in out, "not to 10 m and back"), wait_landed_s=40),
    Example("goto.py", lambda out, r: _ok(_near(r, *_enu(47.397606, 8.543060), 20.0, 3.0), "did not reach the go-to point at 20 m"), run_for_s=60),
    Example("offboard_position_ned.py", lambda out, r: _ok(_near(r, 10.0, 5.0, 5.0, 1.0) and "OFFBOARD" in _modes(r), "did not fly the NED positions"), wait_landed_s=30),
    Example("offboard_velocity_ned.py", lambda out, r: _ok(_max_up(r) > 6.0 and "OFFBOARD" in _modes(r), "did not climb at 2 m/s"), wait_landed_s=40),
    Example("offboard_velocity_body.py", lambda out, r: _ok(max(math.hypot(float(x["east_m"]), float(x["north_m"])) for x in r) > 10.0, "did not fly the circles"), wait_landed_s=5),
    Example("offboard_position_velocity_ned.py", lambda out, r: _ok(_near(r, 0.0, 50.0, 10.0, 1.5), "did not reach 50 m north at 10 m"), note="its land() then offboard.stop() (Hold) leaves it holding at 10 m, as on PX4"),
    Example("offboard_attitude.py", lambda out, r: _ok(max(abs(float(x["roll_rad"])) for x in r) > math.radians(27) and _landed(r), "attitude not flown"), wait_landed_s=40),
    Example("do_orbit.py", lambda out, r: _ok(_orbit_seconds(r, *_enu(47.398036222362471, 8.5450146439425509)) > 40.0 and _landed(r), "no 10 m orbit for 40 s"), wait_landed_s=90),
    Example("follow_me_example.py", lambda out, r: _ok("AUTO_FOLLOW_TARGET" in _modes(r) and max(float(x["north_m"]) for x in r) > 12.0 and _landed(r), "did not follow"), wait_landed_s=40),
    Example("failure_injection.py", lambda out, r: _ok(_modes(r)[-2:] == ["AUTO_LAND", "AUTO_LOITER"] and _landed(r), "GPS failure did not land it"), wait_landed_s=60),
    Example("manual_control.py", lambda out, r: _ok("POSCTL" in _modes(r) and max(abs(float(x["velocity_north_m_s"])) + abs(float(x["velocity_east_m_s"])) for x in r if x["mode"] == "POSCTL") > 0.3, "sticks not flown"), run_for_s=40, coroutine="manual_controls", note="its `__main__` calls an undefined `run()`: its `manual_controls()` is awaited"),
    Example("highres_imu.py", lambda out, r: _ok(out.count("HIGHRES_IMU (105)") > 100 and "Z Acceleration (m/s^2): -9.8" in out, "no IMU data"), run_for_s=15, note="60 Hz of the 200 Hz asked (one message per control cycle)"),
    Example("logfile_download.py", lambda out, r: _ok("Downloading: log 0" in out, "no log downloaded")),
    Example("telemetry.py", lambda out, r: _ok(all(k in out for k in ("Battery:", "GPS info:", "In air:", "latitude_deg")), "telemetry missing"), run_for_s=15),
    Example("firmware_version.py", lambda out, r: _ok("flight_sw_major: 1" in out and "flight_sw_minor: 15" in out, "no version")),
    Example("all_params.py", lambda out, r: _ok(sum(1 for line in out.splitlines() if ": " in line and line.split(":")[0].isupper()) >= 90, "parameters missing")),
    Example("calibration.py", lambda out, r: _ok("-- Gyroscope calibration finished" in out and "failed: accel, not in simulation" in out, "gyro calibration did not finish"), run_for_s=40, note="gyro passes; the accelerometer needs the vehicle turned by hand: refused (PX4 SITL waits for the turns), the example raises"),
    Example("mission.py", lambda out, r: _ok("Disarmed, exiting." in out and _landed(r), "mission not flown"), grpc=False, needs_url=True),
    Example("asyncio/mission.py", lambda out, r: _ok("Disarmed, exiting." in out and _landed(r), "mission not flown"), grpc=False, needs_url=True),
]  # fmt: skip


def _mavsdk3_python() -> Path | None:
    named = os.environ.get("UASNAV_MAVSDK3_PYTHON")
    candidate = Path(named) if named else REPO / ".venv-mavsdk3" / "bin" / "python"
    return candidate if candidate.is_file() else None


def _end_group(process: subprocess.Popen[bytes]) -> None:
    for signum, wait_s in ((signal.SIGINT, 10.0), (signal.SIGKILL, 10.0)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signum)
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(wait_s)


def _wait_landed(timeout_s: float) -> None:
    """Listen on 14550 until the vehicle is disarmed on the ground (bounded)."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection("udpin:127.0.0.1:14550", dialect="common")
    try:
        deadline, armed, ground = time.monotonic() + timeout_s, True, False
        while time.monotonic() < deadline and (armed or not ground):
            msg = conn.recv_match(type=["HEARTBEAT", "EXTENDED_SYS_STATE"], blocking=True, timeout=1.0)
            if msg is None or msg.get_srcSystem() != 1:
                continue
            if msg.get_type() == "HEARTBEAT":
                armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            else:
                ground = msg.landed_state == mavutil.mavlink.MAV_LANDED_STATE_ON_GROUND
    finally:
        conn.close()


def run(example: Example, folder: Path, timeout_s: float) -> tuple[str, float, str]:
    """(result, wall seconds, note) of one example."""
    python = _mavsdk3_python() if example.grpc else Path(sys.executable)
    if python is None:
        return "skipped", 0.0, "no mavsdk<4: make mavsdk3"
    path = (GRPC if example.grpc else NEW) / example.name
    folder.mkdir(parents=True, exist_ok=True)
    sim = subprocess.Popen(
        [sys.executable, "-m", "uasnav.cli", "sim", "--no-camera", "--log-dir", str(folder)],
        env={**os.environ, **HOME_ENV},
        stdout=(folder / "sim.out").open("w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    started = time.monotonic()
    try:
        deadline = time.monotonic() + 120
        while "Ctrl-C" not in (folder / "sim.out").read_text() and time.monotonic() < deadline:
            time.sleep(0.2)
        if example.coroutine is not None:
            code = "import asyncio, runpy, sys; m = runpy.run_path(sys.argv[1], run_name='example'); asyncio.run(m[sys.argv[2]]())"
            command = [str(python), "-c", code, str(path), example.coroutine]
        else:
            command = [str(python), str(path)] + (["udpin://127.0.0.1:14540"] if example.needs_url else [])
        output = folder / "example.out"
        started = time.monotonic()
        with output.open("w") as out:
            process = subprocess.Popen(
                command, stdout=out, stderr=subprocess.STDOUT, cwd=folder, start_new_session=True
            )
            try:
                process.wait(example.run_for_s if example.run_for_s is not None else timeout_s)
                exit_code: int | None = process.returncode
            except subprocess.TimeoutExpired:
                exit_code = None
            finally:
                _end_group(process)
        wall_s = time.monotonic() - started
        if exit_code is None and example.run_for_s is None:
            return "fail", wall_s, f"did not finish within {timeout_s:.0f} s"
        if example.wait_landed_s:
            _wait_landed(example.wait_landed_s)
    finally:
        _end_group(sim)  # type: ignore[arg-type]
    text = output.read_text(errors="replace")
    with (folder / "ground_truth.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    exit_ok = exit_code in (0, None) or example.name == "calibration.py"
    why = example.check(text, rows) if exit_ok else f"exit code {exit_code}"
    return ("pass" if why is None else "fail"), wall_s, why or example.note


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--only", default="", help="comma-separated example names (default: all)")
    parser.add_argument("--out", default=None, help="keep every run's folder here (default: a temporary one)")
    parser.add_argument("--timeout", type=float, default=240.0, help="seconds an example may take")
    args = parser.parse_args()
    wanted = {n if n.endswith(".py") else n + ".py" for n in args.only.split(",") if n}
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="mavsdk-examples-"))
    print("| example | API | result | wall s | checked from ground_truth.csv / note |")
    print("|---|---|---|---|---|")
    passed = total = 0
    for example in EXAMPLES:
        if wanted and Path(example.name).name not in wanted and example.name not in wanted:
            continue
        folder = (
            root / ("grpc" if example.grpc else "4x") / example.name.replace("/", "_").removesuffix(".py")
        )
        result, wall_s, note = run(example, folder, args.timeout)
        total += 1
        passed += result == "pass"
        api = "3.15.3 (gRPC)" if example.grpc else "4.x"
        print(f"| `{example.name}` | {api} | {result} | {wall_s:.0f} | {note} |", flush=True)
    print(f"\n{passed}/{total} passed; logs in {root}")
    return 0 if passed == total else 1


if __name__ == "__main__":
    raise SystemExit(main())
