"""PX4's modes of issue 22 in lockstep with the PyBullet quadrotor: attitude offboard, the sticks
(Position, Altitude, Stabilized) and the manual-control loss failsafe, Orbit, Follow target,
failure injection, calibration, and MPC_YAW_MODE. Judged on physical quantities (angles held,
radius flown, distances kept, where it lands); deterministic and fast (no MAVLink).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import pytest

from uasnav.frames import euler_rpy_from_quat_wxyz, quat_wxyz_from_euler_rpy
from uasnav.sim.calibration import CalibrationKind
from uasnav.sim.commander import OffboardSetpoint, StatusText
from uasnav.sim.failure_injection import FailureType, FailureUnit
from uasnav.sim.flight_modes import CommandResult, Px4Mode
from uasnav.sim.follow_target import TargetFix
from uasnav.sim.manual_control import StickInput, expo_deadzone
from uasnav.sim.orbit import OrbitYaw
from uasnav.sim.simulator import SimConfig, Simulator

ZURICH = {"home_latitude_deg": 47.397742, "home_longitude_deg": 8.545594, "home_altitude_m": 488.0}
CENTRED = StickInput(0.0, 0.0, 0.0, 0.0)


def _sim(**params: float) -> Simulator:
    return Simulator(SimConfig(mavlink=None, camera=False, params=params, **ZURICH))


def _run_until(sim: Simulator, predicate: Callable[[Simulator], bool], max_s: float) -> float:
    start = sim.time_s
    while sim.time_s - start < max_s:
        sim.step()
        if predicate(sim):
            return sim.time_s - start
    raise AssertionError(f"condition not reached within {max_s} s of simulation")


def _airborne(sim: Simulator, height_m: float = 5.0) -> None:
    c = sim.commander
    c.params.set("MIS_TAKEOFF_ALT", height_m)
    assert c.arm().accepted and c.takeoff().accepted
    _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 20.0)
    sim.advance(1.0)


def _texts(sim: Simulator) -> list[str]:
    return [e.text for e in sim.commander.drain_events() if isinstance(e, StatusText)]


def _hold_sticks(sim: Simulator, sticks: StickInput, duration_s: float) -> None:
    """Send the sticks at 10 Hz (a joystick's rate) for ``duration_s`` of simulation."""
    for _ in range(round(duration_s * 10)):
        sim.commander.manual_control(sticks, link_time_s=sim.time_s)
        sim.advance(0.1)


def _heading_deg(sim: Simulator) -> float:
    return math.degrees(euler_rpy_from_quat_wxyz(sim.state.quat_enu_flu_wxyz)[2])


# --- attitude and rate setpoints (SET_ATTITUDE_TARGET) ---------------------------------------


def test_offboard_attitude_setpoint_holds_the_angle_and_thrust_lifts() -> None:
    with _sim() as sim:
        c = sim.commander

        def send(roll_deg: float, thrust: float) -> None:
            q = tuple(float(v) for v in quat_wxyz_from_euler_rpy(math.radians(roll_deg), 0.0, math.pi / 2))
            accepted = c.offboard_setpoint(
                OffboardSetpoint(attitude_enu_flu_wxyz=q, thrust_fraction=thrust),  # type: ignore[arg-type]
                link_time_s=sim.time_s,
            )
            assert accepted

        send(0.0, 0.0)
        assert c.arm().accepted and c.set_mode(Px4Mode.OFFBOARD).accepted
        for _ in range(20):  # 70 % thrust for 2 s: the x500 hovers at 57 %, so it climbs
            send(0.0, 0.7)
            sim.advance(0.1)
        assert sim.state.position_enu_m[2] > 2.0
        for _ in range(15):
            send(20.0, 0.62)
            sim.advance(0.1)
        roll, pitch, _ = euler_rpy_from_quat_wxyz(sim.state.quat_enu_flu_wxyz)
        assert math.degrees(roll) == pytest.approx(20.0, abs=1.0) and abs(math.degrees(pitch)) < 1.0
        assert sim.state.velocity_enu_m_s[0] > 2.0  # rolled right while facing north: flies east
        # NaN or thrust out of [0, 1]: refused, as PX4 needs every component.
        nan_q = (math.nan, 0.0, 0.0, 0.0)
        assert not c.offboard_setpoint(
            OffboardSetpoint(attitude_enu_flu_wxyz=nan_q, thrust_fraction=0.5), link_time_s=0
        )
        assert not c.offboard_setpoint(
            OffboardSetpoint(body_rate_flu_rad_s=(0.0, 0.0, 0.0), thrust_fraction=1.5), link_time_s=0
        )


def test_offboard_body_rate_setpoint_turns_at_the_rate() -> None:
    with _sim() as sim:
        _airborne(sim)
        c = sim.commander
        rate = OffboardSetpoint(body_rate_flu_rad_s=(0.0, 0.0, 0.5), thrust_fraction=0.58)
        assert c.offboard_setpoint(rate, link_time_s=sim.time_s) and c.set_mode(Px4Mode.OFFBOARD).accepted
        start = _heading_deg(sim)
        for _ in range(10):
            c.offboard_setpoint(rate, link_time_s=sim.time_s)
            sim.advance(0.1)
        turned = (_heading_deg(sim) - start) % 360.0
        assert turned == pytest.approx(math.degrees(0.5), abs=6.0)  # 0.5 rad/s for 1 s, counter-clockwise


# --- the sticks -------------------------------------------------------------------------------


def test_position_mode_flies_the_sticks_and_holds_when_centred() -> None:
    with _sim() as sim:
        _airborne(sim)
        c = sim.commander
        c.manual_control(CENTRED, link_time_s=sim.time_s)
        assert c.set_mode(Px4Mode.POSCTL).accepted
        start = sim.state.position_enu_m
        _hold_sticks(sim, StickInput(pitch=1.0, roll=0.0, yaw=0.0, throttle=0.0), 6.0)  # full forward
        # Heading north: full forward asks MPC_VEL_MANUAL (10 m/s) north, reached at MPC_ACC_HOR.
        v_east, v_north, _ = sim.state.velocity_enu_m_s
        assert v_north == pytest.approx(10.0, abs=0.8) and abs(v_east) < 0.5
        assert abs(sim.state.position_enu_m[2] - start[2]) < 0.5  # throttle centred: same height
        _hold_sticks(sim, CENTRED, 8.0)
        stopped = sim.state.position_enu_m
        _hold_sticks(sim, CENTRED, 3.0)
        assert math.dist(sim.state.position_enu_m, stopped) < 0.2  # brakes, then holds its position
        # Throttle up climbs at up to MPC_Z_VEL_MAX_UP; yaw stick right turns clockwise.
        _hold_sticks(sim, StickInput(0.0, 0.0, yaw=0.0, throttle=1.0), 2.0)
        assert sim.state.velocity_enu_m_s[2] == pytest.approx(3.0, abs=0.3)
        before = _heading_deg(sim)
        _hold_sticks(sim, StickInput(0.0, 0.0, yaw=0.5, throttle=0.0), 1.0)
        expected = math.degrees(expo_deadzone(0.5, 0.6, 0.1)) * 150.0 / math.degrees(1.0)
        turned = (before - _heading_deg(sim)) % 360.0
        assert turned == pytest.approx(expected, rel=0.25)


def test_altitude_mode_tilts_with_the_sticks_and_stabilized_gives_the_attitude() -> None:
    with _sim() as sim:
        _airborne(sim, 8.0)
        c = sim.commander
        c.manual_control(CENTRED, link_time_s=sim.time_s)
        assert c.set_mode(Px4Mode.ALTCTL).accepted
        height = sim.state.position_enu_m[2]
        _hold_sticks(sim, StickInput(pitch=0.0, roll=1.0, yaw=0.0, throttle=0.0), 1.5)
        roll, _, _ = euler_rpy_from_quat_wxyz(sim.state.quat_enu_flu_wxyz)
        assert math.degrees(roll) == pytest.approx(35.0, abs=3.0)  # MPC_MAN_TILT_MAX
        assert abs(sim.state.position_enu_m[2] - height) < 0.5  # the height is held meanwhile
        _hold_sticks(sim, CENTRED, 4.0)
        assert c.set_mode(Px4Mode.STABILIZED).accepted
        _hold_sticks(sim, StickInput(pitch=0.5, roll=0.0, yaw=0.0, throttle=0.2), 1.0)
        _, pitch, _ = euler_rpy_from_quat_wxyz(sim.state.quat_enu_flu_wxyz)
        assert math.degrees(pitch) == pytest.approx(17.5, abs=2.0)  # half stick, nose down


def test_manual_control_loss_holds_then_returns_and_a_quick_return_of_the_sticks_resumes() -> None:
    with _sim(COM_FAIL_ACT_T=5.0, NAV_RCL_ACT=2) as sim:
        c = sim.commander
        c.manual_control(CENTRED, link_time_s=sim.time_s)
        _airborne(sim)
        c.manual_control(CENTRED, link_time_s=sim.time_s)
        assert c.set_mode(Px4Mode.POSCTL).accepted
        _hold_sticks(sim, CENTRED, 1.0)
        _texts(sim)
        # Sticks silent for 2 s: after COM_RC_LOSS_T the vehicle holds (PX4's COM_FAIL_ACT_T delay) ...
        sim.advance(2.0)
        assert c.mode is Px4Mode.AUTO_LOITER and "manual control lost" in " ".join(_texts(sim))
        # ... and goes back to Position mode when they come back within the delay.
        _hold_sticks(sim, CENTRED, 0.5)
        assert c.mode is Px4Mode.POSCTL and "Manual control regained" in _texts(sim)
        # Silent for good: Hold, then NAV_RCL_ACT (2: Return) after COM_FAIL_ACT_T, home and landed.
        took = _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_RTL, 10.0)
        assert took == pytest.approx(0.5 + 5.0, abs=0.3)
        _run_until(sim, lambda s: not s.commander.armed, 60.0)
        assert math.hypot(*sim.state.position_enu_m[:2]) < 1.0


