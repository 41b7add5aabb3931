"""Pure guidance laws of the auto modes: a speed-limited "carrot" and the landing speed profile.

Auto modes (take-off, hold, go-to, mission, return, land) do not hand a distant target straight
to the position controller: they move a setpoint (the carrot) towards it at the cruise speed,
slowing with a constant deceleration so that it stops at the target, and give the controller
the carrot's velocity as feed-forward. That is the role of PX4's trajectory generator, in a
simpler form. All in ENU metres.
"""

from __future__ import annotations

import math
from typing import NamedTuple

Vec3 = tuple[float, float, float]


class CarrotStep(NamedTuple):
    position_enu_m: Vec3
    velocity_enu_m_s: Vec3


def _toward(distance_m: float, speed_m_s: float, decel_m_s2: float) -> float:
    """Speed along a straight line that stops exactly at the end with deceleration ``decel``."""
    return min(speed_m_s, math.sqrt(2.0 * decel_m_s2 * max(distance_m, 0.0)))


def advance_carrot(
    carrot_enu_m: Vec3,
    target_enu_m: Vec3,
    vehicle_enu_m: Vec3,
    *,
    speed_xy_m_s: float,
    climb_m_s: float,
    descent_m_s: float,
    decel_m_s2: float,
    max_lead_m: float,
    dt_s: float,
) -> CarrotStep:
    """Move the carrot one step of ``dt_s`` towards the target.

    Horizontal and vertical motion are limited separately (cruise speed; climb and descent
    rates). The carrot never runs more than ``max_lead_m`` ahead of the vehicle, so a vehicle
    held back by wind is not handed an ever larger position error.
    """
    cx, cy, cz = carrot_enu_m
    dx, dy, dz = target_enu_m[0] - cx, target_enu_m[1] - cy, target_enu_m[2] - cz
    dist_xy = math.hypot(dx, dy)
    v_xy = _toward(dist_xy, speed_xy_m_s, decel_m_s2)
    step_xy = min(v_xy * dt_s, dist_xy)
    if dist_xy > 1e-9:
        ux, uy = dx / dist_xy, dy / dist_xy
    else:
        ux = uy = 0.0
    v_z_limit = climb_m_s if dz > 0 else descent_m_s
    v_z = _toward(abs(dz), v_z_limit, decel_m_s2)
    step_z = math.copysign(min(v_z * dt_s, abs(dz)), dz)
    nx, ny, nz = cx + ux * step_xy, cy + uy * step_xy, cz + step_z
    # Leash: keep the carrot within max_lead_m of the vehicle.
    lx, ly, lz = nx - vehicle_enu_m[0], ny - vehicle_enu_m[1], nz - vehicle_enu_m[2]
    lead = math.sqrt(lx * lx + ly * ly + lz * lz)
    if lead > max_lead_m > 0.0:
        scale = max_lead_m / lead
        nx, ny, nz = (
            vehicle_enu_m[0] + lx * scale,
            vehicle_enu_m[1] + ly * scale,
            vehicle_enu_m[2] + lz * scale,
        )
        return CarrotStep((nx, ny, nz), (ux * v_xy * 0.5, uy * v_xy * 0.5, math.copysign(v_z * 0.5, dz)))
    moving_xy = step_xy < dist_xy
    moving_z = abs(step_z) < abs(dz)
    velocity = (
        ux * v_xy if moving_xy else 0.0,
        uy * v_xy if moving_xy else 0.0,
        math.copysign(v_z, dz) if moving_z else 0.0,
    )
    return CarrotStep((nx, ny, nz), velocity)


def landing_descent_m_s(
    height_m: float, *, max_descent_m_s: float, land_speed_m_s: float, alt1_m: float, alt2_m: float
) -> float:
    """PX4's landing profile: full descent rate above ``alt1``, ``land_speed`` below ``alt2``,
    linear in between (``MPC_LAND_ALT1``/``MPC_LAND_ALT2``)."""
    if height_m >= alt1_m:
        return max_descent_m_s
    if height_m <= alt2_m or alt1_m <= alt2_m:
        return min(land_speed_m_s, max_descent_m_s)
    fraction = (height_m - alt2_m) / (alt1_m - alt2_m)
    return land_speed_m_s + fraction * (max_descent_m_s - land_speed_m_s)


def braking_point_enu_m(position_enu_m: Vec3, velocity_enu_m_s: Vec3, decel_m_s2: float) -> Vec3:
    """Where the vehicle comes to rest horizontally if it brakes now (Hold's target)."""
    vx, vy = velocity_enu_m_s[0], velocity_enu_m_s[1]
    speed = math.hypot(vx, vy)
    if speed < 1e-6 or decel_m_s2 <= 0:
        return position_enu_m
    stop_m = speed * speed / (2.0 * decel_m_s2)
    return (
        position_enu_m[0] + vx / speed * stop_m,
        position_enu_m[1] + vy / speed * stop_m,
        position_enu_m[2],
    )


__all__ = ["CarrotStep", "advance_carrot", "braking_point_enu_m", "landing_descent_m_s"]
