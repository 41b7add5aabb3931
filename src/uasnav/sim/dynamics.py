"""Pure quadrotor physics: rotor forces, quad-X allocation and mixing, motor lag, body drag.

Everything here is a pure function of plain Python floats/tuples: the per-tick path of the
simulator calls these ~10^5 times per simulated minute, and numpy costs about a microsecond
per call on 3- or 4-element arrays, more than the arithmetic itself. Fast paths are tested
against numpy reference implementations.

Motor order, positions and spin directions are documented in :mod:`uasnav.sim.airframe`.
Body frame FLU (x forward, y left, z up); thrust acts along body +z.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from uasnav.sim.airframe import MOTOR_SPIN_CCW, Airframe

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Mat3 = tuple[float, float, float, float, float, float, float, float, float]  # row-major
Vec4 = tuple[float, float, float, float]


# --- rotors -----------------------------------------------------------------------------------


def rotor_thrust_n(k_thrust_n_per_rad2_s2: float, rotor_speed_rad_s: float) -> float:
    """Thrust of one rotor, ``k_thrust w^2`` (N), along body +z."""
    return k_thrust_n_per_rad2_s2 * rotor_speed_rad_s * rotor_speed_rad_s


def rotor_reaction_torque_n_m(
    k_torque_n_m_per_rad2_s2: float, rotor_speed_rad_s: float, spin_ccw: int
) -> float:
    """Yaw torque (body z, N m) that one rotor's drag exerts on the body.

    A counter-clockwise rotor (``spin_ccw=+1``, seen from above) turns the body clockwise:
    negative torque about body +z.
    """
    return -spin_ccw * k_torque_n_m_per_rad2_s2 * rotor_speed_rad_s * rotor_speed_rad_s


class QuadGeometry(NamedTuple):
    """Per-motor lever arms of the wrench ``(T, tau_x, tau_y, tau_z) = A f`` for thrusts ``f``.

    ``roll_arm_m[i] = y_i``, ``pitch_arm_m[i] = -x_i`` (from ``r x (0, 0, f)``), and
    ``yaw_arm_m[i] = -spin_i k_torque / k_thrust``; ``mixer`` is ``A^-1`` (row i: motor i).
    """

    roll_arm_m: Vec4
    pitch_arm_m: Vec4
    yaw_arm_m: Vec4
    mixer: tuple[Vec4, Vec4, Vec4, Vec4]


def allocation_matrix(airframe: Airframe) -> np.ndarray:
    """``A`` [4, 4]: rows (T, tau_x, tau_y, tau_z), columns motors 0..3, per newton of thrust."""
    positions = airframe.motor_positions_flu_m()
    c = airframe.torque_per_thrust_m
    return np.array(
        [
            [1.0, 1.0, 1.0, 1.0],
            [p[1] for p in positions],
            [-p[0] for p in positions],
            [-s * c for s in MOTOR_SPIN_CCW],
        ]
    )


def quad_geometry(airframe: Airframe) -> QuadGeometry:
    """Lever arms and the mixer (inverse allocation) of an airframe, as plain floats."""
    a = allocation_matrix(airframe)
    m = np.linalg.inv(a)
    rows = tuple(tuple(float(v) for v in m[i]) for i in range(4))
    return QuadGeometry(
        roll_arm_m=tuple(float(v) for v in a[1]),  # type: ignore[arg-type]
        pitch_arm_m=tuple(float(v) for v in a[2]),  # type: ignore[arg-type]
        yaw_arm_m=tuple(float(v) for v in a[3]),  # type: ignore[arg-type]
        mixer=rows,  # type: ignore[arg-type]
    )


def wrench_from_thrusts(geometry: QuadGeometry, thrusts_n: Vec4) -> Vec4:
    """``(T, tau_x, tau_y, tau_z)`` (N, N m, body FLU) of the four rotor thrusts."""
    f0, f1, f2, f3 = thrusts_n
    r, p, y = geometry.roll_arm_m, geometry.pitch_arm_m, geometry.yaw_arm_m
    return (
        f0 + f1 + f2 + f3,
        r[0] * f0 + r[1] * f1 + r[2] * f2 + r[3] * f3,
        p[0] * f0 + p[1] * f1 + p[2] * f2 + p[3] * f3,
        y[0] * f0 + y[1] * f1 + y[2] * f2 + y[3] * f3,
    )


def mix(
    geometry: QuadGeometry,
    thrust_n: float,
    torque_flu_n_m: Vec3,
    min_thrust_per_motor_n: float,
    max_thrust_per_motor_n: float,
) -> Vec4:
    """Per-motor thrusts (N) for a collective thrust and body torques, within the motor limits.

    Unsaturated, this is exactly ``A^-1 (T, tau)``. When the motors saturate, priorities are
    (like PX4's multicopter mixer): roll/pitch torque first (scaled down only if their spread
    alone exceeds the motor range), then collective thrust (shifted as little as needed), then
    yaw torque, which is scaled down to whatever room is left — yaw is the weakest axis and
    the least important for staying upright.
    """
    tx, ty, tz = torque_flu_n_m
    m = geometry.mixer
    lo, hi = min_thrust_per_motor_n, max_thrust_per_motor_n
    base = [m[i][0] * thrust_n + m[i][1] * tx + m[i][2] * ty for i in range(4)]
    yaw = [m[i][3] * tz for i in range(4)]
    full = [base[i] + yaw[i] for i in range(4)]
    if min(full) >= lo and max(full) <= hi:
        return (full[0], full[1], full[2], full[3])
    u_min, u_max = min(base), max(base)
    if u_min < lo or u_max > hi:
        collective = [m[i][0] * thrust_n for i in range(4)]
        rp = [base[i] - collective[i] for i in range(4)]
        spread = max(rp) - min(rp)
        if spread > hi - lo:
            scale = (hi - lo) / spread
            rp = [v * scale for v in rp]
        base = [collective[i] + rp[i] for i in range(4)]
        u_min, u_max = min(base), max(base)
        shift = lo - u_min if u_min < lo else (hi - u_max if u_max > hi else 0.0)
        base = [v + shift for v in base]
    alpha = 1.0
    for i in range(4):
        yi = yaw[i]
        if yi > 0.0:
            room = (hi - base[i]) / yi
        elif yi < 0.0:
            room = (lo - base[i]) / yi
        else:
            continue
        if room < alpha:
            alpha = room
    if alpha < 0.0:
        alpha = 0.0
    out = [min(hi, max(lo, base[i] + alpha * yaw[i])) for i in range(4)]
    return (out[0], out[1], out[2], out[3])


def rotor_speeds_from_thrusts(k_thrust_n_per_rad2_s2: float, thrusts_n: Vec4) -> Vec4:
    """Rotor speeds (rad/s) that produce the given thrusts (N, each >= 0)."""
    k = k_thrust_n_per_rad2_s2
    f0, f1, f2, f3 = thrusts_n
    return (
        math.sqrt(max(f0, 0.0) / k),
        math.sqrt(max(f1, 0.0) / k),
        math.sqrt(max(f2, 0.0) / k),
        math.sqrt(max(f3, 0.0) / k),
    )


# --- motor lag --------------------------------------------------------------------------------


def motor_lag_factor(time_constant_s: float, dt_s: float) -> float:
    """``exp(-dt/T)``: the exact zero-order-hold discretisation factor of ``T w' = w_cmd - w``."""
    return math.exp(-dt_s / time_constant_s)


