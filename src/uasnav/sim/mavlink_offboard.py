"""Offboard setpoints as PX4 reads them: MAVLink NED/FRD messages -> the commander's ENU/FLU setpoints.

* ``SET_POSITION_TARGET_LOCAL_NED`` / ``SET_POSITION_TARGET_GLOBAL_INT``: position, velocity,
  acceleration, yaw and yaw rate, each ignored per ``type_mask`` bit (NaN: not controlled);
  body frames carry velocities only (PX4 refuses body-frame positions too).
* ``SET_ATTITUDE_TARGET`` (MAVSDK ``Offboard.set_attitude`` / ``set_attitude_rate``): the
  attitude quaternion (NED <- FRD) unless ``ATTITUDE_IGNORE``, the body rates (FRD) unless
  their ignore bits are set, and the collective thrust in [0, 1] (PX4's normalised thrust on
  the body's -z axis). Rates win over the attitude when both are given, as in PX4's rate mode.

Each function returns None for a message the vehicle cannot use (it is counted as rejected).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.frames import (
    GeoReference,
    enu_from_ned,
    flu_from_frd,
    quat_enu_flu_from_ned_frd,
    yaw_enu_from_ned,
)
from uasnav.sim.commander import OffboardSetpoint

M = mavlink2

_IGNORE_X, _IGNORE_Y, _IGNORE_Z = (
    M.POSITION_TARGET_TYPEMASK_X_IGNORE,
    M.POSITION_TARGET_TYPEMASK_Y_IGNORE,
    M.POSITION_TARGET_TYPEMASK_Z_IGNORE,
)
_IGNORE_VX, _IGNORE_VY, _IGNORE_VZ = (
    M.POSITION_TARGET_TYPEMASK_VX_IGNORE,
    M.POSITION_TARGET_TYPEMASK_VY_IGNORE,
    M.POSITION_TARGET_TYPEMASK_VZ_IGNORE,
)
_IGNORE_AX, _IGNORE_AY, _IGNORE_AZ = (
    M.POSITION_TARGET_TYPEMASK_AX_IGNORE,
    M.POSITION_TARGET_TYPEMASK_AY_IGNORE,
    M.POSITION_TARGET_TYPEMASK_AZ_IGNORE,
)
_IGNORE_YAW, _IGNORE_YAW_RATE = (
    M.POSITION_TARGET_TYPEMASK_YAW_IGNORE,
    M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
)
_BODY_FRAMES = {M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED, M.MAV_FRAME_BODY_FRD}
_RATES_IGNORE = (
    M.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE,
    M.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE,
    M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
)
_ATTITUDE_IGNORE = M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
_THROTTLE_IGNORE = M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE


def _vec(v: object) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in v)  # type: ignore[attr-defined]
    return (x, y, z)


def position_target_setpoint(
    msg: mavlink2.MAVLink_message, georef: GeoReference, home_up_m: float
) -> OffboardSetpoint | None:
    """The setpoint of a ``SET_POSITION_TARGET_LOCAL_NED`` / ``_GLOBAL_INT`` (see the module docstring)."""
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)

    def pick(value: float, bit: int) -> float:
        return math.nan if mask & bit else float(value)

    if msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT":
        east = north = up = math.nan
        has_xy = not (mask & _IGNORE_X or mask & _IGNORE_Y)
        if has_xy and not (abs(msg.lat_int) <= 900_000_000 and abs(msg.lon_int) <= 1_800_000_000):
            return None
        if has_xy:
            enu = georef.enu_from_geodetic(msg.lat_int * 1e-7, msg.lon_int * 1e-7, georef.altitude_m)
            east, north = float(enu[0]), float(enu[1])
        if not mask & _IGNORE_Z:
            if frame in (M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL):
                up = msg.alt - georef.altitude_m
            else:
                up = home_up_m + msg.alt
        position_enu = (east, north, up)
    else:
        if frame in _BODY_FRAMES and not (mask & _IGNORE_X and mask & _IGNORE_Y and mask & _IGNORE_Z):
            return None  # body-frame positions: not supported (PX4 neither)
        pos_ned = (pick(msg.x, _IGNORE_X), pick(msg.y, _IGNORE_Y), pick(msg.z, _IGNORE_Z))
        position_enu = _vec(enu_from_ned(pos_ned))
    vel = (pick(msg.vx, _IGNORE_VX), pick(msg.vy, _IGNORE_VY), pick(msg.vz, _IGNORE_VZ))
    acc = (pick(msg.afx, _IGNORE_AX), pick(msg.afy, _IGNORE_AY), pick(msg.afz, _IGNORE_AZ))
    acc_enu = _vec(enu_from_ned(acc))
    yaw_ned = pick(msg.yaw, _IGNORE_YAW)
    yaw_rate_ned = pick(msg.yaw_rate, _IGNORE_YAW_RATE)
    yaw_enu = yaw_enu_from_ned(yaw_ned) if math.isfinite(yaw_ned) else math.nan
    # NED yaw rate is clockwise seen from above; ENU yaw rate counter-clockwise.
    yaw_rate_enu = -yaw_rate_ned if math.isfinite(yaw_rate_ned) else math.nan
    if frame in _BODY_FRAMES:
        return OffboardSetpoint(
            position_enu_m=position_enu,
            velocity_heading_flu_m_s=_vec(flu_from_frd(vel)),
            acceleration_enu_m_s2=acc_enu,
            yaw_enu_rad=yaw_enu,
            yaw_rate_enu_rad_s=yaw_rate_enu,
        )
    return OffboardSetpoint(
        position_enu_m=position_enu,
        velocity_enu_m_s=_vec(enu_from_ned(vel)),
        acceleration_enu_m_s2=acc_enu,
        yaw_enu_rad=yaw_enu,
        yaw_rate_enu_rad_s=yaw_rate_enu,
    )


def attitude_target_setpoint(msg: mavlink2.MAVLink_message) -> OffboardSetpoint | None:
    """The setpoint of a ``SET_ATTITUDE_TARGET``; None when it asks for nothing or is not finite."""
    mask = int(msg.type_mask)
    if mask & _THROTTLE_IGNORE:
        return None  # PX4 needs the thrust with an attitude or rate setpoint
    thrust = float(msg.thrust)
    if not (math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
        return None
    rates_given = not any(mask & bit for bit in _RATES_IGNORE)
    if rates_given:
        rates_frd = (float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate))
        if not all(math.isfinite(v) for v in rates_frd):
            return None
        return OffboardSetpoint(body_rate_flu_rad_s=_vec(flu_from_frd(rates_frd)), thrust_fraction=thrust)
    if mask & _ATTITUDE_IGNORE:
        return None
    q = [float(v) for v in msg.q]
    norm = math.sqrt(sum(v * v for v in q))
    if not (math.isfinite(norm) and norm > 1e-6):
        return None
    w, x, y, z = (float(v) for v in quat_enu_flu_from_ned_frd([v / norm for v in q]))
    return OffboardSetpoint(attitude_enu_flu_wxyz=(w, x, y, z), thrust_fraction=thrust)


__all__ = ["attitude_target_setpoint", "position_target_setpoint"]
