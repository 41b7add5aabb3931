"""PX4's Offboard mode: the client's setpoint stream, judged and flown.

A setpoint is usable when nothing in it is infinite (NaN means "not controlled"), a horizontal
position comes only to a vehicle with a global position, and an attitude or body-rate setpoint
has every component and a thrust in [0, 1]. The stream is alive while the last setpoint is
younger than ``COM_OF_LOSS_T`` on the link clock (PX4's ``offboardCheck``: the same time-out as
the offboard-loss failsafe). Velocities are limited to ``MPC_XY_VEL_MAX`` and the vertical
limits; a body-frame velocity turns with the heading; without a yaw or yaw rate the heading is
held.
"""

from __future__ import annotations

import math

from uasnav.frames import enu_from_heading_flu
from uasnav.sim.commander_records import OffboardSetpoint
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.state import TrajectorySetpoint, VehicleState

Vec3 = tuple[float, float, float]


def setpoint_usable(setpoint: OffboardSetpoint, *, global_position_valid: bool) -> bool:
    """Whether the vehicle can use ``setpoint`` (see the module docstring)."""
    if not global_position_valid and setpoint.has_horizontal_position:
        return False
    values = (
        *setpoint.position_enu_m,
        *setpoint.velocity_enu_m_s,
        *setpoint.acceleration_enu_m_s2,
        *(setpoint.velocity_heading_flu_m_s or ()),
        setpoint.yaw_enu_rad,
        setpoint.yaw_rate_enu_rad_s,
    )
    if any(math.isinf(v) for v in values):  # NaN means "not controlled"; infinity is garbage
        return False
    attitude = (*(setpoint.attitude_enu_flu_wxyz or ()), *(setpoint.body_rate_flu_rad_s or ()))
    # An attitude or rate setpoint needs every component and a thrust in [0, 1].
    return not attitude or (
        all(math.isfinite(v) for v in attitude) and 0.0 <= setpoint.thrust_fraction <= 1.0
    )


class OffboardStream:
    """The newest accepted setpoint and when (link time) it came."""

    def __init__(self) -> None:
        self.setpoint: OffboardSetpoint | None = None
        self.time_s = -math.inf

    def take(self, setpoint: OffboardSetpoint, link_time_s: float) -> None:
        self.setpoint = setpoint
        self.time_s = link_time_s

    def alive(self, params: ParamStore, link_time_s: float) -> bool:
        """PX4's ``offboardCheck``: a setpoint younger than ``COM_OF_LOSS_T``."""
        return self.setpoint is not None and link_time_s - self.time_s < params.get("COM_OF_LOSS_T")


def limit_velocity(params: ParamStore, velocity: Vec3) -> Vec3:
    vx, vy, vz = velocity
    if math.isfinite(vx) and math.isfinite(vy):
        speed = math.hypot(vx, vy)
        vmax = params.get("MPC_XY_VEL_MAX")
        if speed > vmax:
            vx, vy = vx * vmax / speed, vy * vmax / speed
    if math.isfinite(vz):
        vz = min(max(vz, -params.get("MPC_Z_VEL_MAX_DN")), params.get("MPC_Z_VEL_MAX_UP"))
    return (vx, vy, vz)


def offboard_output(
    params: ParamStore,
    setpoint: OffboardSetpoint | None,
    state: VehicleState,
    *,
    yaw_enu_rad: float,
    hold_yaw_enu_rad: float,
) -> tuple[TrajectorySetpoint, float]:
    """(the setpoint flown, the heading to hold next) for the client's ``setpoint``.

    ``yaw_enu_rad`` is the vehicle's heading now; ``hold_yaw_enu_rad`` the one held while the
    client gives none.
    """
    sp = setpoint
    if sp is None:  # cannot happen while admitted; hold in place rather than fail
        return TrajectorySetpoint(
            position_enu_m=state.position_enu_m, yaw_enu_rad=yaw_enu_rad
        ), hold_yaw_enu_rad
    if sp.attitude_enu_flu_wxyz is not None or sp.body_rate_flu_rad_s is not None:
        attitude = TrajectorySetpoint(
            attitude_enu_flu_wxyz=sp.attitude_enu_flu_wxyz,
            body_rate_flu_rad_s=sp.body_rate_flu_rad_s,
            thrust_fraction=sp.thrust_fraction,
        )
        return attitude, yaw_enu_rad
    velocity = sp.velocity_enu_m_s
    if sp.velocity_heading_flu_m_s is not None:
        v = enu_from_heading_flu(sp.velocity_heading_flu_m_s, yaw_enu_rad)
        velocity = (float(v[0]), float(v[1]), float(v[2]))
    velocity = limit_velocity(params, velocity)
    yaw = sp.yaw_enu_rad
    if not math.isfinite(yaw) and not math.isfinite(sp.yaw_rate_enu_rad_s):
        yaw = hold_yaw_enu_rad
    else:
        hold_yaw_enu_rad = yaw_enu_rad
    flown = TrajectorySetpoint(
        position_enu_m=sp.position_enu_m,
        velocity_enu_m_s=velocity,
        acceleration_enu_m_s2=sp.acceleration_enu_m_s2,
        yaw_enu_rad=yaw,
        yaw_rate_rad_s=sp.yaw_rate_enu_rad_s,
    )
    return flown, hold_yaw_enu_rad


__all__ = ["OffboardStream", "limit_velocity", "offboard_output", "setpoint_usable"]
