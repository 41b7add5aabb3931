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
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
GRPC = REPO / "tests" / "third_party" / "mavsdk_python_examples"
NEW = REPO / "tests" / "third_party" / "mavsdk_examples"
HOME_ENV = {"PX4_HOME_LAT": "47.397742", "PX4_HOME_LON": "8.545594", "PX4_HOME_ALT": "488"}
HOME = (47.397742, 8.545594)
#: the simulator's log folder inside a run's folder (``uasnav sim --log-dir`` takes only a folder
#: of its own: the run's folder holds sim.out before the simulator starts)
LOGS = "sim"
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


def _imu_rate_hz(output: str) -> float:
    """The rate of the HIGHRES_IMU samples printed (their own time stamps), over the last 400."""
    times = [float(line.split(":")[1]) for line in output.splitlines() if line.startswith("Time (us):")][
        -400:
    ]
    return (
        (len(times) - 1) / ((times[-1] - times[0]) * 1e-6) if len(times) > 1 and times[-1] > times[0] else 0.0
    )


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
    args: tuple[str, ...] = ()  # command-line arguments ("{folder}" is the run's folder)
    prepare: Callable[[Path], None] | None = None  # writes the files the example reads (its cwd)
    # While the example runs: what a ground station does on 14550 (the telemetry examples only
    # listen); the example is stopped when it is done if it never ends.
    stimulus: Callable[[], None] | None = None
    # After the example, before the simulator stops: what the vehicle holds, read back on 14550
    # (an upload example moves nothing); appended to the output the check reads.
    probe: Callable[[Path], str] | None = None


def _ok(condition: bool, why: str) -> str | None:
    return None if condition else why


# --- what a ground station does and reads on 14550 (pymavlink) -------------------------------


@contextlib.contextmanager
def _gcs(timeout_s: float = 30.0):  # type: ignore[no-untyped-def]
    """The ground-station link (the simulator sends to 127.0.0.1:14550), once it has heard the vehicle."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection("udpin:127.0.0.1:14550", dialect="common", source_system=255)
    try:
        if conn.recv_match(type="HEARTBEAT", blocking=True, timeout=timeout_s) is None:
            raise RuntimeError("no HEARTBEAT on 14550")
        yield conn
    finally:
        conn.close()


def _command(conn, command: int, *params: float, timeout_s: float = 10.0) -> int:  # type: ignore[no-untyped-def]
    """COMMAND_LONG to the vehicle; its COMMAND_ACK result (-1: none)."""
    values = [*params, *([0.0] * (7 - len(params)))]
    conn.mav.command_long_send(1, 1, command, 0, *values)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0)
        if ack is not None and ack.command == command:
            return int(ack.result)
    return -1


def _fly_a_circuit() -> None:
    """Take off (NAV_TAKEOFF then ARM), hold, land: what the telemetry examples then report."""
    from pymavlink import mavutil

    m = mavutil.mavlink
    time.sleep(5.0)  # the example connects and subscribes
    with _gcs() as conn:
        _command(conn, m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
        _command(conn, m.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        deadline = time.monotonic() + 40.0
        while time.monotonic() < deadline:
            msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
            if msg is not None and msg.get_srcSystem() == 1 and msg.custom_mode == (4 << 16 | 3 << 24):
                break  # Hold after the take-off
        time.sleep(3.0)
        _command(conn, m.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
    _wait_landed(60.0)
    time.sleep(3.0)  # the example prints the last changes


def _download(kind: int) -> str:
    """The vehicle's mission (0), fence (1) or rally points (2), one line each: ``kind seq command frame x y z``."""
    from pymavlink import mavutil

    m = mavutil.mavlink
    lines = []
    with _gcs() as conn:
        conn.mav.mission_request_list_send(1, 1, kind)
        count = conn.recv_match(type="MISSION_COUNT", blocking=True, timeout=5.0)
        for seq in range(count.count if count is not None else 0):
            conn.mav.mission_request_int_send(1, 1, seq, kind)
            item = conn.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=5.0)
            if item is not None:
                lines.append(
                    f"item {kind} {item.seq} {item.command} {item.frame} {item.x} {item.y} {item.z:g}"
                )
        conn.mav.mission_ack_send(1, 1, m.MAV_MISSION_ACCEPTED, kind)
    return "\n".join(lines) + "\n"


def _read_params(names: tuple[str, ...]) -> str:
    """``param NAME VALUE`` for each of ``names``, as the vehicle answers PARAM_REQUEST_READ."""
    lines = []
    with _gcs() as conn:
        for name in names:
            conn.mav.param_request_read_send(1, 1, name.encode(), -1)
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0)
                if msg is not None and msg.param_id == name:
                    lines.append(f"param {name} {msg.param_value:g}")
                    break
    return "\n".join(lines) + "\n"


