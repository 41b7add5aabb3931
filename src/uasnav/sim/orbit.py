"""PX4's Orbit mode (``MAV_CMD_DO_ORBIT``): circle a point at a radius, speed and heading behaviour.

MAVLink's ``DO_ORBIT``: param1 radius (m; positive clockwise seen from above, negative
counter-clockwise; NaN keeps the current or the default), param2 tangential speed (m/s; NaN: the
current or the default), param3 ``ORBIT_YAW_BEHAVIOUR`` (NaN: ``MC_ORBIT_YAW_MOD``), param4 the
number of orbits (0 or NaN: forever), x/y the centre (NaN: here), z its altitude (NaN: the
current one). PX4 (``FlightTaskOrbit``) limits the radius to ``MC_ORBIT_RAD_MAX`` and the speed
to what the horizontal acceleration allows on that circle (``v^2 / r <= MPC_ACC_HOR``), flies
to the circle if it is off it, and then circles.

The guidance here: off the circle (farther than :data:`ON_CIRCLE_TOLERANCE_M`) the commander's
carrot flies to the nearest point of the circle; on it, :func:`orbit_setpoint` gives the point
of the circle nearest the vehicle as the position setpoint with the tangential velocity and
the centripetal acceleration as feed-forward, and the heading of the yaw behaviour.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.sim.auto_guidance import AutoGuidance
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.state import TrajectorySetpoint, VehicleState

DEFAULT_RADIUS_M = 1.0  # PX4's FlightTaskOrbit default, raised to at least the vehicle's distance
DEFAULT_SPEED_M_S = 1.0
MIN_RADIUS_M = 1.0
ON_CIRCLE_TOLERANCE_M = 1.5


class OrbitYaw(IntEnum):
    """MAVLink ``ORBIT_YAW_BEHAVIOUR``."""

    FRONT_TO_CENTER = mavlink2.ORBIT_YAW_BEHAVIOUR_HOLD_FRONT_TO_CIRCLE_CENTER
    INITIAL_HEADING = mavlink2.ORBIT_YAW_BEHAVIOUR_HOLD_INITIAL_HEADING
    UNCONTROLLED = mavlink2.ORBIT_YAW_BEHAVIOUR_UNCONTROLLED
    FRONT_TANGENT = mavlink2.ORBIT_YAW_BEHAVIOUR_HOLD_FRONT_TANGENT_TO_CIRCLE
    RC_CONTROLLED = mavlink2.ORBIT_YAW_BEHAVIOUR_RC_CONTROLLED


@dataclass(frozen=True)
class Orbit:
    """One orbit: centre and height (ENU), radius, direction, speed, heading behaviour."""

    center_enu_m: tuple[float, float]
    up_m: float
    radius_m: float
    clockwise: bool
    speed_m_s: float
    yaw: OrbitYaw
    initial_yaw_enu_rad: float
    #: orbits to fly before holding (0: forever)
    turns: float = 0.0

    def distance_from_circle_m(self, east_m: float, north_m: float) -> float:
        cx, cy = self.center_enu_m
        return abs(math.hypot(east_m - cx, north_m - cy) - self.radius_m)

    def nearest_point_enu_m(self, east_m: float, north_m: float) -> tuple[float, float]:
        cx, cy = self.center_enu_m
        dx, dy = east_m - cx, north_m - cy
        d = math.hypot(dx, dy)
        if d < 1e-6:
            dx, dy, d = 1.0, 0.0, 1.0  # at the centre: any point will do
        return cx + dx / d * self.radius_m, cy + dy / d * self.radius_m

    def angle_rad(self, east_m: float, north_m: float) -> float:
        """The vehicle's angle about the centre (ENU, counter-clockwise from east)."""
        cx, cy = self.center_enu_m
        return math.atan2(north_m - cy, east_m - cx)


def limited_speed_m_s(
    speed_m_s: float, radius_m: float, acceleration_max_m_s2: float, speed_max_m_s: float
) -> float:
    """The tangential speed PX4 flies: at most what ``v^2 / r <= a_max`` and the speed limit allow."""
    return min(abs(speed_m_s), math.sqrt(acceleration_max_m_s2 * radius_m), speed_max_m_s)


def orbit_setpoint(
    orbit: Orbit, position_enu_m: tuple[float, float, float], yaw_enu_rad: float
) -> TrajectorySetpoint:
    """The setpoint of one cycle on the circle (see the module docstring). Pure."""
    cx, cy = orbit.center_enu_m
    theta = orbit.angle_rad(position_enu_m[0], position_enu_m[1])
    r, v = orbit.radius_m, orbit.speed_m_s
    radial = (math.cos(theta), math.sin(theta))
    # Seen from above, clockwise is the negative angular direction of ENU.
    direction = -1.0 if orbit.clockwise else 1.0
    tangent = (-radial[1] * direction, radial[0] * direction)
    px, py = cx + radial[0] * r, cy + radial[1] * r
    centripetal = v * v / r
    if orbit.yaw is OrbitYaw.FRONT_TO_CENTER:
        yaw = math.atan2(-radial[1], -radial[0])
    elif orbit.yaw is OrbitYaw.FRONT_TANGENT:
        yaw = math.atan2(tangent[1], tangent[0])
    elif orbit.yaw is OrbitYaw.INITIAL_HEADING:
        yaw = orbit.initial_yaw_enu_rad
    else:
        yaw = yaw_enu_rad
    return TrajectorySetpoint(
        position_enu_m=(px, py, orbit.up_m),
        velocity_enu_m_s=(tangent[0] * v, tangent[1] * v, 0.0),
        acceleration_enu_m_s2=(-radial[0] * centripetal, -radial[1] * centripetal, 0.0),
        yaw_enu_rad=yaw,
        # The heading turns with the vehicle: one turn per revolution.
        yaw_rate_rad_s=direction * v / r
        if orbit.yaw in (OrbitYaw.FRONT_TO_CENTER, OrbitYaw.FRONT_TANGENT)
        else math.nan,
    )


