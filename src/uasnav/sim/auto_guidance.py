"""The setpoint state the auto modes share: the carrot, the hold point and heading, a go-to goal.

Take-off, Hold, go-to (``DO_REPOSITION``), Land, Return and Mission all fly the carrot of
``guidance.py`` (a setpoint moved towards the target at the cruise speed) and hold a heading;
:class:`AutoGuidance` owns that state across cycles and mode changes. The heading rule of the
auto modes is PX4's ``MPC_YAW_MODE`` (:meth:`AutoGuidance.auto_yaw`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uasnav.sim.guidance import advance_carrot, landing_descent_m_s
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.state import TrajectorySetpoint, VehicleState

Vec3 = tuple[float, float, float]
NAN = math.nan

CARROT_MAX_LEAD_M = 4.0
AUTO_YAW_MIN_DISTANCE_M = 2.0  # MPC_YAW_MODE: nearer than this, the heading is kept


@dataclass
class Goal:
    """Where a go-to is flying: ENU target, optional yaw, speed."""

    position_enu_m: Vec3
    yaw_enu_rad: float = NAN
    speed_m_s: float = NAN


class AutoGuidance:
    """The carrot, Hold's target and heading, the go-to goal and the speed override (``DO_CHANGE_SPEED``)."""

    def __init__(self, params: ParamStore, position_enu_m: Vec3, yaw_enu_rad: float) -> None:
        self.params = params
        self.carrot: Vec3 = position_enu_m
        self.carrot_velocity: Vec3 = (0.0, 0.0, 0.0)
        self.goal: Goal | None = None
        self.hold_target: Vec3 = position_enu_m
        self.hold_yaw_enu_rad = yaw_enu_rad
        self.speed_override_m_s = NAN

    def restart(self, position_enu_m: Vec3) -> None:
        """A mode was entered: the carrot starts at the vehicle, at rest, and no goal is kept."""
        self.carrot = position_enu_m
        self.carrot_velocity = (0.0, 0.0, 0.0)
        self.goal = None

    def cruise_m_s(self) -> float:
        speed = self.speed_override_m_s
        if not math.isfinite(speed) or speed <= 0:
            speed = self.params.get("MPC_XY_CRUISE")
        return min(speed, self.params.get("MPC_XY_VEL_MAX"))

    def carrot_to(self, state: VehicleState, target: Vec3, dt_s: float, speed_m_s: float = NAN) -> None:
        p = self.params
        speed = speed_m_s if math.isfinite(speed_m_s) and speed_m_s > 0 else self.cruise_m_s()
        step = advance_carrot(
            self.carrot,
            target,
            state.position_enu_m,
            speed_xy_m_s=min(speed, p.get("MPC_XY_VEL_MAX")),
            climb_m_s=p.get("MPC_Z_VEL_MAX_UP"),
            descent_m_s=p.get("MPC_Z_VEL_MAX_DN"),
            decel_m_s2=p.get("MPC_ACC_HOR_MAX") * 0.5,
            max_lead_m=CARROT_MAX_LEAD_M,
            dt_s=dt_s,
        )
        self.carrot, self.carrot_velocity = step.position_enu_m, step.velocity_enu_m_s

    def carrot_setpoint(self, yaw_enu_rad: float) -> TrajectorySetpoint:
        return TrajectorySetpoint(
            position_enu_m=self.carrot, velocity_enu_m_s=self.carrot_velocity, yaw_enu_rad=yaw_enu_rad
        )

    def auto_yaw(self, state: VehicleState, target_enu_m: Vec3, home_enu_m: Vec3) -> float:
        """The heading of ``MPC_YAW_MODE`` flying to ``target_enu_m`` (PX4's default 0: face it).

        Within :data:`AUTO_YAW_MIN_DISTANCE_M` of where it should point from, the heading is kept
        (PX4 locks the yaw near a waypoint rather than spin over it).
        """
        pos, home = state.position_enu_m, home_enu_m
        mode = self.params.get_int("MPC_YAW_MODE")
        if mode == 1:
            vector = (home[0] - pos[0], home[1] - pos[1])
        elif mode == 2:
            vector = (pos[0] - home[0], pos[1] - home[1])
        elif mode == 3:
            vector = (self.carrot_velocity[0], self.carrot_velocity[1])
        else:  # 0 (and 4, which also turns first): towards the waypoint
            vector = (target_enu_m[0] - pos[0], target_enu_m[1] - pos[1])
        reach = 0.3 if mode == 3 else AUTO_YAW_MIN_DISTANCE_M
        if math.hypot(*vector) > reach:
            self.hold_yaw_enu_rad = math.atan2(vector[1], vector[0])
        return self.hold_yaw_enu_rad

    def hold_output(self, state: VehicleState, dt_s: float, home_enu_m: Vec3) -> TrajectorySetpoint:
        """Hold: fly the go-to goal if there is one, else hold the braking point."""
        goal = self.goal
        if goal is not None:
            self.carrot_to(state, goal.position_enu_m, dt_s, goal.speed_m_s)
            yaw = goal.yaw_enu_rad
            if not math.isfinite(yaw):
                yaw = self.auto_yaw(state, goal.position_enu_m, home_enu_m)
            return self.carrot_setpoint(yaw)
        self.carrot_to(state, self.hold_target, dt_s)
        return self.carrot_setpoint(self.hold_yaw_enu_rad)

    def land_output(self, xy: tuple[float, ...], height_m: float) -> TrajectorySetpoint:
        """Descend over ``xy`` on PX4's landing speed profile (``height_m`` above home)."""
        p = self.params
        descent = landing_descent_m_s(
            height_m,
            max_descent_m_s=p.get("MPC_Z_VEL_MAX_DN"),
            land_speed_m_s=p.get("MPC_LAND_SPEED"),
            alt1_m=p.get("MPC_LAND_ALT1"),
            alt2_m=p.get("MPC_LAND_ALT2"),
        )
        return TrajectorySetpoint(
            position_enu_m=(xy[0], xy[1], NAN),
            velocity_enu_m_s=(0.0, 0.0, -descent),
            yaw_enu_rad=self.hold_yaw_enu_rad,
        )


def distance_m(a: Vec3, b: Vec3) -> tuple[float, float]:
    """(horizontal, vertical) distance."""
    return math.hypot(a[0] - b[0], a[1] - b[1]), abs(a[2] - b[2])


__all__ = ["AUTO_YAW_MIN_DISTANCE_M", "CARROT_MAX_LEAD_M", "AutoGuidance", "Goal", "distance_m"]