def test_manual_control_absent_at_arming_is_no_failsafe_and_modes_need_it() -> None:
    with _sim() as sim:
        _airborne(sim)  # no sticks ever: PX4 does not fail safe on what was never there
        sim.advance(3.0)
        c = sim.commander
        assert c.mode is Px4Mode.AUTO_LOITER and c.failsafe is None
        refused = c.set_mode(Px4Mode.POSCTL)
        assert refused.result is CommandResult.TEMPORARILY_REJECTED and "manual control" in refused.text
        c.params.set("COM_RC_IN_MODE", 4)  # stick input disabled: MANUAL_CONTROL is ignored
        assert not c.manual_control(CENTRED, link_time_s=sim.time_s)


# --- Orbit ------------------------------------------------------------------------------------


def test_orbit_flies_the_circle_clockwise_facing_the_centre_then_holds_after_its_turns() -> None:
    with _sim() as sim:
        _airborne(sim, 10.0)
        c = sim.commander
        lat, lon, _ = sim.georef.geodetic_from_enu_point(20.0, 0.0, 0.0)
        outcome = c.orbit(
            radius_m=8.0,
            speed_m_s=3.0,
            yaw_behaviour=float(OrbitYaw.FRONT_TO_CENTER),
            turns=1.0,
            latitude_deg=lat,
            longitude_deg=lon,
            altitude_amsl_m=c.home_amsl_m + 12.0,
        )
        assert outcome.accepted and c.mode is Px4Mode.ORBIT
        _run_until(
            sim,
            lambda s: (
                abs(math.hypot(s.state.position_enu_m[0] - 20.0, s.state.position_enu_m[1]) - 8.0) < 0.5
            ),
            30.0,
        )
        sim.advance(2.0)
        radii, angles = [], []
        for _ in range(100):
            sim.advance(0.1)
            x, y, z = sim.state.position_enu_m
            radii.append(math.hypot(x - 20.0, y))
            angles.append(math.atan2(y, x - 20.0))
            to_center = math.atan2(-y, 20.0 - x)
            yaw = euler_rpy_from_quat_wxyz(sim.state.quat_enu_flu_wxyz)[2]
            assert abs(math.remainder(yaw - to_center, 2 * math.pi)) < math.radians(8.0)
            assert z - c.home_enu_m[2] == pytest.approx(12.0, abs=0.4)
        assert min(radii) > 7.6 and max(radii) < 8.4
        speed = math.hypot(*sim.state.velocity_enu_m_s[:2])
        assert speed == pytest.approx(3.0, abs=0.2)
        turned = sum(math.remainder(b - a, 2 * math.pi) for a, b in itertools.pairwise(angles))
        assert turned < 0  # clockwise seen from above: the ENU angle falls
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 30.0)  # one turn: then Hold


