"""Pure control laws of the cascade and the runner's rate checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uasnav import frames
from uasnav.errors import ConfigError, SimError
from uasnav.sim import control as ctl
from uasnav.sim import dynamics as dyn
from uasnav.sim.airframe import CF2X, STANDARD_GRAVITY_M_S2, X500
from uasnav.sim.state import ControlLimits, TrajectorySetpoint, VehicleState

NAN = math.nan
GAINS = ctl.ControlGains()
LIMITS = ControlLimits()
LEVEL = dyn.rotation_matrix_from_quat(1.0, 0.0, 0.0, 0.0)


def _quat(roll: float, pitch: float, yaw: float) -> dyn.Quat:
    return tuple(frames.quat_wxyz_from_euler_rpy(roll, pitch, yaw))  # type: ignore[return-value]


# --- rates ------------------------------------------------------------------------------------


def test_loop_decimation_accepts_divisors_and_names_the_rates_otherwise() -> None:
    assert ctl.loop_decimation(240.0, 80.0, "position loop") == 3
    assert ctl.loop_decimation(240.0, 240.0, "rate loop") == 1
    with pytest.raises(
        SimError, match=r"position loop rate 70.0 Hz does not divide the physics rate 240.0 Hz"
    ):
        ctl.loop_decimation(240.0, 70.0, "position loop")
    with pytest.raises(SimError, match="480"):
        ctl.loop_decimation(240.0, 480.0, "attitude loop")


def test_controller_checks_rates_at_construction() -> None:
    with pytest.raises(SimError, match="100"):
        ctl.CascadedController(X500, physics_rate_hz=240.0, position_rate_hz=100.0)
    with pytest.raises(SimError, match="divisor of the attitude rate"):
        ctl.CascadedController(X500, physics_rate_hz=240.0, position_rate_hz=60.0, attitude_rate_hz=80.0)
    c = ctl.CascadedController(X500, physics_rate_hz=500.0, position_rate_hz=100.0)
    assert (c.position_every, c.attitude_every) == (5, 1)
    # Default outer-loop rate: the fastest whole fraction of the physics rate up to 100 Hz.
    for physics_hz, outer_hz in ((240.0, 80.0), (1000.0, 100.0), (200.0, 100.0), (50.0, 50.0)):
        assert ctl.CascadedController(X500, physics_rate_hz=physics_hz).position_rate_hz == outer_hz


def test_invalid_limits_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="max_climb_m_s"):
        ctl.validate_limits(dataclasses.replace(LIMITS, max_climb_m_s=-1.0))
    with pytest.raises(ConfigError, match="max_tilt_rad must be < pi/2"):
        ctl.validate_limits(dataclasses.replace(LIMITS, max_tilt_rad=2.0))
    with pytest.raises(ConfigError, match="velocity_p_xy"):
        ctl.ControlGains(velocity_p_xy=math.nan)


# --- 1. position -> velocity ------------------------------------------------------------------


def test_position_error_gives_a_speed_limited_velocity_setpoint() -> None:
    sp = TrajectorySetpoint(position_enu_m=(100.0, 0.0, 50.0))
    vx, vy, vz = ctl.velocity_setpoint(GAINS, LIMITS, (0.0, 0.0, 0.0), sp)
    assert (vx, vy) == pytest.approx((LIMITS.cruise_speed_m_s, 0.0))
    assert vz == pytest.approx(LIMITS.max_climb_m_s)
    sp = TrajectorySetpoint(position_enu_m=(0.0, 0.0, -50.0))
    assert ctl.velocity_setpoint(GAINS, LIMITS, (0.0, 0.0, 0.0), sp)[2] == pytest.approx(
        -LIMITS.max_descent_m_s
    )
    # Small error: proportional, direction kept.
    sp = TrajectorySetpoint(position_enu_m=(1.0, -2.0, 0.5))
    vx, vy, vz = ctl.velocity_setpoint(GAINS, LIMITS, (0.0, 0.0, 0.0), sp)
    assert (vx, vy, vz) == pytest.approx(
        (GAINS.position_p_xy, -2 * GAINS.position_p_xy, 0.5 * GAINS.position_p_z)
    )


def test_velocity_setpoints_pass_through_nan_axes_and_max_speed() -> None:
    sp = TrajectorySetpoint(velocity_enu_m_s=(30.0, 40.0, NAN))
    vx, vy, vz = ctl.velocity_setpoint(GAINS, LIMITS, (0.0, 0.0, 0.0), sp)
    assert math.hypot(vx, vy) == pytest.approx(LIMITS.max_speed_xy_m_s)
    assert vy / vx == pytest.approx(40.0 / 30.0)
    assert math.isnan(vz)
    # Position z plus velocity xy (the agent's altitude-hold velocity flight).
    sp = TrajectorySetpoint(position_enu_m=(NAN, NAN, 10.0), velocity_enu_m_s=(1.0, 0.0, NAN))
    assert ctl.velocity_setpoint(GAINS, LIMITS, (5.0, 5.0, 9.0), sp) == pytest.approx(
        (1.0, 0.0, GAINS.position_p_z)
    )


# --- 2. velocity -> acceleration --------------------------------------------------------------


def test_velocity_pid_terms_and_feed_forward() -> None:
    accel, integ = ctl.acceleration_setpoint(
        GAINS,
        LIMITS,
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (1.0, NAN, -0.5),
        (NAN, 0.3, NAN),
        (0.1, 0.7, 0.0),
        0.01,
    )
    assert accel[0] == pytest.approx(GAINS.velocity_p_xy * 1.0 + 0.1)
    assert accel[1] == pytest.approx(0.3)  # open loop: feed-forward only, integral kept
    assert accel[2] == pytest.approx(-0.5 * GAINS.velocity_p_z)
    assert integ == pytest.approx((0.1 + GAINS.velocity_i_xy * 0.01, 0.7, -0.5 * GAINS.velocity_i_z * 0.01))
    # Derivative acts on the measured acceleration (no derivative kick on setpoint steps).
    accel_d, _ = ctl.acceleration_setpoint(
        GAINS, LIMITS, (0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (0.0, 0.0, 0.0), (NAN,) * 3, (0.0, 0.0, 0.0), 0.01
    )
    assert accel_d[0] == pytest.approx(-GAINS.velocity_d_xy * 2.0)


def test_velocity_integral_does_not_wind_up_while_saturated() -> None:
    integ: dyn.Vec3 = (0.0, 0.0, 0.0)
    for _ in range(1000):
        accel, integ = ctl.acceleration_setpoint(
            GAINS, LIMITS, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (20.0, 0.0, 0.0), (NAN,) * 3, integ, 0.0125
        )
        assert math.hypot(accel[0], accel[1]) <= LIMITS.max_accel_xy_m_s2 + 1e-12
    assert integ[0] == 0.0  # saturated from the first sample: never integrated
    # An unreachable setpoint that does not saturate is clamped to the integral limit.
    integ = (0.0, 0.0, 0.0)
    for _ in range(10000):
        _, integ = ctl.acceleration_setpoint(
            GAINS, LIMITS, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.2, 0.0, 0.0), (NAN,) * 3, integ, 0.0125
        )
    assert integ[0] == pytest.approx(GAINS.velocity_integral_limit_m_s2)
    # Vertically, integration stops once the output reaches max_accel_up_m_s2.
    integ = (0.0, 0.0, 0.0)
    for _ in range(10000):
        accel, integ = ctl.acceleration_setpoint(
            GAINS, LIMITS, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.2), (NAN,) * 3, integ, 0.0125
        )
    assert accel[2] == pytest.approx(LIMITS.max_accel_up_m_s2)
    assert integ[2] == pytest.approx(LIMITS.max_accel_up_m_s2 - 0.2 * GAINS.velocity_p_z, abs=0.05)


# --- 3. acceleration -> thrust and attitude ---------------------------------------------------


@pytest.mark.parametrize("airframe", [X500, CF2X], ids=lambda a: a.name)
def test_zero_acceleration_means_hover_thrust_of_the_airframe_mass(airframe: dyn.Airframe) -> None:
    thrust, q, tilt = ctl.thrust_and_attitude_setpoint(airframe.mass_kg, LIMITS, (0.0, 0.0, 0.0), 0.7, LEVEL)
    assert thrust == pytest.approx(airframe.mass_kg * STANDARD_GRAVITY_M_S2, rel=1e-12)
    assert tilt == pytest.approx(0.0)
    np.testing.assert_allclose(q, _quat(0.0, 0.0, 0.7), atol=1e-12)


def test_thrust_vector_is_tilt_limited_keeping_the_vertical_part() -> None:
    limits = dataclasses.replace(LIMITS, max_tilt_rad=math.radians(20.0))
    thrust, q, tilt = ctl.thrust_and_attitude_setpoint(X500.mass_kg, limits, (9.0, 0.0, 0.0), 0.0, LEVEL)
    assert tilt == pytest.approx(math.radians(20.0))
    r = dyn.rotation_matrix_from_quat(*q)
    # Body z leans east by exactly the limit; the body x axis still points east (yaw 0).
    assert math.degrees(math.atan2(r[2], r[8])) == pytest.approx(20.0)
    assert r[5] == pytest.approx(0.0, abs=1e-12)
    assert dyn.yaw_from_rotation_matrix(r) == pytest.approx(0.0, abs=1e-12)
    # Projected on a level body, the collective thrust is the weight (altitude held first).
    assert thrust == pytest.approx(X500.weight_n)


def test_collective_thrust_is_projected_on_the_current_body_axis() -> None:
    tilted = dyn.rotation_matrix_from_quat(*_quat(math.radians(30.0), 0.0, 0.0))
    thrust, _, _ = ctl.thrust_and_attitude_setpoint(X500.mass_kg, LIMITS, (0.0, 0.0, 0.0), 0.0, tilted)
    assert thrust == pytest.approx(X500.weight_n * math.cos(math.radians(30.0)))


# --- 4. attitude -> rates ---------------------------------------------------------------------


def test_small_attitude_errors_give_proportional_body_rates() -> None:
    q = _quat(0.0, 0.0, 0.0)
    rates = ctl.rate_setpoint(GAINS, q, LEVEL, _quat(0.02, 0.0, 0.0), NAN)
    assert rates[0] == pytest.approx(GAINS.attitude_p_roll_pitch * 0.02, rel=1e-3)
    assert rates[1:] == pytest.approx((0.0, 0.0), abs=1e-9)
    rates = ctl.rate_setpoint(GAINS, q, LEVEL, _quat(0.0, 0.0, -0.02), NAN)
    assert rates[2] == pytest.approx(-GAINS.attitude_p_yaw * 0.02, rel=1e-3)
    assert rates[:2] == pytest.approx((0.0, 0.0), abs=1e-9)


def test_large_heading_error_costs_no_tilt_authority() -> None:
    # Tilted 10 deg in roll, asked to be level and turned 170 deg: the tilt-correcting rate
    # keeps its magnitude (reduced attitude first), unlike a plain quaternion error, which
    # turns most of it into a useless pitch rate.
    q = _quat(math.radians(10.0), 0.0, 0.0)
    r = dyn.rotation_matrix_from_quat(*q)
    level_only = ctl.rate_setpoint(GAINS, q, r, _quat(0.0, 0.0, 0.0), NAN)
    with_yaw = ctl.rate_setpoint(GAINS, q, r, _quat(0.0, 0.0, math.radians(170.0)), NAN)
    assert math.hypot(with_yaw[0], with_yaw[1]) == pytest.approx(abs(level_only[0]), rel=1e-6)
    assert with_yaw[0] < 0.0  # still rolls back towards level
    unweighted = ctl.ControlGains(attitude_p_yaw=GAINS.attitude_p_roll_pitch)
    plain = ctl.rate_setpoint(unweighted, q, r, _quat(0.0, 0.0, math.radians(170.0)), NAN)
    assert abs(plain[0]) < 0.2 * abs(level_only[0])
    assert with_yaw[2] > 0.0  # turns the short way (CCW for +170 deg)
    assert abs(with_yaw[2]) <= GAINS.max_rate_yaw_rad_s


def test_rate_setpoints_are_clamped() -> None:
    rates = ctl.rate_setpoint(GAINS, _quat(0, 0, 0), LEVEL, _quat(math.radians(80.0), 0.0, 0.0), NAN)
    assert rates[0] == pytest.approx(GAINS.max_rate_roll_pitch_rad_s)


# --- 5. rates -> torque -----------------------------------------------------------------------


def test_rate_pid_torque_includes_inertia_and_gyroscopic_terms() -> None:
    inertia = X500.inertia_kg_m2
    torque, integ = ctl.torque_setpoint(
        GAINS, inertia, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0,) * 3, 0.01
    )
    assert torque[0] == pytest.approx(inertia[0] * (GAINS.rate_p[0] * 1.0 + GAINS.rate_i[0] * 0.01))
    assert integ[0] == pytest.approx(GAINS.rate_i[0] * 0.01)
    # Spinning about x and z with the setpoint equal to the rates: only w x Jw remains.
    w = (1.0, 0.0, 2.0)
    torque, _ = ctl.torque_setpoint(GAINS, inertia, w, (0.0, 0.0, 0.0), w, (0.0,) * 3, 0.01)
    expected = np.cross(w, np.multiply(inertia, w))
    np.testing.assert_allclose(torque, expected, atol=1e-12)


def test_controller_idles_when_armed_without_setpoint() -> None:
    c = ctl.CascadedController(X500)
    level = VehicleState(
        time_s=0.0,
        position_enu_m=(0.0, 0.0, 0.1),
        velocity_enu_m_s=(0.0, 0.0, 0.0),
        quat_enu_flu_wxyz=(1.0, 0.0, 0.0, 0.0),
        angular_velocity_flu_rad_s=(0.0, 0.0, 0.0),
    )
    cmd = c.update(None, dataclasses.replace(level, on_ground=True))
    assert cmd == (X500.idle_rotor_speed_rad_s,) * 4
    cmd = c.update(
        TrajectorySetpoint(velocity_enu_m_s=(0.0, 0.0, 0.0)), dataclasses.replace(level, on_ground=False)
    )
    thrust = sum(X500.k_thrust_n_per_rad2_s2 * w * w for w in cmd)
    assert thrust == pytest.approx(X500.weight_n, rel=1e-9)