def motor_lag_step(rotor_speeds_rad_s: Vec4, commanded_rad_s: Vec4, lag_factor: float) -> Vec4:
    """Rotor speeds after one step of the first-order lag (command held over the step).

    ``w[k+1] = w_cmd + (w[k] - w_cmd) exp(-dt/T)`` is exact for a piecewise-constant command,
    so the response to a step is ``w_cmd (1 - exp(-t/T))`` at every sample, for any ``dt``.
    """
    a = lag_factor
    w0, w1, w2, w3 = rotor_speeds_rad_s
    c0, c1, c2, c3 = commanded_rad_s
    return (c0 + (w0 - c0) * a, c1 + (w1 - c1) * a, c2 + (w2 - c2) * a, c3 + (w3 - c3) * a)


def rotor_shaft_power_w(k_torque_n_m_per_rad2_s2: float, rotor_speeds_rad_s: Vec4) -> float:
    """Aerodynamic shaft power of the rotors, ``sum k_torque w^3`` (W)."""
    w0, w1, w2, w3 = rotor_speeds_rad_s
    return k_torque_n_m_per_rad2_s2 * (w0 * w0 * w0 + w1 * w1 * w1 + w2 * w2 * w2 + w3 * w3 * w3)


# --- drag -------------------------------------------------------------------------------------