def test_orbit_refusals_say_why() -> None:
    with _sim() as sim:
        c = sim.commander
        nan = math.nan
        grounded = c.orbit(
            radius_m=5,
            speed_m_s=1,
            yaw_behaviour=nan,
            turns=nan,
            latitude_deg=nan,
            longitude_deg=nan,
            altitude_amsl_m=nan,
        )
        assert grounded.result is CommandResult.TEMPORARILY_REJECTED and grounded.said
        _airborne(sim)
        far = c.orbit(
            radius_m=5,
            speed_m_s=1,
            yaw_behaviour=nan,
            turns=nan,
            latitude_deg=0.0,
            longitude_deg=0.0,
            altitude_amsl_m=nan,
        )
        assert far.result is CommandResult.DENIED and "km from the vehicle's world" in far.text
        huge = c.orbit(
            radius_m=5000,
            speed_m_s=1,
            yaw_behaviour=nan,
            turns=nan,
            latitude_deg=nan,
            longitude_deg=nan,
            altitude_amsl_m=nan,
        )
        assert huge.result is CommandResult.DENIED and "MC_ORBIT_RAD_MAX" in huge.text
        assert c.set_mode(Px4Mode.ORBIT).result is CommandResult.UNSUPPORTED


# --- Follow target ----------------------------------------------------------------------------


