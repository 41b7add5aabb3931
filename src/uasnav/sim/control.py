"""Cascaded multicopter control, PX4-style, as pure laws plus one small stateful runner.

Cascade (PX4's ``mc_pos_control`` -> ``mc_att_control`` -> ``mc_rate_control`` -> mixer):

1. position P -> velocity setpoint (speed-limited: horizontal ``cruise_speed_m_s``, vertical
   ``max_climb_m_s`` / ``max_descent_m_s``);
2. velocity PID (integral with anti-windup, derivative on the measured acceleration) ->
   acceleration setpoint (horizontal ``max_accel_xy_m_s2`` and the tilt limit, vertical
   ``max_accel_up_m_s2`` / ``max_accel_down_m_s2``);
3. acceleration -> thrust vector ``m (a + g)``, tilt-limited (``max_tilt_rad``) keeping the
   vertical component -> attitude setpoint (body z along the thrust, heading = yaw setpoint) and
   collective thrust (the thrust vector projected on the current body z);
4. attitude P on the quaternion error, roll/pitch prioritised over yaw (PX4's reduced attitude)
   -> body-rate setpoint;
5. body-rate PID -> angular acceleration -> torque ``J a + w x J w``;
6. mixing (:func:`uasnav.sim.dynamics.mix`) -> motor speeds.

Gains are in normalised units (accelerations, angular accelerations), so the same gains fly
both airframes: mass and inertia enter only in steps 3 and 5, and the hover thrust is exactly
``mass_kg * g`` of the airframe. Loops 1-3 run at ``position_rate_hz`` (by default the fastest
whole fraction of the physics rate up to 100 Hz: 80 Hz at 240 Hz; PX4 runs them at its
estimator rate, ~50-100 Hz), loops 4-6 at the physics rate.

All laws are pure functions of (gains/limits, state, setpoint) on plain floats; the integrators
live in :class:`CascadedController`, which only sequences the laws and holds their state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uasnav.errors import ConfigError, SimError
from uasnav.sim.airframe import STANDARD_GRAVITY_M_S2, Airframe
from uasnav.sim.dynamics import (
    Mat3,
    Quat,
    Vec3,
    Vec4,
    mix,
    quad_geometry,
    quat_conjugate,
    quat_from_rotation_matrix,
    quat_multiply,
    rotate_transposed,
    rotation_matrix_from_quat,
    rotor_speeds_from_thrusts,
    wrench_from_thrusts,
    yaw_from_rotation_matrix,
)
from uasnav.sim.state import ControlLimits, TrajectorySetpoint, VehicleState

_MIN_VERTICAL_ACCEL_FRACTION = 0.1  # PX4's MPC_THR_MIN-like floor: always push up a little
DEFAULT_MAX_POSITION_RATE_HZ = 100.0  # outer loops: PX4 runs them at its estimator rate, 50-100 Hz


@dataclass(frozen=True)
class ControlGains:
    """Gains of the cascade, normalised (PX4's MPC_* and MC_* names in comments)."""

    position_p_xy: float = 0.95  # MPC_XY_P, 1/s
    position_p_z: float = 1.0  # MPC_Z_P, 1/s
    # PX4 defaults are 1.8 / 0.4; tuned up here so the integral carries the rotor drag of
    # both airframes quickly (x500 0 -> 3 m/s: 5 % settling 1.1 s, overshoot 3 %).
    velocity_p_xy: float = 2.5  # MPC_XY_VEL_P_ACC, 1/s
    velocity_i_xy: float = 1.0  # MPC_XY_VEL_I_ACC, 1/s^2
    velocity_d_xy: float = 0.2  # MPC_XY_VEL_D_ACC, s (on measured acceleration)
    velocity_p_z: float = 4.0  # MPC_Z_VEL_P_ACC
    velocity_i_z: float = 2.0  # MPC_Z_VEL_I_ACC
    velocity_d_z: float = 0.0  # MPC_Z_VEL_D_ACC
    velocity_integral_limit_m_s2: float = 4.0
    attitude_p_roll_pitch: float = 6.5  # MC_ROLL_P / MC_PITCH_P, 1/s
    attitude_p_yaw: float = 2.8  # MC_YAW_P, 1/s
    rate_p: Vec3 = (22.0, 22.0, 10.0)  # 1/s (angular acceleration per rate error)
    rate_i: Vec3 = (8.0, 8.0, 1.0)  # 1/s^2 (yaw: little to carry, slow to unwind)
    rate_d: Vec3 = (0.3, 0.3, 0.0)  # dimensionless (on measured angular acceleration)
    rate_integral_limit_rad_s2: float = 20.0
    max_rate_roll_pitch_rad_s: float = math.radians(220.0)  # MC_ROLLRATE_MAX
    max_rate_yaw_rad_s: float = math.radians(200.0)  # MC_YAWRATE_MAX

    def __post_init__(self) -> None:
        for key, value in self.__dict__.items():
            values = value if isinstance(value, tuple) else (value,)
            if len(values) not in (1, 3) or not all(math.isfinite(v) and v >= 0.0 for v in values):
                raise ConfigError(f"control gain {key} must be finite and >= 0, got {value!r}")


def validate_limits(limits: ControlLimits) -> ControlLimits:
    """The limits, or a ConfigError naming the first one that is not a positive finite number."""
    for key, value in limits.__dict__.items():
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
            raise ConfigError(f"control limit {key} must be a finite number > 0, got {value!r}")
    if limits.max_tilt_rad >= math.pi / 2:
        raise ConfigError(f"control limit max_tilt_rad must be < pi/2, got {limits.max_tilt_rad!r}")
    return limits


def loop_decimation(physics_rate_hz: float, loop_rate_hz: float, loop_name: str) -> int:
    """Physics ticks per run of a loop; SimError unless the loop rate divides the physics rate."""
    if not (math.isfinite(loop_rate_hz) and loop_rate_hz > 0.0):
        raise SimError(f"{loop_name} rate must be > 0 Hz, got {loop_rate_hz!r}")
    ratio = physics_rate_hz / loop_rate_hz
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise SimError(
            f"{loop_name} rate {loop_rate_hz} Hz does not divide the physics rate {physics_rate_hz} Hz "
            f"(ratio {ratio:.4g} is not a whole number >= 1); pick a divisor such as "
            f"{physics_rate_hz / max(1, math.ceil(ratio)):.6g} Hz"
        )
    return n


# --- 1. position -> velocity ------------------------------------------------------------------


def velocity_setpoint(
    gains: ControlGains,
    limits: ControlLimits,
    position_enu_m: Vec3,
    setpoint: TrajectorySetpoint,
) -> Vec3:
    """Velocity setpoint (ENU, m/s; NaN where neither position nor velocity is controlled).

    Per axis: a finite position component gives ``P (p_sp - p)`` plus the velocity component as
    feed-forward when finite; otherwise the velocity component itself. Horizontal speed is
    limited to ``cruise_speed_m_s`` under position control and ``max_speed_xy_m_s`` otherwise
    (keeping direction); vertical to ``[-max_descent_m_s, max_climb_m_s]``.
    """
    px_sp, py_sp, pz_sp = setpoint.position_enu_m
    vx_ff, vy_ff, vz_ff = setpoint.velocity_enu_m_s
    px, py, pz = position_enu_m
    position_xy = px_sp == px_sp and py_sp == py_sp  # NaN != NaN
    if position_xy:
        vx = gains.position_p_xy * (px_sp - px) + (vx_ff if vx_ff == vx_ff else 0.0)
        vy = gains.position_p_xy * (py_sp - py) + (vy_ff if vy_ff == vy_ff else 0.0)
        max_xy = limits.cruise_speed_m_s
    else:
        vx, vy = vx_ff, vy_ff
        max_xy = limits.max_speed_xy_m_s
    if vx == vx and vy == vy:
        speed = math.hypot(vx, vy)
        if speed > max_xy:
            vx, vy = vx * max_xy / speed, vy * max_xy / speed
    if pz_sp == pz_sp:
        vz = gains.position_p_z * (pz_sp - pz) + (vz_ff if vz_ff == vz_ff else 0.0)
    else:
        vz = vz_ff
    if vz == vz:
        vz = min(limits.max_climb_m_s, max(-limits.max_descent_m_s, vz))
    return (vx, vy, vz)


# --- 2. velocity -> acceleration --------------------------------------------------------------


def acceleration_setpoint(
    gains: ControlGains,
    limits: ControlLimits,
    velocity_enu_m_s: Vec3,
    acceleration_enu_m_s2: Vec3,
    velocity_sp_enu_m_s: Vec3,
    acceleration_ff_enu_m_s2: Vec3,
    integral_m_s2: Vec3,
    dt_s: float,
) -> tuple[Vec3, Vec3]:
    """Velocity PID: ``(acceleration setpoint ENU m/s^2, new integral ENU m/s^2)``.

    Axes whose velocity setpoint is NaN are open-loop: their acceleration is the feed-forward
    (0 when NaN too) and their integral is kept. Limits: vertical ``[-max_accel_down_m_s2,
    max_accel_up_m_s2]``, horizontal ``max_accel_xy_m_s2`` and the tilt limit. Anti-windup: an
    axis integrates only when the output is not saturated in the direction the error pushes
    (conditional integration), and the integral is clamped to ``velocity_integral_limit_m_s2``.
    """
    out = [0.0, 0.0, 0.0]
    integ = list(integral_m_s2)
    p_gain = (gains.velocity_p_xy, gains.velocity_p_xy, gains.velocity_p_z)
    i_gain = (gains.velocity_i_xy, gains.velocity_i_xy, gains.velocity_i_z)
    d_gain = (gains.velocity_d_xy, gains.velocity_d_xy, gains.velocity_d_z)
    errors = [0.0, 0.0, 0.0]
    for k in range(3):
        ff = acceleration_ff_enu_m_s2[k]
        ff = ff if ff == ff else 0.0
        v_sp = velocity_sp_enu_m_s[k]
        if v_sp == v_sp:
            err = v_sp - velocity_enu_m_s[k]
            errors[k] = err
            out[k] = p_gain[k] * err + integ[k] - d_gain[k] * acceleration_enu_m_s2[k] + ff
        else:
            out[k] = ff
    # Vertical first (altitude has priority), then horizontal: at most max_accel_xy_m_s2 and
    # what the tilt limit allows with that vertical thrust, (az + g) tan(max_tilt), so the
    # integrator knows about tilt saturation too.
    ax, ay, az = out
    az_max = limits.max_accel_up_m_s2
    az_min = max(-limits.max_accel_down_m_s2, -(1.0 - _MIN_VERTICAL_ACCEL_FRACTION) * STANDARD_GRAVITY_M_S2)
    sat_z = 0
    if az > az_max:
        az, sat_z = az_max, 1
    elif az < az_min:
        az, sat_z = az_min, -1
    h = math.hypot(ax, ay)
    h_max = min(limits.max_accel_xy_m_s2, (az + STANDARD_GRAVITY_M_S2) * math.tan(limits.max_tilt_rad))
    sat_xy = h > h_max
    if sat_xy:
        ax, ay = ax * h_max / h, ay * h_max / h
    limit = gains.velocity_integral_limit_m_s2
    for k in range(3):
        if velocity_sp_enu_m_s[k] != velocity_sp_enu_m_s[k]:
            continue
        err = errors[k]
        # Conditional integration: skip when the error would push a saturated output further.
        if k < 2:
            if sat_xy and err * out[k] > 0.0:
                continue
        elif sat_z * err > 0.0:
            continue
        integ[k] = min(limit, max(-limit, integ[k] + i_gain[k] * err * dt_s))
    return (ax, ay, az), (integ[0], integ[1], integ[2])


# --- 3. acceleration -> thrust and attitude ---------------------------------------------------


def thrust_and_attitude_setpoint(
    mass_kg: float,
    limits: ControlLimits,
    acceleration_sp_enu_m_s2: Vec3,
    yaw_sp_enu_rad: float,
    rotation_world_from_body: Mat3,
) -> tuple[float, Quat, float]:
    """``(collective thrust N, attitude setpoint quaternion wxyz ENU<-FLU, tilt of setpoint rad)``.

    The thrust vector ``m (a + g z)`` is tilt-limited by shrinking its horizontal part (the
    vertical part, which holds altitude, is kept). The collective thrust is its projection on
    the *current* body z axis, as in PX4, so a tilted vehicle does not climb while it rotates.
    """
    ax, ay, az = acceleration_sp_enu_m_s2
    fx, fy, fz = mass_kg * ax, mass_kg * ay, mass_kg * (az + STANDARD_GRAVITY_M_S2)
    fz = max(fz, _MIN_VERTICAL_ACCEL_FRACTION * mass_kg * STANDARD_GRAVITY_M_S2)
    h = math.hypot(fx, fy)
    h_max = fz * math.tan(limits.max_tilt_rad)
    if h > h_max:
        fx, fy = fx * h_max / h, fy * h_max / h
        h = h_max
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    zx, zy, zz = fx / norm, fy / norm, fz / norm
    r = rotation_world_from_body
    thrust = max(0.0, fx * r[2] + fy * r[5] + fz * r[8])
    # Body x: the heading direction made orthogonal to z (y = z x heading, x = y x z).
    cx, cy = math.cos(yaw_sp_enu_rad), math.sin(yaw_sp_enu_rad)
    yx, yy, yz = -zz * cy, zz * cx, zx * cy - zy * cx
    yn = math.sqrt(yx * yx + yy * yy + yz * yz)
    yx, yy, yz = yx / yn, yy / yn, yz / yn
    xx, xy, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx
    q = quat_from_rotation_matrix((xx, yx, zx, xy, yy, zy, xz, yz, zz))
    return thrust, q, math.atan2(h, fz)


# --- 4. attitude -> body rates ----------------------------------------------------------------


def rate_setpoint(
    gains: ControlGains,
    quat_wxyz: Quat,
    rotation_world_from_body: Mat3,
    quat_sp_wxyz: Quat,
    yaw_rate_ff_rad_s: float,
) -> Vec3:
    """Body-rate setpoint (FLU, rad/s) from the quaternion attitude error (PX4's law).

    The reduced attitude (shortest rotation aligning body z with the setpoint's) is tracked
    with the roll/pitch gain; the yaw part of the remaining error is weighted by
    ``attitude_p_yaw / attitude_p_roll_pitch``, so a large heading error never costs tilt
    authority. ``yaw_rate_ff_rad_s`` (about world z) is added in the body frame.
    """
    r = rotation_world_from_body
    ez = (r[2], r[5], r[8])  # current body z in world
    rd = rotation_matrix_from_quat(*quat_sp_wxyz)
    ezd = (rd[2], rd[5], rd[8])
    # Shortest rotation from ez to ezd: q = (1 + ez.ezd, ez x ezd), normalised.
    dot = ez[0] * ezd[0] + ez[1] * ezd[1] + ez[2] * ezd[2]
    cx = ez[1] * ezd[2] - ez[2] * ezd[1]
    cy = ez[2] * ezd[0] - ez[0] * ezd[2]
    cz = ez[0] * ezd[1] - ez[1] * ezd[0]
    if dot < -0.9999:
        # Opposite axes: any perpendicular axis works; rotate about the body x axis.
        q_tilt: Quat = (0.0, r[0], r[3], r[6])
    else:
        w = 1.0 + dot
        n = math.sqrt(w * w + cx * cx + cy * cy + cz * cz)
        q_tilt = (w / n, cx / n, cy / n, cz / n)
    q_red = quat_multiply(q_tilt, quat_wxyz)
    # Remaining (pure yaw about the reduced frame's z) rotation, scaled by the yaw weight.
    q_mix = quat_multiply(quat_conjugate(q_red), quat_sp_wxyz)
    if q_mix[0] < 0.0:  # q and -q are the same rotation; take the short way round
        q_mix = (-q_mix[0], -q_mix[1], -q_mix[2], -q_mix[3])
    yaw_w = gains.attitude_p_yaw / gains.attitude_p_roll_pitch if gains.attitude_p_roll_pitch > 0 else 0.0
    mw = min(1.0, q_mix[0])
    mz = max(-1.0, min(1.0, q_mix[3]))
    q_yaw = (math.cos(yaw_w * math.acos(mw)), 0.0, 0.0, math.sin(yaw_w * math.asin(mz)))
    q_target = quat_multiply(q_red, q_yaw)
    qe = quat_multiply(quat_conjugate(quat_wxyz), q_target)
    sign = 2.0 if qe[0] >= 0.0 else -2.0
    kp = gains.attitude_p_roll_pitch
    wx, wy, wz = sign * qe[1] * kp, sign * qe[2] * kp, sign * qe[3] * kp
    if yaw_rate_ff_rad_s == yaw_rate_ff_rad_s and yaw_rate_ff_rad_s != 0.0:
        fx, fy, fz = rotate_transposed(r, (0.0, 0.0, yaw_rate_ff_rad_s))
        wx, wy, wz = wx + fx, wy + fy, wz + fz
    m_rp, m_y = gains.max_rate_roll_pitch_rad_s, gains.max_rate_yaw_rad_s
    return (min(m_rp, max(-m_rp, wx)), min(m_rp, max(-m_rp, wy)), min(m_y, max(-m_y, wz)))


# --- 5. body rates -> torque ------------------------------------------------------------------


def torque_setpoint(
    gains: ControlGains,
    inertia_kg_m2: Vec3,
    rate_flu_rad_s: Vec3,
    angular_accel_flu_rad_s2: Vec3,
    rate_sp_flu_rad_s: Vec3,
    integral_rad_s2: Vec3,
    dt_s: float,
    saturation: tuple[int, int, int] = (0, 0, 0),
) -> tuple[Vec3, Vec3]:
    """Rate PID: ``(torque FLU N m, new integral rad/s^2)``; adds the gyroscopic ``w x J w``.

    ``saturation[k]`` is +1 (-1) when the mixer could not give axis k the torque asked last
    time because it wanted more (less); that axis then does not integrate an error of the
    same sign (PX4's mixer-saturation anti-windup), and the integral is clamped.
    """
    jx, jy, jz = inertia_kg_m2
    wx, wy, wz = rate_flu_rad_s
    p, i, d = gains.rate_p, gains.rate_i, gains.rate_d
    ex, ey, ez = rate_sp_flu_rad_s[0] - wx, rate_sp_flu_rad_s[1] - wy, rate_sp_flu_rad_s[2] - wz
    lim = gains.rate_integral_limit_rad_s2
    sx, sy, sz = saturation
    ix, iy, iz = integral_rad_s2
    if sx * ex <= 0.0:
        ix = min(lim, max(-lim, ix + i[0] * ex * dt_s))
    if sy * ey <= 0.0:
        iy = min(lim, max(-lim, iy + i[1] * ey * dt_s))
    if sz * ez <= 0.0:
        iz = min(lim, max(-lim, iz + i[2] * ez * dt_s))
    alx, aly, alz = angular_accel_flu_rad_s2
    ax = p[0] * ex + ix - d[0] * alx
    ay = p[1] * ey + iy - d[1] * aly
    az = p[2] * ez + iz - d[2] * alz
    # w x (J w)
    hx, hy, hz = jx * wx, jy * wy, jz * wz
    gx, gy, gz = wy * hz - wz * hy, wz * hx - wx * hz, wx * hy - wy * hx
    return (jx * ax + gx, jy * ay + gy, jz * az + gz), (ix, iy, iz)


def _saturation_sign(demanded: float, achieved: float) -> int:
    """+1 when the mixer gave less than asked, -1 when more (in the signed sense), else 0."""
    gap = demanded - achieved
    tol = 1e-9 * (1.0 + abs(demanded))
    return 1 if gap > tol else (-1 if gap < -tol else 0)


# --- the runner ---------------------------------------------------------------------------------


class CascadedController:
    """Sequences the laws at their rates and holds the integrators and held heading.

    Call :meth:`update` once per physics tick with the true state (a :class:`VehicleState`, its
    body rates' finite difference included); it returns commanded rotor
    speeds (rad/s, motors 0..3). ``setpoint=None`` while armed means idle (PX4: armed, no
    thrust demanded); integrators are cleared while landed and not asked to climb, as PX4 does.
    """

    def __init__(
        self,
        airframe: Airframe,
        *,
        physics_rate_hz: float = 240.0,
        position_rate_hz: float | None = None,
        attitude_rate_hz: float | None = None,
        limits: ControlLimits | None = None,
        gains: ControlGains | None = None,
    ) -> None:
        if not (math.isfinite(physics_rate_hz) and physics_rate_hz > 0.0):
            raise SimError(f"physics rate must be > 0 Hz, got {physics_rate_hz!r}")
        self.airframe = airframe
        self.physics_rate_hz = float(physics_rate_hz)
        self.dt_s = 1.0 / self.physics_rate_hz
        if position_rate_hz is None:
            # The fastest whole fraction of the physics rate not above 100 Hz (80 Hz at 240 Hz).
            position_rate_hz = physics_rate_hz / math.ceil(physics_rate_hz / DEFAULT_MAX_POSITION_RATE_HZ)
        self.position_every = loop_decimation(physics_rate_hz, position_rate_hz, "position/velocity loop")
        self.position_rate_hz = physics_rate_hz / self.position_every
        attitude_rate = physics_rate_hz if attitude_rate_hz is None else attitude_rate_hz
        self.attitude_every = loop_decimation(physics_rate_hz, attitude_rate, "attitude/rate loop")
        if self.position_every % self.attitude_every != 0:
            raise SimError(
                f"position/velocity rate {position_rate_hz} Hz must be a divisor of the attitude rate "
                f"{attitude_rate} Hz, so the outer loop always runs together with the inner one"
            )
        self.limits = validate_limits(limits if limits is not None else ControlLimits())
        self.gains = gains if gains is not None else ControlGains()
        self.geometry = quad_geometry(airframe)
        self._k_thrust = airframe.k_thrust_n_per_rad2_s2
        self._max_thrust_n = airframe.max_thrust_per_motor_n
        self._idle_thrust_n = airframe.k_thrust_n_per_rad2_s2 * airframe.idle_rotor_speed_rad_s**2
        self.reset(0.0)

    def set_limits(self, limits: ControlLimits) -> None:
        self.limits = validate_limits(limits)

    def set_max_rotor_speed(self, max_rotor_speed_rad_s: float) -> None:
        """Ceiling the mixer allocates within (the battery's sag lowers it; see the vehicle)."""
        w = min(
            self.airframe.max_rotor_speed_rad_s,
            max(self.airframe.idle_rotor_speed_rad_s, max_rotor_speed_rad_s),
        )
        self._max_thrust_n = self._k_thrust * w * w

    def reset(self, yaw_enu_rad: float) -> None:
        """Clear integrators and loop phase; hold ``yaw_enu_rad`` until told otherwise."""
        self.tick = 0
        self.velocity_integral_m_s2: Vec3 = (0.0, 0.0, 0.0)
        self.rate_integral_rad_s2: Vec3 = (0.0, 0.0, 0.0)
        self.held_yaw_enu_rad = yaw_enu_rad
        self.thrust_sp_n = 0.0
        self.attitude_sp_wxyz: Quat = (1.0, 0.0, 0.0, 0.0)
        self.tilt_sp_rad = 0.0
        self.yaw_rate_ff_rad_s = 0.0
        self.rate_sp_flu_rad_s: Vec3 = (0.0, 0.0, 0.0)
        self.velocity_sp_enu_m_s: Vec3 = (math.nan, math.nan, math.nan)
        self.acceleration_sp_enu_m_s2: Vec3 = (0.0, 0.0, 0.0)
        self.torque_sp_flu_n_m: Vec3 = (0.0, 0.0, 0.0)
        self.motor_command_rad_s: Vec4 = (0.0, 0.0, 0.0, 0.0)
        self.torque_saturation: tuple[int, int, int] = (0, 0, 0)
        self._active = False

    def update(self, setpoint: TrajectorySetpoint | None, state: VehicleState) -> Vec4:
        """Commanded rotor speeds (rad/s) for this physics tick, from the true ``state``."""
        tick = self.tick
        self.tick = tick + 1
        q = state.quat_enu_flu_wxyz
        r = rotation_matrix_from_quat(q[0], q[1], q[2], q[3])
        on_ground = state.on_ground
        if setpoint is None:
            # Armed idle: rotors at idle, controller re-initialised on the current heading.
            if self._active:
                self.reset(yaw_from_rotation_matrix(r))
                self.tick = 1
            idle = self.airframe.idle_rotor_speed_rad_s
            self.motor_command_rad_s = (idle, idle, idle, idle)
            return self.motor_command_rad_s
        if not self._active:
            self._active = True
            self.held_yaw_enu_rad = yaw_from_rotation_matrix(r)
            tick = 0
            self.tick = 1
        if setpoint.is_attitude:
            self._attitude_only(setpoint, state, r, run_vertical=tick % self.position_every == 0)
        elif tick % self.position_every == 0:
            self._outer(
                setpoint,
                state.position_enu_m,
                state.velocity_enu_m_s,
                state.acceleration_enu_m_s2,
                r,
                on_ground,
            )
        if tick % self.attitude_every == 0:
            dt = self.dt_s * self.attitude_every
            rates = setpoint.body_rate_flu_rad_s
            if rates is not None:
                m_rp, m_y = self.gains.max_rate_roll_pitch_rad_s, self.gains.max_rate_yaw_rad_s
                self.rate_sp_flu_rad_s = (
                    min(m_rp, max(-m_rp, rates[0])),
                    min(m_rp, max(-m_rp, rates[1])),
                    min(m_y, max(-m_y, rates[2])),
                )
            else:
                self.rate_sp_flu_rad_s = rate_setpoint(
                    self.gains, q, r, self.attitude_sp_wxyz, self.yaw_rate_ff_rad_s
                )
            if on_ground and self.thrust_sp_n < self.airframe.weight_n:
                self.rate_integral_rad_s2 = (0.0, 0.0, 0.0)
            torque, self.rate_integral_rad_s2 = torque_setpoint(
                self.gains,
                self.airframe.inertia_kg_m2,
                state.angular_velocity_flu_rad_s,
                state.angular_acceleration_flu_rad_s2,
                self.rate_sp_flu_rad_s,
                self.rate_integral_rad_s2,
                dt,
                self.torque_saturation,
            )
            self.torque_sp_flu_n_m = torque
            thrusts = mix(self.geometry, self.thrust_sp_n, torque, self._idle_thrust_n, self._max_thrust_n)
            _, gx, gy, gz = wrench_from_thrusts(self.geometry, thrusts)
            self.torque_saturation = (
                _saturation_sign(torque[0], gx),
                _saturation_sign(torque[1], gy),
                _saturation_sign(torque[2], gz),
            )
            self.motor_command_rad_s = rotor_speeds_from_thrusts(self._k_thrust, thrusts)
        return self.motor_command_rad_s

    def _attitude_only(
        self, setpoint: TrajectorySetpoint, state: VehicleState, r: Mat3, *, run_vertical: bool
    ) -> None:
        """An attitude (or rate) setpoint with a thrust: the horizontal loops rest.

        The thrust fraction scales the rotors' present maximum (battery sag included), as PX4's
        normalised thrust; NaN (Altitude mode) takes it from the vertical loops, tilt-compensated.
        The held heading follows the attitude.
        """
        fraction = setpoint.thrust_fraction
        if fraction == fraction:
            self.thrust_sp_n = min(1.0, max(0.0, fraction)) * 4.0 * self._max_thrust_n
            self.velocity_integral_m_s2 = (0.0, 0.0, 0.0)
            self.velocity_sp_enu_m_s = (math.nan, math.nan, math.nan)
        elif run_vertical:
            dt = self.dt_s * self.position_every
            _, _, vz = velocity_setpoint(self.gains, self.limits, state.position_enu_m, setpoint)
            self.velocity_sp_enu_m_s = (math.nan, math.nan, vz)
            accel, integ = acceleration_setpoint(
                self.gains,
                self.limits,
                state.velocity_enu_m_s,
                state.acceleration_enu_m_s2,
                (math.nan, math.nan, vz),
                (0.0, 0.0, math.nan),
                (0.0, 0.0, self.velocity_integral_m_s2[2]),
                dt,
            )
            self.velocity_integral_m_s2 = (0.0, 0.0, integ[2])
            vertical_n = self.airframe.mass_kg * (accel[2] + STANDARD_GRAVITY_M_S2)
            self.thrust_sp_n = max(0.0, vertical_n) / max(r[8], 0.5)  # r[8]: body z up component
        self.yaw_rate_ff_rad_s = 0.0
        quat = setpoint.attitude_enu_flu_wxyz
        if quat is not None and setpoint.body_rate_flu_rad_s is None:
            self.attitude_sp_wxyz = quat
            self.held_yaw_enu_rad = yaw_from_rotation_matrix(rotation_matrix_from_quat(*quat))
        else:
            self.held_yaw_enu_rad = yaw_from_rotation_matrix(r)
            self.attitude_sp_wxyz = quat_from_rotation_matrix(r)
        self.tilt_sp_rad = math.acos(
            max(-1.0, min(1.0, rotation_matrix_from_quat(*self.attitude_sp_wxyz)[8]))
        )

    def _outer(
        self,
        setpoint: TrajectorySetpoint,
        position_enu_m: Vec3,
        velocity_enu_m_s: Vec3,
        acceleration_enu_m_s2: Vec3,
        r: Mat3,
        on_ground: bool,
    ) -> None:
        dt = self.dt_s * self.position_every
        yaw_sp, yaw_rate = setpoint.yaw_enu_rad, setpoint.yaw_rate_rad_s
        max_yaw_rate = self.limits.max_yaw_rate_rad_s
        rate = min(max_yaw_rate, max(-max_yaw_rate, yaw_rate)) if yaw_rate == yaw_rate else 0.0
        if yaw_sp == yaw_sp:
            self.held_yaw_enu_rad = yaw_sp
        elif yaw_rate == yaw_rate:
            # Integrate a rate-only heading command into the held yaw (PX4 does the same).
            self.held_yaw_enu_rad = math.remainder(self.held_yaw_enu_rad + rate * dt, 2.0 * math.pi)
        self.yaw_rate_ff_rad_s = rate
        v_sp = velocity_setpoint(self.gains, self.limits, position_enu_m, setpoint)
        self.velocity_sp_enu_m_s = v_sp
        landed_idle = on_ground and not (v_sp[2] > 0.0 or setpoint.acceleration_enu_m_s2[2] > 0.0)
        if landed_idle:
            self.velocity_integral_m_s2 = (0.0, 0.0, 0.0)
        accel, integ = acceleration_setpoint(
            self.gains,
            self.limits,
            velocity_enu_m_s,
            acceleration_enu_m_s2,
            v_sp,
            setpoint.acceleration_enu_m_s2,
            self.velocity_integral_m_s2,
            dt,
        )
        self.velocity_integral_m_s2 = (0.0, 0.0, 0.0) if landed_idle else integ
        self.acceleration_sp_enu_m_s2 = accel
        self.thrust_sp_n, self.attitude_sp_wxyz, self.tilt_sp_rad = thrust_and_attitude_setpoint(
            self.airframe.mass_kg, self.limits, accel, self.held_yaw_enu_rad, r
        )


__all__ = [
    "CascadedController",
    "ControlGains",
    "acceleration_setpoint",
    "loop_decimation",
    "rate_setpoint",
    "thrust_and_attitude_setpoint",
    "torque_setpoint",
    "validate_limits",
    "velocity_setpoint",
]