def _tlog_count(folder: Path, message: str, where: Callable[[Any], bool] = lambda msg: True) -> int:
    """How many ``message`` packets the simulator's tlog holds (what it sent and received)."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(folder / LOGS / "flight.tlog"), dialect="common")
    count = 0
    while (msg := log.recv_match(type=message)) is not None:
        count += bool(where(msg))
    return count


# --- the examples' own input files -----------------------------------------------------------

# upload_params.py's QGroundControl .params file: vehicle, component, name, value, type (9 REAL32, 6 INT32).
UPLOADED_PARAMS = {
    "MPC_XY_CRUISE": (7.5, 9),
    "MIS_TAKEOFF_ALT": (4.0, 9),
    "COM_DISARM_LAND": (3.0, 9),
    "RTL_RETURN_ALT": (35.0, 9),
}


def _write_params(folder: Path) -> None:
    rows = ["# Onboard parameters for Vehicle 1", "#", "# Vehicle-Id Component-Id Name Value Type"]
    rows += [f"1\t1\t{name}\t{value:g}\t{kind}" for name, (value, kind) in UPLOADED_PARAMS.items()]
    (folder / "uasnav.params").write_text("\n".join(rows) + "\n")


def _copy_plan(folder: Path) -> None:
    shutil.copy(GRPC / "example-mission.plan", folder / "example-mission.plan")


# offboard_from_csv.py's active.csv (upstream's own is not in the source store): climb 10 m at
# 1 m/s, hold, out to 5 m north, once round a 5 m circle about home in 20 s, hold. NED, metres;
# the example sends its "mode" column as the yaw (deg), as upstream's does.
CSV_CIRCLE_RADIUS_M, CSV_ALTITUDE_M = 5.0, 10.0


def _write_active_csv(folder: Path) -> None:
    rows = ["t,px,py,pz,vx,vy,vz,ax,ay,az,mode"]
    t = 0.0

    def add(px: float, py: float, pz: float, vx: float, vy: float, vz: float, mode: int) -> None:
        rows.append(f"{t:.1f},{px:.4f},{py:.4f},{pz:.4f},{vx:.4f},{vy:.4f},{vz:.4f},0,0,0,{mode}")

    for i in range(101):  # climb
        t = i * 0.1
        add(0.0, 0.0, -min(t, CSV_ALTITUDE_M), 0.0, 0.0, -1.0 if t < CSV_ALTITUDE_M else 0.0, 10)
    for i in range(1, 31):  # hold
        t = 10.0 + i * 0.1
        add(0.0, 0.0, -CSV_ALTITUDE_M, 0.0, 0.0, 0.0, 20)
    for i in range(1, 51):  # out to the circle at 1 m/s
        t = 13.0 + i * 0.1
        add(i * 0.1, 0.0, -CSV_ALTITUDE_M, 1.0, 0.0, 0.0, 50)
    omega = 2.0 * math.pi / 20.0
    for i in range(1, 201):  # the circle
        t = 18.0 + i * 0.1
        angle = omega * i * 0.1
        r = CSV_CIRCLE_RADIUS_M
        add(
            r * math.cos(angle),
            r * math.sin(angle),
            -CSV_ALTITUDE_M,
            -r * omega * math.sin(angle),
            r * omega * math.cos(angle),
            0.0,
            70,
        )
    for i in range(1, 31):  # hold at the end
        t = 38.0 + i * 0.1
        add(CSV_CIRCLE_RADIUS_M, 0.0, -CSV_ALTITUDE_M, 0.0, 0.0, 0.0, 80)
    (folder / "active.csv").write_text("\n".join(rows) + "\n")


def _flew_the_csv_circle(rows: Rows) -> bool:
    """Round the 5 m circle at 10 m: every quadrant within 1 m of it."""
    quadrants = set()
    for r in rows:
        e, n, u = float(r["east_m"]), float(r["north_m"]), float(r["up_m"])
        if (
            r["mode"] == "OFFBOARD"
            and abs(u - CSV_ALTITUDE_M) < 1.0
            and abs(math.hypot(e, n) - CSV_CIRCLE_RADIUS_M) < 1.0
        ):
            quadrants.add((e > 0, n > 0))
    return len(quadrants) == 4


# What the upload examples put on the vehicle (read back by _download).
MISSION_RAW = {(0, 16, 3, 474027175, 85428502), (1, 16, 3, 474027175, 85436189)}


def _items(out: str, kind: int) -> list[list[str]]:
    return [line.split()[2:] for line in out.splitlines() if line.startswith(f"item {kind} ")]


def _mission_raw_ok(out: str) -> bool:
    got = {(int(s), int(c), int(f), int(x), int(y)) for s, c, f, x, y, _ in _items(out, 0)}
    return got == MISSION_RAW and all(float(z) == 30.0 for *_, z in _items(out, 0))


def _fence_ok(out: str) -> bool:
    vertices = [i for i in _items(out, 1) if int(i[1]) == 5001]  # MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    return "Geofence uploaded!" in out and len(vertices) == 4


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
    Example("follow_me_example.py", lambda out, r: _ok("AUTO_FOLLOW_TARGET" in _modes(r) and max(float(x["north_m"]) for x in r) > 4.0 and min(float(x["up_m"]) for x in r if x["mode"] == "AUTO_FOLLOW_TARGET") > 0.75 and _landed(r), "did not follow"), wait_landed_s=40, note="towards the targets about 1 m up: their 480 m + FLW_TGT_HT 8 m is the ground at 488 m, PX4's emergency ascent holds it there"),
    Example("failure_injection.py", lambda out, r: _ok(_modes(r)[-2:] == ["AUTO_LAND", "AUTO_LOITER"] and _landed(r), "GPS failure did not land it"), wait_landed_s=60),
    Example("manual_control.py", lambda out, r: _ok("POSCTL" in _modes(r) and max(abs(float(x["velocity_north_m_s"])) + abs(float(x["velocity_east_m_s"])) for x in r if x["mode"] == "POSCTL") > 0.3, "sticks not flown"), run_for_s=40, coroutine="manual_controls", note="its `__main__` calls an undefined `run()`: its `manual_controls()` is awaited"),
    Example("highres_imu.py", lambda out, r: _ok(out.count("HIGHRES_IMU (105)") > 1000 and "Z Acceleration (m/s^2): -9.8" in out and 190.0 < _imu_rate_hz(out) < 210.0, "no IMU data at 200 Hz"), run_for_s=15, note="200 Hz as asked (sampled at the 240 Hz physics ticks)"),
    Example("logfile_download.py", lambda out, r: _ok("Downloading: log 0" in out, "no log downloaded")),
    Example("telemetry.py", lambda out, r: _ok(all(k in out for k in ("Battery:", "GPS info:", "In air:", "latitude_deg")), "telemetry missing"), run_for_s=15),
    Example("firmware_version.py", lambda out, r: _ok("flight_sw_major: 1" in out and "flight_sw_minor: 15" in out, "no version")),
    Example("all_params.py", lambda out, r: _ok(sum(1 for line in out.splitlines() if ": " in line and line.split(":")[0].isupper()) >= 90, "parameters missing")),
    Example("calibration.py", lambda out, r: _ok("-- Gyroscope calibration finished" in out and ("failed: accel, not in simulation" in out or "COMMAND_DENIED: 'Command Denied'; origin: calibrate_accelerometer()" in out), "gyro calibration did not finish"), run_for_s=40, note="gyro passes; the accelerometer needs the vehicle turned by hand: refused (PX4 SITL waits for the turns), the example raises"),
    Example("mission.py", lambda out, r: _ok(all(_near(r, *_enu(lat, lon), 25.0, 3.0) for lat, lon in ((47.398039859999997, 8.5455725400000002), (47.398036222362471, 8.5450146439425509), (47.397825620791885, 8.5450092830163271))) and "AUTO_RTL" in _modes(r) and _landed(r) and _near(r[-1:], 0.0, 0.0, None, 1.0), "mission not flown: three waypoints at 25 m, RTL, landed at home"), wait_landed_s=60),
    Example("mission_raw.py", lambda out, r: _ok("-- Done" in out and _mission_raw_ok(out), "the two raw items are not on the vehicle"), probe=lambda folder: _download(0)),
    Example("mission_import.py", lambda out, r: _ok("5 mission items and2 rally items imported." in out and "Mission uploaded" in out and [i[1] for i in _items(out, 0)] == ["22", "16", "16", "16", "20"] and [i[1] for i in _items(out, 2)] == ["5100", "5100"], "the QGC plan (5 items, 2 rally points) is not on the vehicle"), prepare=_copy_plan, probe=lambda folder: _download(0) + _download(2)),
    Example("geofence.py", lambda out, r: _ok(_fence_ok(out), "the polygon is not on the vehicle"), probe=lambda folder: _download(1), note="uploaded and read back; enforced in flight as GF_ACTION (uasnav.sim.geofence; its zero-radius \"no circle\" is no zone)"),
    Example("upload_params.py", lambda out, r: _ok("Params uploaded!" in out and all(f"param {n} {v:g}" in out for n, (v, _) in UPLOADED_PARAMS.items()), "the parameters were not set"), args=("udpin://0.0.0.0:14540", "{folder}/uasnav.params"), prepare=_write_params, probe=lambda folder: _read_params(tuple(UPLOADED_PARAMS))),
    Example("mavlink_direct_receive.py", lambda out, r: _ok(out.count("ATTITUDE from 1/1:") > 20 and '"yawspeed"' in out, "no ATTITUDE through mavlink_direct"), run_for_s=15),
    Example("mavlink_direct_send.py", lambda out, r: _ok(out.count("Sending airspeed") == 20 and "received 20 AIRSPEED" in out, "the vehicle did not receive 20 AIRSPEED"), probe=lambda folder: f"tlog: the vehicle received {_tlog_count(folder, 'AIRSPEED', lambda m: m.get_srcSystem() == 245)} AIRSPEED\n"),
    Example("offboard_from_csv/offboard_from_csv.py", lambda out, r: _ok("-- Shape completed" in out and _flew_the_csv_circle(r) and _landed(r), "the CSV circle was not flown"), prepare=_write_active_csv, wait_landed_s=30, note="its active.csv is generated here (upstream's is not in the store): a 5 m circle at 10 m"),
    Example("telemetry_flight_mode.py", lambda out, r: _ok(all(f"FlightMode: {m}" in out for m in ("HOLD", "TAKEOFF", "LAND")), "mode changes not reported"), run_for_s=120, stimulus=_fly_a_circuit, note="a take-off and landing commanded on 14550 while it listens"),
    Example("telemetry_is_armed_is_in_air.py", lambda out, r: _ok(all(s in out for s in ("Is_armed: True", "Is_armed: False", "Is_in_air: True", "Is_in_air: False")), "armed / in-air changes not reported"), run_for_s=120, stimulus=_fly_a_circuit, note="the same flight commanded on 14550"),
    Example("telemetry_status_text.py", lambda out, r: _ok("Armed by external command" in out and "Takeoff complete" in out, "STATUSTEXTs not reported"), run_for_s=120, stimulus=_fly_a_circuit, note="the same flight commanded on 14550"),
    Example("send_status_message.py", lambda out, r: _ok("-- Connected to drone!" in out, "did not connect"), probe=lambda folder: f"tlog: the vehicle received {_tlog_count(folder, 'STATUSTEXT', lambda m: m.text == 'Hello world!')} of its 1 STATUSTEXT\n", note="exits as soon as the STATUSTEXT is queued, before mavsdk_server sends it (client-side)"),
    Example("tune.py", lambda out, r: _ok("Tune played" in out, "no tune"), probe=lambda folder: f"tlog: the vehicle received {_tlog_count(folder, 'PLAY_TUNE_V2')} of its 1 PLAY_TUNE_V2\n", note="exits as soon as PLAY_TUNE_V2 is queued, before mavsdk_server sends it (client-side); the sim has no buzzer"),
    Example("mission.py", lambda out, r: _ok("Disarmed, exiting." in out and _landed(r), "mission not flown"), grpc=False, needs_url=True),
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
        [sys.executable, "-m", "uasnav.cli", "sim", "--no-camera", "--log-dir", str(folder / LOGS)],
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
        if example.prepare is not None:
            example.prepare(folder)
        if example.coroutine is not None:
            code = "import asyncio, runpy, sys; m = runpy.run_path(sys.argv[1], run_name='example'); asyncio.run(m[sys.argv[2]]())"
            command = [str(python), "-c", code, str(path), example.coroutine]
        else:
            command = [str(python), str(path)] + (["udpin://127.0.0.1:14540"] if example.needs_url else [])
        command += [arg.replace("{folder}", str(folder)) for arg in example.args]
        output = folder / "example.out"
        started = time.monotonic()
        with output.open("w") as out:
            process = subprocess.Popen(
                command, stdout=out, stderr=subprocess.STDOUT, cwd=folder, start_new_session=True
            )
            try:
                if example.stimulus is not None:
                    example.stimulus()
                    if process.poll() is None and example.run_for_s is not None:
                        raise subprocess.TimeoutExpired(command, 0)  # it only listens: done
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
        probed = example.probe(folder) if example.probe is not None else ""
    finally:
        _end_group(sim)  # type: ignore[arg-type]
    text = output.read_text(errors="replace") + probed
    with (folder / LOGS / "ground_truth.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    exit_ok = exit_code in (0, None) or example.name == "calibration.py"
    why = example.check(text, rows) if exit_ok else f"exit code {exit_code}"
    told = [line.removeprefix("tlog: ") for line in probed.splitlines() if line.startswith("tlog: ")]
    note = "; ".join([example.note, *told]) if example.note else "; ".join(told)
    return ("pass" if why is None else "fail"), wall_s, why or note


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