def test_follow_target_keeps_distance_and_angle_from_a_moving_target_facing_it() -> None:
    with _sim(FLW_TGT_DST=6.0, FLW_TGT_FA=180.0, FLW_TGT_HT=8.0, FLW_TGT_ALT_M=0) as sim:
        _airborne(sim, 8.0)
        c = sim.commander
        assert c.set_mode(Px4Mode.AUTO_FOLLOW_TARGET).accepted
        # A target walking east at 2 m/s, reported at 2 Hz (MAVSDK sends about 1 Hz).
        for step in range(60):
            t = step * 0.5
            target = (10.0 + 2.0 * t, 5.0)
            c.follow_target_fix(TargetFix((target[0], target[1], 0.0), (2.0, 0.0, 0.0), sim.time_s))
            sim.advance(0.5)
        x, y, z = sim.state.position_enu_m
        target_now = (10.0 + 2.0 * 30.0, 5.0)
        behind = target_now[0] - x  # FLW_TGT_FA 180: behind the target's course (east)
        assert behind == pytest.approx(6.0, abs=1.5) and abs(y - 5.0) < 1.0
        assert z - c.home_enu_m[2] == pytest.approx(8.0, abs=0.5)  # FLW_TGT_HT above home
        assert sim.state.velocity_enu_m_s[0] == pytest.approx(2.0, abs=0.5)
        assert abs(_heading_deg(sim)) < 15.0  # facing the target: east
        # The target goes silent: the vehicle holds where it is.
        sim.advance(5.0)
        held = sim.state.position_enu_m
        sim.advance(3.0)
        assert math.dist(held, sim.state.position_enu_m) < 0.5


def _follow_still_target(
    sim: Simulator, target_enu_m: tuple[float, float, float], duration_s: float
) -> list[float]:
    """Follow a target standing at ``target_enu_m`` (fixes at 2 Hz); the heights above home flown."""
    c = sim.commander
    assert c.set_mode(Px4Mode.AUTO_FOLLOW_TARGET).accepted
    heights = []
    for _ in range(round(duration_s / 0.5)):
        c.follow_target_fix(TargetFix(target_enu_m, (0.0, 0.0, 0.0), sim.time_s))
        for _ in range(30):
            sim.step()
            heights.append(sim.state.position_enu_m[2] - c.home_enu_m[2])
    return heights