def plan_orbit(
    params: ParamStore,
    *,
    center_enu_m: tuple[float, float],
    up_m: float,
    here_enu_m: tuple[float, float, float],
    current: Orbit | None,
    radius_m: float,
    speed_m_s: float,
    yaw_behaviour: float,
    turns: float,
    yaw_enu_rad: float,
) -> Orbit | str:
    """The orbit a ``DO_ORBIT`` asks for (NaN keeps ``current``'s value or takes PX4's), or why not.

    ``center_enu_m`` and ``up_m`` are already resolved from the command; ``here_enu_m`` and
    ``yaw_enu_rad`` are the vehicle's position and heading now.
    """
    radius_max = params.get("MC_ORBIT_RAD_MAX")
    if math.isfinite(radius_m) and radius_m != 0.0:
        radius, clockwise = abs(radius_m), radius_m > 0
    elif current is not None:
        radius, clockwise = current.radius_m, current.clockwise
    else:  # PX4: the vehicle's distance from the centre, at least the minimum
        distance = math.hypot(here_enu_m[0] - center_enu_m[0], here_enu_m[1] - center_enu_m[1])
        radius, clockwise = max(MIN_RADIUS_M, distance), True
    if not MIN_RADIUS_M <= radius <= radius_max:
        return f"Orbit denied: radius {radius:g} m outside [{MIN_RADIUS_M:g}, {radius_max:g}] m (MC_ORBIT_RAD_MAX)"
    if math.isfinite(speed_m_s) and speed_m_s != 0.0:
        speed = abs(speed_m_s)
    else:
        speed = current.speed_m_s if current is not None else DEFAULT_SPEED_M_S
    speed = limited_speed_m_s(speed, radius, params.get("MPC_ACC_HOR"), params.get("MPC_XY_VEL_MAX"))
    if math.isfinite(yaw_behaviour):
        try:
            yaw = OrbitYaw(round(yaw_behaviour))
        except ValueError:
            return f"Orbit denied: yaw behaviour {yaw_behaviour:g} unknown"
    else:
        yaw = OrbitYaw(params.get_int("MC_ORBIT_YAW_MOD"))
    return Orbit(
        center_enu_m=center_enu_m,
        up_m=up_m,
        radius_m=radius,
        clockwise=clockwise,
        speed_m_s=speed,
        yaw=yaw,
        initial_yaw_enu_rad=yaw_enu_rad,
        turns=turns if math.isfinite(turns) and turns > 0 else 0.0,
    )


class OrbitFlight:
    """An orbit being flown: the approach to the circle, then the circle, counting the turns."""

    def __init__(self, orbit: Orbit) -> None:
        self.orbit = orbit
        self.turned_rad = 0.0
        self._last_angle_rad = math.nan

    def output(
        self, guidance: AutoGuidance, state: VehicleState, *, yaw_enu_rad: float, dt_s: float
    ) -> TrajectorySetpoint | None:
        """This cycle's setpoint; None once the orbit's turns are flown (then Hold)."""
        orbit = self.orbit
        pos = state.position_enu_m
        if orbit.distance_from_circle_m(pos[0], pos[1]) > ON_CIRCLE_TOLERANCE_M:
            # Off the circle: fly to its nearest point first (PX4's approach), facing the centre.
            x, y = orbit.nearest_point_enu_m(pos[0], pos[1])
            guidance.carrot_to(state, (x, y, orbit.up_m), dt_s)
            self._last_angle_rad = math.nan
            facing = math.atan2(orbit.center_enu_m[1] - pos[1], orbit.center_enu_m[0] - pos[0])
            return guidance.carrot_setpoint(
                facing if orbit.yaw is OrbitYaw.FRONT_TO_CENTER else guidance.hold_yaw_enu_rad
            )
        angle = orbit.angle_rad(pos[0], pos[1])
        if math.isfinite(self._last_angle_rad):
            self.turned_rad += abs(math.remainder(angle - self._last_angle_rad, 2.0 * math.pi))
        self._last_angle_rad = angle
        if orbit.turns > 0 and self.turned_rad >= orbit.turns * 2.0 * math.pi:
            return None
        setpoint = orbit_setpoint(orbit, pos, yaw_enu_rad)
        guidance.carrot = setpoint.position_enu_m
        guidance.carrot_velocity = setpoint.velocity_enu_m_s
        return setpoint


__all__ = [
    "DEFAULT_RADIUS_M",
    "DEFAULT_SPEED_M_S",
    "MIN_RADIUS_M",
    "ON_CIRCLE_TOLERANCE_M",
    "Orbit",
    "OrbitFlight",
    "OrbitYaw",
    "limited_speed_m_s",
    "orbit_setpoint",
    "plan_orbit",
]
