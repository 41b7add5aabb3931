"""The PyBullet quadrotor flown by its cascaded controller: physical quantities, not "it ran".

Each test simulates a few seconds at 240 Hz (about 35 us per tick), so the file takes seconds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator

import numpy as np
import pybullet as p
import pytest

from uasnav import frames
from uasnav.errors import SimError
from uasnav.sim.airframe import CF2X, STANDARD_GRAVITY_M_S2, X500, Airframe
from uasnav.sim.environment import WindParams
from uasnav.sim.pybullet_vehicle import PyBulletQuadrotor, add_ground_plane
from uasnav.sim.state import ControlLimits, TrajectorySetpoint

NAN = math.nan
RATE_HZ = 240
PRESETS = [X500, CF2X]


@pytest.fixture
def client() -> Iterator[int]:
    cid = p.connect(p.DIRECT)
    add_ground_plane(cid)
    yield cid
    p.disconnect(cid)


def _hold(z_m: float, x_m: float = 0.0, y_m: float = 0.0) -> TrajectorySetpoint:
    return TrajectorySetpoint(position_enu_m=(x_m, y_m, z_m))


def _seconds(s: float) -> int:
    return round(s * RATE_HZ)


@pytest.mark.parametrize("airframe", PRESETS, ids=lambda a: a.name)
def test_hover_thrust_equals_weight_within_1_percent(client: int, airframe: Airframe) -> None:
    vehicle = PyBulletQuadrotor(client, airframe, initial_position_enu_m=(0.0, 0.0, 5.0))
    vehicle.advance(_hold(5.0), armed=True, ticks=_seconds(5.0))
    thrusts = []
    for _ in range(_seconds(1.0)):
        state = vehicle.step(_hold(5.0), armed=True)
        thrusts.append(vehicle.thrust_n)
    weight = airframe.mass_kg * STANDARD_GRAVITY_M_S2
    assert np.mean(thrusts) == pytest.approx(weight, rel=0.01)
    assert max(abs(t - weight) for t in thrusts) < 0.01 * weight
    # Individual motors at the hover speed of the airframe.
    np.testing.assert_allclose(state.motor_speeds_rad_s, airframe.hover_rotor_speed_rad_s, rtol=0.01)
    assert state.position_enu_m[2] == pytest.approx(5.0, abs=0.02)
    assert not state.on_ground


def test_free_fall_follows_z0_minus_half_g_t_squared(client: int) -> None:
    no_drag = dataclasses.replace(
        X500, drag_linear_n_s_per_m=(0.0,) * 3, drag_quadratic_n_s2_per_m2=(0.0,) * 3
    )
    z0 = 30.0
    vehicle = PyBulletQuadrotor(client, no_drag, initial_position_enu_m=(0.0, 0.0, z0))
    for k in range(1, _seconds(2.0) + 1):
        state = vehicle.step(None, armed=False)
        t = k / RATE_HZ
        z = state.position_enu_m[2]
        # PyBullet integrates semi-implicit Euler: z_k = z0 - g dt^2 k (k + 1) / 2 exactly, which
        # is the parabola z0 - g t^2 / 2 offset by g dt t / 2 (4 cm after 2 s at 240 Hz).
        dt = 1.0 / RATE_HZ
        assert z == pytest.approx(z0 - STANDARD_GRAVITY_M_S2 * dt * dt * k * (k + 1) / 2, abs=1e-9)
        assert (
            abs(z - (z0 - 0.5 * STANDARD_GRAVITY_M_S2 * t * t)) <= STANDARD_GRAVITY_M_S2 * dt * t / 2 + 1e-9
        )
        assert state.velocity_enu_m_s[2] == pytest.approx(-STANDARD_GRAVITY_M_S2 * t, rel=1e-6)
        assert state.motor_speeds_rad_s == (0.0, 0.0, 0.0, 0.0)
    assert state.acceleration_enu_m_s2[2] == pytest.approx(-STANDARD_GRAVITY_M_S2, rel=1e-6)


def test_falling_with_drag_decelerates_by_drag_over_mass(client: int) -> None:
    vehicle = PyBulletQuadrotor(client, X500, initial_position_enu_m=(0.0, 0.0, 40.0))
    state = vehicle.advance(None, armed=False, ticks=_seconds(2.0))
    vz = state.velocity_enu_m_s[2]
    drag_n = X500.drag_linear_n_s_per_m[2] * abs(vz) + X500.drag_quadratic_n_s2_per_m2[2] * vz * vz
    state = vehicle.step(None, armed=False)
    assert state.acceleration_enu_m_s2[2] == pytest.approx(
        -STANDARD_GRAVITY_M_S2 + drag_n / X500.mass_kg, rel=0.01
    )
    assert vz > -STANDARD_GRAVITY_M_S2 * 2.0  # slower than the vacuum fall


def test_speeding_up_the_ccw_motors_yaws_the_body_clockwise(client: int) -> None:
    # Motors 0 and 1 spin CCW (seen from above); their reaction turns the body CW: ENU yaw falls.
    vehicle = PyBulletQuadrotor(
        client, X500, initial_position_enu_m=(0.0, 0.0, 20.0), initial_yaw_enu_rad=0.3
    )
    w_hover = X500.hover_rotor_speed_rad_s
    w_ccw, w_cw = w_hover * 1.05, w_hover * math.sqrt(2.0 - 1.05**2)  # same total thrust
    for _ in range(_seconds(0.5)):
        state = vehicle.step_motor_commands((w_ccw, w_ccw, w_cw, w_cw))
    assert state.angular_velocity_flu_rad_s[2] < -0.1
    assert abs(state.angular_velocity_flu_rad_s[0]) < 1e-6 and abs(state.angular_velocity_flu_rad_s[1]) < 1e-6
    assert vehicle.yaw_enu_rad < 0.3 - 0.02
    # Expected yaw acceleration from the reaction torques alone: tau_z / I_zz.
    w = state.motor_speeds_rad_s
    tau_z = X500.k_torque_n_m_per_rad2_s2 * (-(w[0] ** 2) - w[1] ** 2 + w[2] ** 2 + w[3] ** 2)
    w_z_before = state.angular_velocity_flu_rad_s[2]
    state = vehicle.step_motor_commands((w_ccw, w_ccw, w_cw, w_cw))
    alpha = (state.angular_velocity_flu_rad_s[2] - w_z_before) * RATE_HZ
    assert alpha == pytest.approx(tau_z / X500.inertia_zz_kg_m2, rel=0.02)


def test_body_torques_act_in_the_body_frame(client: int) -> None:
    # Yawed 90 deg (body x points north), the left motors (1 and 2) faster: positive roll about
    # body x, which is world +y (north).
    vehicle = PyBulletQuadrotor(
        client, X500, initial_position_enu_m=(0.0, 0.0, 20.0), initial_yaw_enu_rad=math.pi / 2
    )
    w = X500.hover_rotor_speed_rad_s
    for _ in range(_seconds(0.1)):
        state = vehicle.step_motor_commands((w * 0.98, w * 1.02, w * 1.02, w * 0.98))
    wx, wy, wz = state.angular_velocity_flu_rad_s
    assert wx > 0.1 and abs(wy) < 1e-3 * wx and abs(wz) < 1e-3 * wx
    _, ang_world = p.getBaseVelocity(vehicle.body_id, physicsClientId=client)
    assert ang_world[1] == pytest.approx(wx, rel=1e-6)
    assert abs(ang_world[0]) < 1e-3 * wx


@pytest.mark.parametrize("airframe", PRESETS, ids=lambda a: a.name)
def test_velocity_step_settles_within_2_5_s_with_overshoot_below_10_percent(
    client: int, airframe: Airframe
) -> None:
    """0 -> 3 m/s east at 10 m: 5 % settling < 2.5 s, overshoot < 10 %, altitude within 0.3 m,
    tilt within the (binding) 20 deg limit. Measured: x500 1.36 s / 1.1 %, cf2x 2.01 s / none
    (its drag-to-mass ratio is twice the x500's, so the integrator carries more)."""
    limits = ControlLimits(max_tilt_rad=math.radians(20.0))
    vehicle = PyBulletQuadrotor(client, airframe, limits=limits, initial_position_enu_m=(0.0, 0.0, 10.0))
    vehicle.advance(_hold(10.0), armed=True, ticks=_seconds(3.0))
    setpoint = TrajectorySetpoint(position_enu_m=(NAN, NAN, 10.0), velocity_enu_m_s=(3.0, 0.0, NAN))
    t0 = vehicle.time_s
    speeds, times, tilts, tilt_sps = [], [], [], []
    for _ in range(_seconds(5.0)):
        state = vehicle.step(setpoint, armed=True)
        times.append(state.time_s - t0)
        speeds.append(state.velocity_enu_m_s[0])
        tilts.append(vehicle.tilt_rad)
        tilt_sps.append(vehicle.controller.tilt_sp_rad)
        assert abs(state.position_enu_m[2] - 10.0) < 0.3
        assert abs(state.velocity_enu_m_s[1]) < 0.05
    outside = [t for t, v in zip(times, speeds, strict=True) if abs(v - 3.0) > 0.15]
    settling_s = max(outside)
    overshoot = (max(speeds) - 3.0) / 3.0
    assert settling_s < 2.5, f"5 % settling time {settling_s:.2f} s"
    assert overshoot < 0.10, f"overshoot {overshoot:.1%}"
    assert max(tilt_sps) <= math.radians(20.0) + 1e-9
    assert max(tilt_sps) == pytest.approx(math.radians(20.0))  # the limit did bind
    assert max(tilts) < math.radians(20.0) * 1.05  # attitude tracking overshoot under 5 %
    assert speeds[-1] == pytest.approx(3.0, abs=0.05)


def test_takeoff_to_a_position_reaches_and_holds_it_within_limits(client: int) -> None:
    vehicle = PyBulletQuadrotor(client, X500)
    state = vehicle.step(None, armed=False)
    assert state.on_ground
    assert state.position_enu_m[2] == pytest.approx(X500.rest_height_m, abs=0.01)
    target = (12.0, -6.0, 8.0)
    setpoint = _hold(target[2], target[0], target[1])
    limits = vehicle.limits
    max_h_speed = max_climb = 0.0
    for _ in range(_seconds(12.0)):
        state = vehicle.step(setpoint, armed=True)
        vx, vy, vz = state.velocity_enu_m_s
        max_h_speed = max(max_h_speed, math.hypot(vx, vy))
        max_climb = max(max_climb, vz)
    assert not state.on_ground
    error = np.subtract(state.position_enu_m, target)
    assert np.linalg.norm(error) < 0.05
    assert max_h_speed < limits.cruise_speed_m_s * 1.05
    assert max_climb < limits.max_climb_m_s * 1.05
    # Held: no drift over the next 2 s.
    for _ in range(_seconds(2.0)):
        state = vehicle.step(setpoint, armed=True)
        assert np.linalg.norm(np.subtract(state.position_enu_m, target)) < 0.05


@pytest.mark.parametrize(("dz_m", "limit_name"), [(30.0, "max_climb_m_s"), (-30.0, "max_descent_m_s")])
def test_climb_and_descent_rates_respect_the_limits(client: int, dz_m: float, limit_name: str) -> None:
    limits = ControlLimits(max_climb_m_s=2.0, max_descent_m_s=1.0)
    vehicle = PyBulletQuadrotor(client, X500, limits=limits, initial_position_enu_m=(0.0, 0.0, 40.0))
    vehicle.advance(_hold(40.0), armed=True, ticks=_seconds(2.0))
    rates = [vehicle.step(_hold(40.0 + dz_m), armed=True).velocity_enu_m_s[2] for _ in range(_seconds(8.0))]
    limit = getattr(limits, limit_name)
    peak = max(rates) if dz_m > 0 else -min(rates)
    assert peak < limit * 1.03
    assert peak > limit * 0.97  # and the vehicle does fly at the limit
    # Change the limits in flight: the new rate applies.
    vehicle.set_limits(dataclasses.replace(limits, **{limit_name: limit / 2}))
    vehicle.advance(_hold(40.0 + 2 * dz_m), armed=True, ticks=_seconds(3.0))
    assert abs(vehicle.state.velocity_enu_m_s[2]) == pytest.approx(limit / 2, rel=0.03)


def test_disarmed_means_no_thrust(client: int) -> None:
    vehicle = PyBulletQuadrotor(client, X500)
    for _ in range(_seconds(1.0)):
        state = vehicle.step(_hold(10.0), armed=False)
        assert vehicle.thrust_n == 0.0
        assert state.motor_speeds_rad_s == (0.0, 0.0, 0.0, 0.0)
    assert state.on_ground
    assert state.position_enu_m[2] == pytest.approx(X500.rest_height_m, abs=0.01)
    # Armed without a setpoint: idle spin, still on the ground.
    state = vehicle.advance(None, armed=True, ticks=_seconds(1.0))
    assert state.motor_speeds_rad_s == pytest.approx((X500.idle_rotor_speed_rad_s,) * 4, rel=1e-3)
    assert state.on_ground
    # Disarmed in flight: the rotors spin down with the motor lag and the vehicle falls.
    vehicle.advance(_hold(10.0), armed=True, ticks=_seconds(8.0))
    assert vehicle.state.position_enu_m[2] == pytest.approx(10.0, abs=0.1)
    tau = X500.motor_time_constant_s
    state = vehicle.advance(_hold(10.0), armed=False, ticks=_seconds(5 * tau))
    assert vehicle.thrust_n < 0.01 * X500.weight_n * 1.01
    state = vehicle.advance(_hold(10.0), armed=False, ticks=_seconds(0.5))
    assert state.velocity_enu_m_s[2] < -3.0


def test_motor_lag_in_the_vehicle_is_the_exact_first_order_response(client: int) -> None:
    vehicle = PyBulletQuadrotor(client, X500, initial_position_enu_m=(0.0, 0.0, 50.0))
    command = (700.0, 600.0, 500.0, 400.0)
    tau = X500.motor_time_constant_s
    for k in range(1, 30):
        state = vehicle.step_motor_commands(command)
        expected = [c * (1.0 - math.exp(-k / RATE_HZ / tau)) for c in command]
        np.testing.assert_allclose(state.motor_speeds_rad_s, expected, rtol=1e-12)


def test_steady_wind_tilts_the_vehicle_into_the_wind_and_it_holds_position(client: int) -> None:
    wind = WindParams(steady_enu_m_s=(6.0, 0.0, 0.0))  # air moving east: wind from the west
    vehicle = PyBulletQuadrotor(client, X500, wind=wind, initial_position_enu_m=(0.0, 0.0, 10.0))
    state = vehicle.advance(_hold(10.0), armed=True, ticks=_seconds(10.0))
    for _ in range(_seconds(2.0)):
        state = vehicle.step(_hold(10.0), armed=True)
        assert np.linalg.norm(state.position_enu_m) == pytest.approx(10.0, abs=0.05)
    r = p.getMatrixFromQuaternion(p.getBasePositionAndOrientation(vehicle.body_id, physicsClientId=client)[1])
    body_z_east = r[2]
    assert body_z_east < 0.0  # leaning west, into the wind
    # The lean balances the drag of the air moving past the held vehicle (body nearly level).
    drag_n = X500.drag_linear_n_s_per_m[0] * 6.0 + X500.drag_quadratic_n_s2_per_m2[0] * 36.0
    assert math.atan2(-body_z_east, r[8]) == pytest.approx(math.atan2(drag_n, X500.weight_n), rel=0.1)


def _gusty_run(client: int, seed: int) -> np.ndarray:
    wind = WindParams(steady_enu_m_s=(2.0, 1.0, 0.0), gust_std_horizontal_m_s=1.5, gust_std_vertical_m_s=0.3)
    vehicle = PyBulletQuadrotor(client, X500, wind=wind, seed=seed, initial_position_enu_m=(0.0, 0.0, 10.0))
    positions = [vehicle.step(_hold(10.0), armed=True).position_enu_m for _ in range(_seconds(3.0))]
    vehicle.remove()
    return np.array(positions)


def test_gusts_are_seeded_and_disturb_the_vehicle(client: int) -> None:
    a = _gusty_run(client, seed=5)
    b = _gusty_run(client, seed=5)
    c = _gusty_run(client, seed=6)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-3
    assert np.abs(a[-1] - (0.0, 0.0, 10.0)).max() < 1.0  # disturbed, but held


def test_battery_sags_and_drains_in_flight(client: int) -> None:
    vehicle = PyBulletQuadrotor(client, X500, initial_position_enu_m=(0.0, 0.0, 5.0))
    rest = vehicle.state
    assert rest.battery_remaining == 1.0
    state = vehicle.advance(_hold(5.0), armed=True, ticks=_seconds(20.0))
    assert state.battery_voltage_v < rest.battery_voltage_v - 0.3  # sag under ~20 A
    assert 0.97 < state.battery_remaining < 0.995
    # Hover power: sum k_torque w^3 at the hover speed, through the drive efficiency.
    w = X500.hover_rotor_speed_rad_s
    electrical_w = 4 * X500.k_torque_n_m_per_rad2_s2 * w**3 / X500.battery.propulsion_efficiency
    electrical_w += X500.battery.avionics_power_w
    assert vehicle.battery.current_a * state.battery_voltage_v == pytest.approx(electrical_w, rel=0.03)
    climb = vehicle.advance(_hold(25.0), armed=True, ticks=_seconds(1.0))
    assert climb.battery_voltage_v < state.battery_voltage_v  # more load, more sag


def test_inconsistent_rates_are_rejected_at_construction(client: int) -> None:
    with pytest.raises(SimError, match=r"70.*240"):
        PyBulletQuadrotor(client, X500, physics_rate_hz=240, position_rate_hz=70)
    vehicle = PyBulletQuadrotor(client, X500, physics_rate_hz=400, position_rate_hz=100)
    assert vehicle.dt_s == pytest.approx(1 / 400)
    assert p.getPhysicsEngineParameters(physicsClientId=client)["fixedTimeStep"] == pytest.approx(1 / 400)


def test_two_simulations_in_one_process_do_not_interfere() -> None:
    def solo(setpoint: TrajectorySetpoint, airframe: Airframe) -> tuple[float, ...]:
        cid = p.connect(p.DIRECT)
        try:
            add_ground_plane(cid)
            v = PyBulletQuadrotor(cid, airframe, initial_position_enu_m=(0.0, 0.0, 3.0))
            return v.advance(setpoint, armed=True, ticks=_seconds(2.0)).position_enu_m
        finally:
            p.disconnect(cid)

    sp_a = TrajectorySetpoint(position_enu_m=(NAN, NAN, 3.0), velocity_enu_m_s=(2.0, 0.0, NAN))
    sp_b = _hold(6.0, -1.0, 1.0)
    ref_a, ref_b = solo(sp_a, X500), solo(sp_b, CF2X)
    ca, cb = p.connect(p.DIRECT), p.connect(p.DIRECT)
    try:
        add_ground_plane(ca)
        add_ground_plane(cb)
        va = PyBulletQuadrotor(ca, X500, initial_position_enu_m=(0.0, 0.0, 3.0))
        vb = PyBulletQuadrotor(cb, CF2X, initial_position_enu_m=(0.0, 0.0, 3.0), physics_rate_hz=240)
        for _ in range(_seconds(2.0)):  # interleaved, tick by tick
            sa = va.step(sp_a, armed=True)
            sb = vb.step(sp_b, armed=True)
    finally:
        p.disconnect(ca)
        p.disconnect(cb)
    assert sa.position_enu_m == ref_a  # bit-identical to running alone
    assert sb.position_enu_m == ref_b
    assert sa.position_enu_m[0] > 2.0 and sb.position_enu_m[2] > 4.0


def test_reset_replays_the_same_flight(client: int) -> None:
    vehicle = PyBulletQuadrotor(client, X500, initial_position_enu_m=(1.0, 2.0, 0.0), initial_yaw_enu_rad=1.0)
    first = vehicle.advance(_hold(4.0, 3.0, 2.0), armed=True, ticks=_seconds(2.0))
    vehicle.reset()
    assert vehicle.state.time_s == 0.0 and vehicle.state.on_ground
    again = vehicle.advance(_hold(4.0, 3.0, 2.0), armed=True, ticks=_seconds(2.0))
    assert again == first
    assert vehicle.yaw_enu_rad == pytest.approx(1.0, abs=0.01)  # NaN yaw: heading held


def test_landing_touches_down_gently_and_the_contact_is_detected(client: int) -> None:
    vehicle = PyBulletQuadrotor(client, X500, initial_position_enu_m=(2.0, 3.0, 4.0))
    vehicle.advance(_hold(4.0, 2.0, 3.0), armed=True, ticks=_seconds(3.0))
    land = TrajectorySetpoint(position_enu_m=(2.0, 3.0, NAN), velocity_enu_m_s=(NAN, NAN, -0.7))
    touchdown_s = None
    for _ in range(_seconds(8.0)):
        state = vehicle.step(land, armed=True)
        assert state.velocity_enu_m_s[2] > -0.7 * 1.1  # MPC_LAND_SPEED held to touchdown
        assert vehicle.tilt_rad < math.radians(3.0)
        if state.on_ground and touchdown_s is None:
            touchdown_s = state.time_s
            assert state.position_enu_m[2] == pytest.approx(X500.rest_height_m, abs=0.03)
    assert touchdown_s is not None
    # Resting on the plane: no bounce, no drift, no tipping, integrators held at zero.
    assert state.on_ground
    assert state.position_enu_m[2] == pytest.approx(X500.rest_height_m, abs=0.01)
    assert np.hypot(state.position_enu_m[0] - 2.0, state.position_enu_m[1] - 3.0) < 0.05
    assert vehicle.controller.velocity_integral_m_s2 == (0.0, 0.0, 0.0)
    assert vehicle.thrust_n < X500.weight_n


def test_yaw_setpoint_is_reached_and_yaw_rate_is_limited(client: int) -> None:
    limits = ControlLimits(max_yaw_rate_rad_s=math.radians(45.0))
    vehicle = PyBulletQuadrotor(client, X500, limits=limits, initial_position_enu_m=(0.0, 0.0, 5.0))
    vehicle.advance(_hold(5.0), armed=True, ticks=_seconds(2.0))
    turn = TrajectorySetpoint(position_enu_m=(0.0, 0.0, 5.0), yaw_enu_rad=math.radians(100.0))
    state = vehicle.advance(turn, armed=True, ticks=_seconds(4.0))
    assert vehicle.yaw_enu_rad == pytest.approx(math.radians(100.0), abs=math.radians(1.0))
    assert np.linalg.norm(np.subtract(state.position_enu_m, (0.0, 0.0, 5.0))) < 0.05
    # A yaw-rate-only command above the limit turns at the limit (clockwise: negative ENU rate).
    spin = TrajectorySetpoint(position_enu_m=(0.0, 0.0, 5.0), yaw_rate_rad_s=math.radians(-90.0))
    vehicle.advance(spin, armed=True, ticks=_seconds(1.0))
    rates = [vehicle.step(spin, armed=True).angular_velocity_flu_rad_s[2] for _ in range(_seconds(1.0))]
    assert np.mean(rates) == pytest.approx(math.radians(-45.0), rel=0.03)


def test_wind_can_change_in_flight(client: int) -> None:
    vehicle = PyBulletQuadrotor(client, X500, initial_position_enu_m=(0.0, 0.0, 10.0))
    vehicle.advance(_hold(10.0), armed=True, ticks=_seconds(2.0))
    vehicle.set_wind(WindParams(steady_enu_m_s=(0.0, 5.0, 0.0)))  # air moving north
    state = vehicle.advance(_hold(10.0), armed=True, ticks=_seconds(6.0))
    assert vehicle.wind_enu_m_s == (0.0, 5.0, 0.0)
    r = p.getMatrixFromQuaternion(p.getBasePositionAndOrientation(vehicle.body_id, physicsClientId=client)[1])
    assert r[5] < -0.02  # body z leans south, into the wind
    assert np.linalg.norm(np.subtract(state.position_enu_m, (0.0, 0.0, 10.0))) < 0.1
    assert state.battery_current_a > 5.0  # hovering x500 draws ~20 A


def test_a_sagging_battery_lowers_the_thrust_ceiling(client: int) -> None:
    def full_throttle_thrust(charge: float) -> tuple[float, float]:
        battery = dataclasses.replace(X500.battery, initial_charge_fraction=charge)
        vehicle = PyBulletQuadrotor(client, X500, battery=battery, initial_position_enu_m=(0.0, 0.0, 50.0))
        for _ in range(_seconds(0.3)):
            vehicle.step_motor_commands((2.0 * X500.max_rotor_speed_rad_s,) * 4)
        voltage = vehicle.battery.voltage_v
        thrust = vehicle.thrust_n
        vehicle.remove()
        return thrust, voltage

    thrust_full, v_full = full_throttle_thrust(1.0)
    thrust_low, v_low = full_throttle_thrust(0.1)
    assert v_low < v_full - 1.0
    # Rotor top speed scales with the supply voltage, thrust with its square.
    assert thrust_low / thrust_full == pytest.approx((v_low / v_full) ** 2, rel=0.01)
    assert thrust_full < 4 * X500.max_thrust_per_motor_n


@pytest.mark.parametrize("airframe", PRESETS, ids=lambda a: a.name)
def test_recovers_from_an_upside_down_start_losing_under_5_m(client: int, airframe: Airframe) -> None:
    vehicle = PyBulletQuadrotor(client, airframe, initial_position_enu_m=(0.0, 0.0, 30.0))
    upset = tuple(frames.quat_wxyz_from_euler_rpy(math.radians(175.0), 0.3, 0.5))
    vehicle.reset(attitude_wxyz=upset)  # type: ignore[arg-type]
    assert vehicle.tilt_rad > math.radians(150.0)
    lowest, level_at_s = 30.0, math.inf
    for _ in range(_seconds(8.0)):
        state = vehicle.step(_hold(30.0), armed=True)
        lowest = min(lowest, state.position_enu_m[2])
        if vehicle.tilt_rad < math.radians(5.0):
            level_at_s = min(level_at_s, state.time_s)
    assert level_at_s < 1.5
    assert lowest > 25.0
    assert np.linalg.norm(np.subtract(state.position_enu_m, (0.0, 0.0, 30.0))) < 0.1


def test_on_ground_means_touching_not_merely_near(client: int) -> None:
    vehicle = PyBulletQuadrotor(client, X500)
    assert vehicle.on_ground
    vehicle.reset(initial_position_enu_m=(0.0, 0.0, X500.rest_height_m + 0.004))
    vehicle.step(None, armed=False)
    # PyBullet reports a contact point ~4 mm apart (inside its margin); that is not touching.
    distances = [pt[8] for pt in p.getContactPoints(bodyA=vehicle.body_id, physicsClientId=client)]
    assert distances and min(distances) > 0.003
    assert not vehicle.on_ground
    state = vehicle.advance(None, armed=False, ticks=_seconds(0.3))  # drops onto the plane
    assert state.on_ground