def body_drag_flu_n(air_velocity_flu_m_s: Vec3, linear_n_s_per_m: Vec3, quadratic_n_s2_per_m2: Vec3) -> Vec3:
    """Drag force (body FLU, N) from the body's velocity relative to the air (body FLU, m/s).

    Per axis ``-(c_lin v + c_quad |v| v)``: the linear part is rotor-induced drag (blade
    flapping, dominant at low speed), the quadratic part the frame's form drag.
    """
    vx, vy, vz = air_velocity_flu_m_s
    lx, ly, lz = linear_n_s_per_m
    qx, qy, qz = quadratic_n_s2_per_m2
    return (
        -(lx + qx * abs(vx)) * vx,
        -(ly + qy * abs(vy)) * vy,
        -(lz + qz * abs(vz)) * vz,
    )


# --- rotations (plain floats) -----------------------------------------------------------------


def rotation_matrix_from_quat(qw: float, qx: float, qy: float, qz: float) -> Mat3:
    """Row-major ``world_from_body`` matrix of a unit quaternion (w, x, y, z)."""
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    return (
        1.0 - 2.0 * (yy + zz),
        2.0 * (xy - wz),
        2.0 * (xz + wy),
        2.0 * (xy + wz),
        1.0 - 2.0 * (xx + zz),
        2.0 * (yz - wx),
        2.0 * (xz - wy),
        2.0 * (yz + wx),
        1.0 - 2.0 * (xx + yy),
    )


def rotate(r: Mat3, v: Vec3) -> Vec3:
    """``R v``: a body vector into the world frame."""
    x, y, z = v
    return (r[0] * x + r[1] * y + r[2] * z, r[3] * x + r[4] * y + r[5] * z, r[6] * x + r[7] * y + r[8] * z)


def rotate_transposed(r: Mat3, v: Vec3) -> Vec3:
    """``R^T v``: a world vector into the body frame."""
    x, y, z = v
    return (r[0] * x + r[3] * y + r[6] * z, r[1] * x + r[4] * y + r[7] * z, r[2] * x + r[5] * y + r[8] * z)


def quat_multiply(a: Quat, b: Quat) -> Quat:
    """Hamilton product ``a * b`` of (w, x, y, z) quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_conjugate(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


def quat_from_rotation_matrix(r: Mat3) -> Quat:
    """Unit (w, x, y, z) quaternion with ``w >= 0`` from a row-major rotation matrix."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = r
    trace = m00 + m11 + m22
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    sign = 1.0 / n if q[0] >= 0.0 else -1.0 / n
    return (q[0] * sign, q[1] * sign, q[2] * sign, q[3] * sign)


def yaw_from_rotation_matrix(r: Mat3) -> float:
    """Yaw (rad) of the body x axis projected on the world horizontal plane (ENU: from east, CCW)."""
    return math.atan2(r[3], r[0])


def tilt_from_rotation_matrix(r: Mat3) -> float:
    """Angle (rad) between body +z and world +z."""
    return math.acos(max(-1.0, min(1.0, r[8])))


__all__ = [
    "QuadGeometry",
    "allocation_matrix",
    "body_drag_flu_n",
    "mix",
    "motor_lag_factor",
    "motor_lag_step",
    "quad_geometry",
    "quat_conjugate",
    "quat_from_rotation_matrix",
    "quat_multiply",
    "rotate",
    "rotate_transposed",
    "rotation_matrix_from_quat",
    "rotor_reaction_torque_n_m",
    "rotor_shaft_power_w",
    "rotor_speeds_from_thrusts",
    "rotor_thrust_n",
    "tilt_from_rotation_matrix",
    "wrench_from_thrusts",
    "yaw_from_rotation_matrix",
]