@pytest.mark.parametrize(
    ("altitude_mode", "target_up_m", "expected_height_m"),
    [
        (0, 30.0, 8.0),  # FLW_TGT_HT above home, whatever the target's altitude (and entered at 20 m)
        (2, 5.0, 13.0),  # FLW_TGT_HT above the target's own altitude (3D tracking)
    ],
)
def test_follow_height_is_flw_tgt_ht_above_home_or_above_the_target(
    altitude_mode: int, target_up_m: float, expected_height_m: float
) -> None:
    """PX4 (1.14 on): mode 0 flies FLW_TGT_HT above the home exactly (not "at least": entered at 20 m
    it descends), mode 2 FLW_TGT_HT above the target's altitude."""
    with _sim(FLW_TGT_DST=6.0, FLW_TGT_HT=8.0, FLW_TGT_ALT_M=altitude_mode) as sim:
        _airborne(sim, 20.0)
        home_up = sim.commander.home_enu_m[2]
        heights = _follow_still_target(sim, (15.0, 0.0, home_up + target_up_m), 25.0)
        assert heights[-1] == pytest.approx(expected_height_m, abs=0.3)
        x, y, _ = sim.state.position_enu_m
        assert math.hypot(x - 15.0, y) == pytest.approx(6.0, abs=0.5)


