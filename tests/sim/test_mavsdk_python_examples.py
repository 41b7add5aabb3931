"""The official MAVSDK-Python examples (gRPC, ``mavsdk`` 3.15.3) that failed against ``uasnav sim``
while PX4 SITL passes them (issue 22), run unmodified, each against a fresh simulator at PX4
SITL's home. Each is judged from what the vehicle did (``ground_truth.csv``, the ``.tlog``,
``flight.ulg``), not only from the example's prints.

The examples are third-party test data (``tests/third_party/mavsdk_python_examples``,
BSD-3-Clause, sha256 sums checked). They need ``mavsdk<4`` (``make mavsdk3``) and the fixed
ports 14540 and 50051: run in a network namespace (``unshare -n``). The long ones are ``slow``
(Orbit, failure injection, manual control: 60-90 s each, the examples' own sleeps); the
behaviour they exercise is also covered in lockstep by ``tests/sim/test_px4_modes.py``.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from pathlib import Path

import pytest
from mavsdk3_support import (
    EXAMPLES,
    PX4_HOME_DEG,
    column,
    lost_to_mavsdks_offboard_race,
    requires_mavsdk3,
    run_example,
    yaw_wrap_deg,
)

from uasnav.frames import GeoReference
from uasnav.sim.telemetry_log import read_tlog

pytestmark = [pytest.mark.sitl, requires_mavsdk3]

SHA256 = {
    "offboard_attitude.py": "a0fa734d1fd740b961369a2a96fbeaf4f6412d907ecf8747bcfcce2bbcae474b",
    "manual_control.py": "84263bae99842f07af48e5349671da2e5dadbde80acf7fac57141001404f7a37",
    "do_orbit.py": "78ea17889ca7caf9641695f9de41e95bf6ac83ff579ed2825864315b7da247d7",
    "follow_me_example.py": "eb3e3bce1ec005cc11e5a8695f47a38abfedcc4863930f35e7c0e016835a211b",
    "failure_injection.py": "1b9e555dd9b1efbadf47fc07ebb6c573edbdc77be6197a6e2757a4e565501877",
    "highres_imu.py": "7a0911417d2a308ca1d1fe1982be46d8531f78d8521617c3dab85208801a9124",
    "logfile_download.py": "1fb484f50bcac80c9d3304e47e34503680fa31c0a8df281e319501165bd507bf",
    "geofence.py": "f280328b8e104232dabfcadeba921fbd5cf09a04f10228e938bc614c68c3b768",
}
HOME = GeoReference(*PX4_HOME_DEG)


def _enu(lat: float, lon: float) -> tuple[float, float]:
    e, n, _ = HOME.enu_from_geodetic(lat, lon, HOME.altitude_m)
    return float(e), float(n)


def _checked(name: str) -> None:
    digest = hashlib.sha256((EXAMPLES / name).read_bytes()).hexdigest()
    assert digest == SHA256[name], f"{name} was modified (sha256 {digest})"


def _segments(rows: list[dict[str, str]]) -> list[str]:
    modes = [r["mode"] for r in rows]
    return [m for i, m in enumerate(modes) if i == 0 or modes[i - 1] != m]


def _ends_landed(rows: list[dict[str, str]]) -> None:
    final = rows[-1]
    assert final["armed"] == "0" and final["on_ground"] == "1", final


def _statustexts(log_dir: Path) -> list[str]:
    return [m.text for m in read_tlog(log_dir / "flight.tlog") if m.get_type() == "STATUSTEXT"]


def test_offboard_attitude_flies_the_attitude_and_thrust_setpoints(tmp_path: Path) -> None:
    _checked("offboard_attitude.py")
    run = run_example("offboard_attitude.py", tmp_path, timeout_s=120, wait_landed_s=60)
    if lost_to_mavsdks_offboard_race(run):  # MAVSDK's own, client-side: once more, on a fresh vehicle
        (tmp_path / "again").mkdir()
        run = run_example("offboard_attitude.py", tmp_path / "again", timeout_s=120, wait_landed_s=60)
    assert run.returncode == 0, run.output[-3000:]
    assert "Starting offboard mode failed" not in run.output and "-- Stopping offboard" in run.output
    rows = run.ground_truth()
    assert "OFFBOARD" in _segments(rows)
    offboard = [r for r in rows if r["mode"] == "OFFBOARD"]
    up, east = column(offboard, "up_m"), column(offboard, "east_m")
    roll = [math.degrees(v) for v in column(offboard, "roll_rad")]
    pitch = [math.degrees(v) for v in column(offboard, "pitch_rad")]
    # 70 % thrust lifts the x500 (it hovers at 57 %): it climbs before the first roll.
    first_roll = next(i for i, value in enumerate(roll) if value > 10.0)
    assert max(up[:first_roll]) - up[0] > 1.5
    # Roll 30 and -30 degrees, held: the attitude setpoints are tracked, pitch stays level.
    assert 27.0 < max(roll) < 33.0 and -33.0 < min(roll) < -27.0
    assert max(abs(p) for p in pitch) < 5.0
    # Rolled right (heading north) the vehicle accelerates east, then rolled left it brakes.
    rolled_left = next(i for i in range(first_roll, len(roll)) if roll[i] < -10.0)
    assert east[rolled_left] > east[first_roll] + 2.0
    speed_east = column(offboard, "velocity_east_m_s")
    level_again = next(i for i in range(rolled_left, len(roll)) if roll[i] > -10.0)
    assert speed_east[level_again] < speed_east[rolled_left] - 2.0  # rolled left, it braked
    _ends_landed(rows)


def test_highres_imu_streams_what_an_imu_at_rest_reads(tmp_path: Path) -> None:
    _checked("highres_imu.py")
    run = run_example("highres_imu.py", tmp_path, timeout_s=60, run_for_s=15)
    assert run.returncode is None, run.output[-2000:]  # it prints until stopped
    blocks = run.output.split("HIGHRES_IMU (105)")[1:]
    assert len(blocks) > 100, run.output[-2000:]

    def value(block: str, label: str) -> float:
        line = next(line for line in block.splitlines() if line.startswith(label))
        return float(line.split(":")[-1])

    last = blocks[-2]
    assert value(last, "Z Acceleration") == pytest.approx(-9.80665, abs=0.05)  # FRD specific force
    assert abs(value(last, "X Acceleration")) < 0.05 and abs(value(last, "X Gyro")) < 0.01
    # The Earth's field at Zurich: about 0.49 gauss, 65 degrees down; heading north, it is ahead.
    mag = [value(last, f"{axis} Mag") for axis in "XYZ"]
    assert math.hypot(*mag) == pytest.approx(0.49, abs=0.03)
    assert math.degrees(math.atan2(mag[2], math.hypot(mag[0], mag[1]))) == pytest.approx(65.0, abs=3.0)
    assert mag[0] > 0.15 and abs(mag[1]) < 0.02
    assert value(last, "Temperature") == pytest.approx(15.0 - 6.5 * 0.488, abs=0.5)  # ISA at 488 m
    # SET_MESSAGE_INTERVAL asked for 200 Hz, and gets it (its time stamps are the physics ticks').
    times = [value(b, "Time (us)") for b in blocks[-400:-1]]
    rate_hz = (len(times) - 1) / ((times[-1] - times[0]) * 1e-6)
    assert rate_hz == pytest.approx(200.0, rel=0.05)


def test_geofence_uploads_a_polygon_the_vehicle_then_enforces(tmp_path: Path) -> None:
    # The example sends its polygon with MAVSDK's "no circle" (radius 0 at 0/0), which PX4 takes.
    _checked("geofence.py")
    run = run_example("geofence.py", tmp_path, timeout_s=60)
    assert run.returncode == 0 and "Geofence uploaded!" in run.output, run.output[-2000:]
    acks = [
        m
        for m in read_tlog(tmp_path / "flight.tlog")
        if m.get_type() == "MISSION_ACK" and m.get_srcSystem() == 1
    ]
    assert [(m.type, m.mission_type) for m in acks] == [(0, 1)]  # MAV_MISSION_ACCEPTED, the fence list
    assert "Geofence upload rejected" not in run.sim_output


def test_logfile_download_gets_the_flights_ulog(tmp_path: Path) -> None:
    _checked("logfile_download.py")
    run = run_example("logfile_download.py", tmp_path, timeout_s=120)
    assert run.returncode == 0, run.output[-2000:]
    assert "Log 0 from" in run.output and "Downloading: log 0" in run.output
    downloaded = sorted(tmp_path.glob("log-*.ulog"))
    assert len(downloaded) == 1
    data = downloaded[0].read_bytes()
    original = (tmp_path / "flight.ulg").read_bytes()
    # The listed size was taken when the log was asked for: a prefix of the log, byte for byte.
    assert len(data) > 10_000 and original.startswith(data)
    pyulog = pytest.importorskip("pyulog")
    ulog = pyulog.ULog(str(downloaded[0]))
    assert ulog.msg_info_dict["sys_name"] == "PX4"
    assert {"vehicle_local_position", "vehicle_attitude", "vehicle_status"} <= {
        d.name for d in ulog.data_list
    }


def test_follow_me_follows_the_target_positions_it_is_sent(tmp_path: Path) -> None:
    _checked("follow_me_example.py")
    run = run_example("follow_me_example.py", tmp_path, timeout_s=180, wait_landed_s=60)
    assert run.returncode == 0, run.output[-3000:]
    assert run.output.count("-- Following Target") == 3
    rows = run.ground_truth()
    follow = [r for r in rows if r["mode"] == "AUTO_FOLLOW_TARGET"]
    assert follow, _segments(rows)
    east, north = column(follow, "east_m"), column(follow, "north_m")
    # It flew towards the targets: first north (target 1 is 33 m north), then west (target 2, 44 m
    # west). Slowly: FLW_TGT_ALT_M 2 (the example's TARGET_GPS) aims FLW_TGT_HT (8 m) above the
    # target's 480 m, the ground at PX4 SITL's 488 m home, so PX4's emergency ascent holds it
    # about 1 m up, with no horizontal motion whenever it dips below 1 m (as on PX4).
    assert max(north) > 4.0 and min(east) < -1.0
    # ... facing them: while it moved fast, the heading points along its way to the target.
    for r in follow:
        speed = math.hypot(float(r["velocity_east_m_s"]), float(r["velocity_north_m_s"]))
        if speed > 3.0:
            course = math.degrees(math.atan2(float(r["velocity_north_m_s"]), float(r["velocity_east_m_s"])))
            assert abs(yaw_wrap_deg(math.degrees(float(r["yaw_enu_rad"])) - course)) < 60.0
    # Followed at PX4's minimum safety height: never into the ground, about 1 m up (its centre is
    # 0.1 m above the ground when landed).
    low = column(follow, "up_m")[-150:]
    assert min(low) > 0.75 and max(low) < 1.5
    segments = _segments(rows)
    assert segments.index("AUTO_FOLLOW_TARGET") < segments.index("AUTO_LAND")
    _ends_landed(rows)


@pytest.mark.slow
def test_do_orbit_circles_the_point_at_the_radius_and_speed(tmp_path: Path) -> None:
    _checked("do_orbit.py")
    run = run_example("do_orbit.py", tmp_path, timeout_s=240, wait_landed_s=90)
    assert run.returncode == 0, run.output[-3000:]
    rows = run.ground_truth()
    orbit = [r for r in rows if r["mode"] == "ORBIT"]
    center = _enu(47.398036222362471, 8.5450146439425509)
    settled = orbit[len(orbit) // 3 :]  # after flying to the circle
    radius = [math.hypot(float(r["east_m"]) - center[0], float(r["north_m"]) - center[1]) for r in settled]
    assert min(radius) > 9.5 and max(radius) < 10.5
    speed = [math.hypot(float(r["velocity_east_m_s"]), float(r["velocity_north_m_s"])) for r in settled]
    assert min(speed) > 1.8 and max(speed) < 2.2
    assert all(abs(float(r["up_m"]) - 10.0) < 0.6 for r in settled)  # 10 m above the ground at home
    # Clockwise (positive radius) seen from above, more than a full turn, facing the centre.
    angles = [math.atan2(float(r["north_m"]) - center[1], float(r["east_m"]) - center[0]) for r in settled]
    turned = sum(math.remainder(b - a, 2 * math.pi) for a, b in itertools.pairwise(angles))
    assert turned < -2 * math.pi
    for r in settled[::50]:
        to_center = math.atan2(center[1] - float(r["north_m"]), center[0] - float(r["east_m"]))
        assert abs(yaw_wrap_deg(math.degrees(float(r["yaw_enu_rad"]) - to_center))) < 10.0
    assert "AUTO_RTL" in _segments(rows)
    _ends_landed(rows)
    assert math.hypot(float(rows[-1]["east_m"]), float(rows[-1]["north_m"])) < 1.5  # back home


@pytest.mark.slow
def test_failure_injection_fails_the_gps_and_the_vehicle_lands(tmp_path: Path) -> None:
    _checked("failure_injection.py")
    run = run_example("failure_injection.py", tmp_path, timeout_s=180, wait_landed_s=60)
    assert run.returncode == 0, run.output[-3000:]
    log = read_tlog(tmp_path / "flight.tlog")
    acks = [m for m in log if m.get_type() == "COMMAND_ACK" and m.command == 420]
    assert acks and acks[0].result == 0  # ACCEPTED (SYS_FAILURE_EN was set to 1 first)
    fixes = [m.fix_type for m in log if m.get_type() == "GPS_RAW_INT" and m.get_srcSystem() == 1]
    assert fixes[0] == 3 and fixes[-1] == 0  # 3D fix, then none
    rows = run.ground_truth()
    assert max(column(rows, "up_m")) > 20.0  # the go-to 20 m up flew
    segments = _segments(rows)
    assert segments[-2:] == ["AUTO_LAND", "AUTO_LOITER"]  # no global position: Land, then disarmed
    texts = " ".join(_statustexts(tmp_path))
    assert "Failure injected: SENSOR_GPS OFF" in texts and "Failsafe activated" in texts
    _ends_landed(rows)


def _manual_control_times(log_dir: Path) -> list[tuple[float, object]]:
    """(simulation time, message) of every MANUAL_CONTROL the vehicle received."""
    log = read_tlog(log_dir / "flight.tlog")
    origin = next(m._timestamp - m.time_boot_ms / 1000.0 for m in log if m.get_type() == "ATTITUDE")
    return [(m._timestamp - origin, m) for m in log if m.get_type() == "MANUAL_CONTROL"]


@pytest.mark.slow
def test_manual_control_flies_the_sticks_in_position_mode(tmp_path: Path) -> None:
    _checked("manual_control.py")
    # The upstream file's __main__ calls an undefined run(); its own coroutine is awaited instead.
    run = run_example("manual_control.py", tmp_path, timeout_s=120, run_for_s=45, coroutine="manual_controls")
    assert run.returncode is None, run.output[-3000:]
    assert "-- Starting manual control" in run.output
    rows = run.ground_truth()
    assert "POSCTL" in _segments(rows)
    times = column(rows, "time_s")
    t_posctl = next(float(r["time_s"]) for r in rows if r["mode"] == "POSCTL")

    def row_at(t: float) -> dict[str, str]:
        index = min(range(len(times)), key=lambda i: abs(times[i] - t))
        return rows[index]

    # Each stick input is held for 0.1 s and the next one is drawn at random (mean zero): the
    # velocity change over the following half second has the held stick's sign on average.
    responses: dict[str, list[float]] = {"forward": [], "back": [], "right": [], "left": [], "yaw": []}
    for t, msg in _manual_control_times(tmp_path):
        if t < t_posctl + 0.5:
            continue
        a, b = row_at(t), row_at(t + 0.5)
        yaw = float(a["yaw_enu_rad"])
        dv_e = float(b["velocity_east_m_s"]) - float(a["velocity_east_m_s"])
        dv_n = float(b["velocity_north_m_s"]) - float(a["velocity_north_m_s"])
        forward = dv_e * math.cos(yaw) + dv_n * math.sin(yaw)
        right = dv_e * math.sin(yaw) - dv_n * math.cos(yaw)
        # The example passes its roll as MAVSDK's x (pitch) and its pitch as y (roll).
        if msg.x == 1000:
            responses["forward"].append(forward)
        elif msg.x == -1000:
            responses["back"].append(forward)
        elif msg.y == 1000:
            responses["right"].append(right)
        elif msg.y == -1000:
            responses["left"].append(right)
        elif abs(msg.r) == 1000:
            turn = math.remainder(float(b["yaw_enu_rad"]) - yaw, 2 * math.pi)
            responses["yaw"].append(-turn * math.copysign(1.0, msg.r))  # stick clockwise: heading falls
    # The sticks are drawn at random (unseeded, in the example): judge each pair of opposite
    # inputs by the difference of their mean responses, several standard errors clear of zero.
    means = {}
    for key, values in responses.items():
        assert len(values) >= 8, (key, len(values))
        means[key] = sum(values) / len(values)
    assert means["forward"] > 0 > means["back"] and means["forward"] - means["back"] > 0.1, means
    assert means["right"] > 0 > means["left"] and means["right"] - means["left"] > 0.1, means
    assert means["yaw"] > 0.05, means
