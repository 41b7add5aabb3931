"""Pure physics: rotors, quad-X allocation and mixing, motor lag, drag, rotations, airframes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uasnav import frames
from uasnav.errors import ConfigError
from uasnav.sim import dynamics as dyn
from uasnav.sim.airframe import (
    AIRFRAMES,
    CF2X,
    MOTOR_SPIN_CCW,
    STANDARD_GRAVITY_M_S2,
    X500,
    Airframe,
    airframe_preset,
)

PRESETS = [X500, CF2X]


# --- airframes --------------------------------------------------------------------------------


def test_presets_have_the_published_constants() -> None:
    assert X500.mass_kg == pytest.approx(2.0)
    assert X500.k_thrust_n_per_rad2_s2 == pytest.approx(8.54858e-06)
    assert X500.torque_per_thrust_m == pytest.approx(0.016)
    assert X500.arm_length_m == pytest.approx(0.246, abs=1e-3)
    # cf2x: gym-pybullet-drones' kf 3.16e-10 N/rpm^2 is 2.88e-8 N/(rad/s)^2; thrust-to-weight 2.25.
    assert CF2X.mass_kg == pytest.approx(0.027)
    assert CF2X.k_thrust_n_per_rad2_s2 == pytest.approx(2.8815e-8, rel=1e-4)
    assert CF2X.thrust_to_weight == pytest.approx(2.25, rel=1e-9)
    for airframe in PRESETS:
        w = airframe.hover_rotor_speed_rad_s
        assert 4 * airframe.k_thrust_n_per_rad2_s2 * w * w == pytest.approx(
            airframe.mass_kg * STANDARD_GRAVITY_M_S2
        )
        assert airframe.idle_rotor_speed_rad_s < w < airframe.max_rotor_speed_rad_s


def test_preset_lookup_names_valid_presets() -> None:
    assert airframe_preset("x500") is X500
    with pytest.raises(ConfigError, match=r"'x5000'.*cf2x, x500"):
        airframe_preset("x5000")
    assert set(AIRFRAMES) == {"x500", "cf2x"}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"mass_kg": -1.0}, "mass_kg must be finite and > 0"),
        ({"mass_kg": 4.0}, "thrust-to-weight 0.87"),
        ({"motor_time_constant_s": 0.0}, "motor_time_constant_s"),
        ({"inertia_zz_kg_m2": 1.0}, "triangle inequality"),
        ({"idle_rotor_speed_rad_s": 2000.0}, "idle_rotor_speed_rad_s"),
        ({"drag_linear_n_s_per_m": (0.1, -0.1, 0.1)}, "drag_linear_n_s_per_m"),
    ],
)
def test_airframe_validation_names_the_bad_value(change: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        dataclasses.replace(X500, **change)  # type: ignore[arg-type]


def test_motor_positions_follow_the_documented_quad_x_order() -> None:
    pos = X500.motor_positions_flu_m()
    # 0 front right, 1 rear left, 2 front left, 3 rear right (FLU: y is left).
    assert pos[0][0] > 0 and pos[0][1] < 0
    assert pos[1][0] < 0 and pos[1][1] > 0
    assert pos[2][0] > 0 and pos[2][1] > 0
    assert pos[3][0] < 0 and pos[3][1] < 0
    for x, y, z in pos:
        assert math.hypot(x, y) == pytest.approx(X500.arm_length_m)
        assert z == 0.0
    assert MOTOR_SPIN_CCW == (1, 1, -1, -1)


# --- rotors and allocation ----------------------------------------------------------------------


def test_rotor_thrust_and_reaction_torque() -> None:
    assert dyn.rotor_thrust_n(2e-6, 500.0) == pytest.approx(0.5)
    # A CCW rotor turns the body CW (negative about +z); a CW rotor the other way.
    assert dyn.rotor_reaction_torque_n_m(1e-7, 500.0, 1) == pytest.approx(-0.025)
    assert dyn.rotor_reaction_torque_n_m(1e-7, 500.0, -1) == pytest.approx(0.025)


@pytest.mark.parametrize("airframe", PRESETS, ids=lambda a: a.name)
def test_wrench_matches_the_cross_product_reference(airframe: Airframe) -> None:
    rng = np.random.default_rng(3)
    geometry = dyn.quad_geometry(airframe)
    for _ in range(20):
        thrusts = rng.uniform(0, airframe.max_thrust_per_motor_n, 4)
        ref_force = np.zeros(3)
        ref_torque = np.zeros(3)
        for i, (pos, f) in enumerate(zip(airframe.motor_positions_flu_m(), thrusts, strict=True)):
            force = np.array([0.0, 0.0, f])
            ref_force += force
            ref_torque += np.cross(pos, force)
            ref_torque[2] += -MOTOR_SPIN_CCW[i] * airframe.torque_per_thrust_m * f
        got = dyn.wrench_from_thrusts(geometry, tuple(thrusts))  # type: ignore[arg-type]
        np.testing.assert_allclose(got, [ref_force[2], *ref_torque], rtol=1e-12, atol=1e-15)


def test_unsaturated_mixing_is_the_exact_inverse_of_allocation() -> None:
    geometry = dyn.quad_geometry(X500)
    thrust, torque = 20.0, (0.3, -0.2, 0.05)
    f = dyn.mix(geometry, thrust, torque, 0.0, X500.max_thrust_per_motor_n)
    np.testing.assert_allclose(dyn.wrench_from_thrusts(geometry, f), (thrust, *torque), atol=1e-12)


def test_mixing_keeps_thrust_and_tilt_over_yaw_when_saturated() -> None:
    geometry = dyn.quad_geometry(X500)
    f_max = X500.max_thrust_per_motor_n
    thrust = X500.weight_n
    # A yaw demand far beyond what the motors can give at hover thrust.
    f = dyn.mix(geometry, thrust, (0.2, 0.0, 5.0), 0.0, f_max)
    t, tx, ty, tz = dyn.wrench_from_thrusts(geometry, f)
    assert all(0.0 <= fi <= f_max + 1e-12 for fi in f)
    assert t == pytest.approx(thrust, rel=1e-9)
    assert tx == pytest.approx(0.2, rel=1e-9)
    assert ty == pytest.approx(0.0, abs=1e-9)
    assert 0.0 < tz < 5.0  # yaw gets what room is left, with the right sign
    assert max(f) == pytest.approx(f_max) or min(f) == pytest.approx(0.0)


def test_mixing_scales_roll_pitch_only_when_their_spread_exceeds_the_range() -> None:
    geometry = dyn.quad_geometry(X500)
    f_max = X500.max_thrust_per_motor_n
    f = dyn.mix(geometry, 2.0 * X500.weight_n, (50.0, 0.0, 0.0), 0.0, f_max)
    t, tx, ty, _ = dyn.wrench_from_thrusts(geometry, f)
    assert all(0.0 <= fi <= f_max + 1e-12 for fi in f)
    # Maximum roll torque: left motors full, right motors off.
    assert tx == pytest.approx(2 * f_max * X500.arm_length_m * math.sqrt(0.5), rel=1e-9)
    assert ty == pytest.approx(0.0, abs=1e-9)
    assert t == pytest.approx(2 * f_max, rel=1e-9)


def test_rotor_speeds_from_thrusts_inverts_thrust() -> None:
    speeds = dyn.rotor_speeds_from_thrusts(X500.k_thrust_n_per_rad2_s2, (1.0, 2.0, 4.0, 0.0))
    thrusts = [dyn.rotor_thrust_n(X500.k_thrust_n_per_rad2_s2, w) for w in speeds]
    np.testing.assert_allclose(thrusts, (1.0, 2.0, 4.0, 0.0), rtol=1e-12)


# --- motor lag --------------------------------------------------------------------------------


@pytest.mark.parametrize("dt_s", [1 / 240, 1 / 1000, 0.01])
def test_motor_lag_is_the_exact_first_order_step_response(dt_s: float) -> None:
    tau = 0.02
    a = dyn.motor_lag_factor(tau, dt_s)
    w: dyn.Vec4 = (0.0, 100.0, 0.0, 0.0)
    cmd: dyn.Vec4 = (800.0, 100.0, 400.0, 0.0)
    for k in range(1, 40):
        w = dyn.motor_lag_step(w, cmd, a)
        t = k * dt_s
        assert w[0] == pytest.approx(800.0 * (1.0 - math.exp(-t / tau)), rel=1e-12)
        assert w[1] == pytest.approx(100.0)
        assert w[2] == pytest.approx(400.0 * (1.0 - math.exp(-t / tau)), rel=1e-12)


def test_shaft_power_is_torque_times_speed() -> None:
    k_q = X500.k_torque_n_m_per_rad2_s2
    w = (700.0, 710.0, 720.0, 730.0)
    assert dyn.rotor_shaft_power_w(k_q, w) == pytest.approx(sum(k_q * wi**2 * wi for wi in w))


# --- drag -------------------------------------------------------------------------------------


def test_drag_opposes_air_velocity_with_linear_and_quadratic_parts() -> None:
    lin, quad = (0.25, 0.25, 0.3), (0.03, 0.03, 0.06)
    fx, fy, fz = dyn.body_drag_flu_n((3.0, -2.0, 0.0), lin, quad)
    assert fx == pytest.approx(-(0.25 * 3.0 + 0.03 * 9.0))
    assert fy == pytest.approx(0.25 * 2.0 + 0.03 * 4.0)
    assert fz == 0.0
    # Doubling the speed more than doubles the drag (quadratic part).
    f2 = dyn.body_drag_flu_n((6.0, 0.0, 0.0), lin, quad)[0]
    assert abs(f2) > 2.0 * abs(fx)


# --- rotations --------------------------------------------------------------------------------


def test_float_rotations_match_the_numpy_reference_in_frames() -> None:
    rng = np.random.default_rng(11)
    for _ in range(50):
        q = frames.quat_normalize(rng.normal(size=4))
        r = dyn.rotation_matrix_from_quat(*q)
        ref = frames.rotation_matrix_from_quat_wxyz(q)
        np.testing.assert_allclose(np.array(r).reshape(3, 3), ref, atol=1e-12)
        q_back = dyn.quat_from_rotation_matrix(r)
        np.testing.assert_allclose(q_back, frames.quat_wxyz_from_rotation_matrix(ref), atol=1e-9)
        v = tuple(rng.normal(size=3))
        np.testing.assert_allclose(dyn.rotate(r, v), ref @ v, atol=1e-12)  # type: ignore[arg-type]
        np.testing.assert_allclose(dyn.rotate_transposed(r, v), ref.T @ v, atol=1e-12)  # type: ignore[arg-type]
        q2 = frames.quat_normalize(rng.normal(size=4))
        np.testing.assert_allclose(
            dyn.quat_multiply(tuple(q), tuple(q2)),  # type: ignore[arg-type]
            frames.quat_multiply_wxyz(q, q2),
            atol=1e-12,
        )
    roll, pitch, yaw = 0.1, -0.2, 2.5
    r = dyn.rotation_matrix_from_quat(*frames.quat_wxyz_from_euler_rpy(roll, pitch, yaw))
    assert dyn.yaw_from_rotation_matrix(r) == pytest.approx(yaw)
    assert dyn.tilt_from_rotation_matrix(r) == pytest.approx(math.acos(math.cos(roll) * math.cos(pitch)))


@pytest.mark.parametrize("airframe", PRESETS, ids=lambda a: a.name)
def test_mixing_priorities_hold_for_random_demands(airframe: Airframe) -> None:
    """Random wrenches: always within the motor range; exact when feasible; otherwise roll and
    pitch exact whenever their spread fits, thrust exact whenever roll/pitch leave room, yaw
    never of the wrong sign nor larger than asked."""
    rng = np.random.default_rng(42)
    geometry = dyn.quad_geometry(airframe)
    lo = airframe.k_thrust_n_per_rad2_s2 * airframe.idle_rotor_speed_rad_s**2
    hi = airframe.max_thrust_per_motor_n
    a_inv = np.linalg.inv(dyn.allocation_matrix(airframe))
    arm = airframe.arm_length_m * math.sqrt(0.5)
    for _ in range(500):
        thrust = rng.uniform(0.0, 4.2 * hi)
        torque = rng.normal(0.0, 1.0, 3) * np.array([hi * arm, hi * arm, hi * airframe.torque_per_thrust_m])
        f = np.array(dyn.mix(geometry, thrust, tuple(torque), lo, hi))  # type: ignore[arg-type]
        assert np.all(f >= lo - 1e-12) and np.all(f <= hi + 1e-12)
        got = np.array(dyn.wrench_from_thrusts(geometry, tuple(f)))  # type: ignore[arg-type]
        exact = a_inv @ np.array([thrust, *torque])
        if np.all(exact >= lo) and np.all(exact <= hi):
            np.testing.assert_allclose(got, [thrust, *torque], rtol=1e-9, atol=1e-12)
            continue
        rp = a_inv[:, 1:3] @ torque[:2]
        if rp.max() - rp.min() <= hi - lo:
            np.testing.assert_allclose(got[1:3], torque[:2], rtol=1e-9, atol=1e-12)
            collective = thrust / 4.0 + rp
            if collective.min() >= lo and collective.max() <= hi:
                assert got[0] == pytest.approx(thrust, rel=1e-9)
        assert got[3] * torque[2] >= -1e-12
        assert abs(got[3]) <= abs(torque[2]) + 1e-12