def test_follow_target_below_the_ground_is_followed_at_the_safety_height() -> None:
    """MAVSDK's follow_me_example.py: FLW_TGT_ALT_M 2, FLW_TGT_HT 8 m and a target 8 m below the
    home's ground, so PX4 aims at the ground; its emergency ascent (below 1 m: no horizontal
    motion, climb at 0.5 m/s) keeps the vehicle about 1 m up, never lower."""
    with _sim(FLW_TGT_DST=6.0, FLW_TGT_HT=8.0, FLW_TGT_ALT_M=2) as sim:
        _airborne(sim, 5.0)
        home_up = sim.commander.home_enu_m[2]
        heights = _follow_still_target(sim, (15.0, 0.0, home_up - 8.0), 30.0)
        settled = heights[len(heights) // 2 :]
        assert min(settled) > 0.8 and max(settled) < 1.3
        assert sim.commander.armed and not sim.commander.landed
        x, y, _ = sim.state.position_enu_m
        assert math.hypot(x - 15.0, y) == pytest.approx(6.0, abs=1.0)  # it still follows, low


# --- failure injection ------------------------------------------------------------------------


def test_failure_injection_is_refused_unless_enabled_and_gps_off_lands_after_dead_reckoning() -> None:
    with _sim(EKF2_NOAID_TOUT=5_000_000) as sim:
        _airborne(sim, 15.0)
        c = sim.commander
        refused = c.inject_failure(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
        assert refused.result is CommandResult.DENIED and "SYS_FAILURE_EN" in refused.text
        c.params.set("SYS_FAILURE_EN", 1)
        unsupported = c.inject_failure(FailureUnit.SENSOR_BARO, FailureType.OFF, 0)
        assert unsupported.result is CommandResult.UNSUPPORTED
        assert c.inject_failure(FailureUnit.SENSOR_GPS, FailureType.OFF, 0).accepted
        assert not c.status().gps_fix and c.status().global_position_valid  # dead reckoning
        took = _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LAND, 10.0)
        assert took == pytest.approx(5.0, abs=0.2)  # EKF2_NOAID_TOUT
        assert not c.status().global_position_valid
        refused_hold = c.set_mode(Px4Mode.AUTO_LOITER)
        assert refused_hold.result is CommandResult.TEMPORARILY_REJECTED and "GPS failed" in refused_hold.text
        _run_until(sim, lambda s: not s.commander.armed, 60.0)


def test_motor_failure_cuts_the_motor_and_the_quad_falls() -> None:
    with _sim(SYS_FAILURE_EN=1) as sim:
        _airborne(sim, 20.0)
        c = sim.commander
        assert c.inject_failure(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 2).accepted
        sim.advance(1.5)
        assert sim.state.motor_speeds_rad_s[1] < 5.0  # motor 2 (index 1) spun down
        assert min(s for i, s in enumerate(sim.state.motor_speeds_rad_s) if i != 1) > 100.0
        _run_until(sim, lambda s: s.state.position_enu_m[2] < 2.0, 10.0)  # a quad cannot fly on three
        assert c.inject_failure(FailureUnit.SYSTEM_MOTOR, FailureType.OK, 2).accepted
        assert c.failed_motors == frozenset()


# --- calibration --------------------------------------------------------------------------------


def test_gyro_and_level_calibration_report_progress_as_px4_and_write_their_parameters() -> None:
    with _sim() as sim:
        c = sim.commander
        assert c.calibrate(CalibrationKind.GYRO, "gyro").accepted
        assert c.arm().result is CommandResult.TEMPORARILY_REJECTED  # not while calibrating
        sim.advance(3.0)
        texts = [t for t in _texts(sim) if t.startswith("[cal]")]
        assert texts[0] == "[cal] calibration started: 2 gyro"
        assert texts[-1] == "[cal] calibration done: gyro"
        progress = [int(t.split("<")[1].rstrip(">")) for t in texts if t.startswith("[cal] progress")]
        assert progress == list(range(0, 101, 10))
        assert abs(c.params.get("CAL_GYRO0_ZOFF")) < 1e-3  # the simulated gyro has no bias
        assert c.calibrate(CalibrationKind.LEVEL, "level").accepted
        sim.advance(2.0)
        assert "[cal] calibration done: level" in _texts(sim)
        refused = c.calibrate(None, "accel")
        assert refused.result is CommandResult.DENIED and refused.text.startswith(
            "[cal] calibration failed: accel"
        )


# --- MPC_YAW_MODE -------------------------------------------------------------------------------


def test_goto_without_a_yaw_faces_the_target_as_mpc_yaw_mode_0() -> None:
    with _sim() as sim:
        _airborne(sim)
        c = sim.commander
        _texts(sim)
        far = c.reposition(40.0, -83.02, math.nan)  # 6 400 km away: refused, and told why
        assert far.result is CommandResult.DENIED and far.said
        assert any(
            "Reposition denied: target" in t and "km from the vehicle's world" in t for t in _texts(sim)
        )
        lat, lon, _ = sim.georef.geodetic_from_enu_point(-30.0, -30.0, 0.0)  # south-west
        assert c.reposition(lat, lon, math.nan).accepted
        sim.advance(4.0)
        assert _heading_deg(sim) == pytest.approx(-135.0, abs=5.0)  # ENU: pointing south-west
        c.params.set("MPC_YAW_MODE", 1)  # towards home
        lat, lon, _ = sim.georef.geodetic_from_enu_point(-60.0, -30.0, 0.0)
        assert c.reposition(lat, lon, math.nan).accepted
        sim.advance(4.0)
        x, y, _ = sim.state.position_enu_m
        assert _heading_deg(sim) == pytest.approx(math.degrees(math.atan2(-y, -x)), abs=6.0)


def test_mission_waypoints_without_a_yaw_are_flown_facing_them() -> None:
    from uasnav.sim.mission_items import MavCmd, MavFrame, MissionItem, deg_e7

    with _sim() as sim:
        c = sim.commander
        g = sim.georef

        def waypoint(seq: int, east: float, north: float) -> MissionItem:
            lat, lon, _ = g.geodetic_from_enu_point(east, north, 0.0)
            return MissionItem(
                seq, MavFrame.GLOBAL_RELATIVE_ALT, MavCmd.NAV_WAYPOINT, int(seq == 0), 1,
                0.0, 1.0, 0.0, math.nan, deg_e7(lat), deg_e7(lon), 10.0,
            )  # fmt: skip

        assert c.set_mission([waypoint(0, 40.0, 0.0), waypoint(1, 40.0, 40.0)]) == 0
        assert c.arm().accepted and c.start_mission().accepted
        _run_until(sim, lambda s: s.state.position_enu_m[0] > 15.0, 40.0)
        assert abs(_heading_deg(sim)) < 8.0  # towards the first waypoint: east (ENU 0)
        _run_until(sim, lambda s: s.state.position_enu_m[1] > 15.0, 40.0)
        assert _heading_deg(sim) == pytest.approx(90.0, abs=8.0)  # towards the second: north
