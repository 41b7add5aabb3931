"""PX4's Return mode: climb to ``RTL_RETURN_ALT``, fly home, loiter ``RTL_LAND_DELAY``, land.

The phases are PX4's (``RTL``): the climb ends at the return altitude (or at once near home),
the return leg keeps the return altitude or a higher one (PX4 never descends first) and faces
home by ``MPC_YAW_MODE``, the loiter over home lasts ``RTL_LAND_DELAY`` (at least 0 s), and the
landing follows the landing speed profile.
"""

from __future__ import annotations

import math
from enum import Enum

from uasnav.sim.auto_guidance import AutoGuidance, distance_m
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.state import TrajectorySetpoint, VehicleState

Vec3 = tuple[float, float, float]
NAN = math.nan


class RtlPhase(Enum):
    CLIMB = "climb"
    RETURN = "return"
    LOITER = "loiter"
    LAND = "land"


class ReturnToLaunch:
    """The phase of a return and its altitude above home."""

    def __init__(self) -> None:
        self.phase = RtlPhase.CLIMB
        self.altitude_m = 0.0
        self.loiter_until_s = NAN

    @property
    def landing(self) -> bool:
        return self.phase is RtlPhase.LAND

    def start(self, height_m: float, params: ParamStore) -> None:
        """Return mode entered ``height_m`` above home."""
        self.phase = RtlPhase.CLIMB
        self.altitude_m = max(height_m, params.get("RTL_RETURN_ALT"))
        self.loiter_until_s = NAN

    def output(
        self,
        guidance: AutoGuidance,
        state: VehicleState,
        *,
        home_enu_m: Vec3,
        time_s: float,
        dt_s: float,
    ) -> TrajectorySetpoint:
        params = guidance.params
        home = home_enu_m
        pos = state.position_enu_m
        rtl_z = home[2] + self.altitude_m
        accept = params.get("NAV_ACC_RAD")
        if self.phase is RtlPhase.CLIMB:
            near_home = math.hypot(pos[0] - home[0], pos[1] - home[1]) < accept
            if near_home or pos[2] >= rtl_z - params.get("NAV_MC_ALT_RAD"):
                self.phase = RtlPhase.RETURN
                guidance.carrot = pos
            else:
                guidance.carrot_to(state, (guidance.carrot[0], guidance.carrot[1], rtl_z), dt_s)
                return guidance.carrot_setpoint(guidance.hold_yaw_enu_rad)
        if self.phase is RtlPhase.RETURN:
            # Return at the return altitude, or higher if already higher (PX4 never descends first).
            target = (home[0], home[1], max(rtl_z, guidance.carrot[2]))
            guidance.carrot_to(state, target, dt_s)
            horizontal, _ = distance_m(pos, target)
            if horizontal < accept and math.hypot(*guidance.carrot_velocity[:2]) < 1e-3:
                self.phase = RtlPhase.LOITER
                delay = params.get("RTL_LAND_DELAY")
                self.loiter_until_s = time_s + max(delay, 0.0)
            return guidance.carrot_setpoint(guidance.auto_yaw(state, target, home))
        if self.phase is RtlPhase.LOITER:
            if time_s >= self.loiter_until_s:
                self.phase = RtlPhase.LAND
            else:
                guidance.carrot_to(state, (home[0], home[1], guidance.carrot[2]), dt_s)
                return guidance.carrot_setpoint(guidance.hold_yaw_enu_rad)
        return guidance.land_output(home[:2], pos[2] - home[2])


__all__ = ["ReturnToLaunch", "RtlPhase"]
