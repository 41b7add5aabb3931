"""PX4's Takeoff mode: climb over the take-off point to ``MIS_TAKEOFF_ALT`` (or the command's
altitude), then Hold.

The climb follows ``MPC_TKO_SPEED``, slowing near the altitude; within
:data:`TAKEOFF_ALT_ACCEPT_M` of it the take-off is complete and the commander switches to Hold
where Hold can run. Where it cannot (no global position), PX4's navigator keeps holding the
take-off point in Takeoff mode: :attr:`Takeoff.done`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uasnav.sim.auto_guidance import AutoGuidance
from uasnav.sim.state import TrajectorySetpoint, VehicleState

Vec3 = tuple[float, float, float]
NAN = math.nan

TAKEOFF_ALT_ACCEPT_M = 0.3
_TAKEOFF_DECEL_M_S2 = 1.0  # the climb slows as sqrt(2 a dz) near the altitude


@dataclass
class Takeoff:
    """One take-off: over ``xy`` (ENU) to ``altitude_m`` above home."""

    xy: tuple[float, ...]
    altitude_m: float = 0.0
    #: reached, and Hold could not run: holding in Takeoff
    done: bool = False

    def target_enu_m(self, home_up_m: float) -> Vec3:
        return (self.xy[0], self.xy[1], home_up_m + self.altitude_m)

    def output(
        self,
        guidance: AutoGuidance,
        state: VehicleState,
        *,
        home_up_m: float,
        climb_m_s: float,
        landed: bool,
        dt_s: float,
    ) -> TrajectorySetpoint | None:
        """This cycle's setpoint; None when the altitude is reached now (the commander decides next)."""
        target = self.target_enu_m(home_up_m)
        if self.done:
            guidance.carrot_to(state, guidance.hold_target, dt_s)
            return guidance.carrot_setpoint(guidance.hold_yaw_enu_rad)
        z_err = target[2] - state.position_enu_m[2]
        if not landed and abs(z_err) < TAKEOFF_ALT_ACCEPT_M:
            return None
        vz = math.copysign(min(climb_m_s, math.sqrt(2.0 * _TAKEOFF_DECEL_M_S2 * abs(z_err))), z_err)
        return TrajectorySetpoint(
            position_enu_m=(target[0], target[1], NAN),
            velocity_enu_m_s=(0.0, 0.0, vz),
            yaw_enu_rad=guidance.hold_yaw_enu_rad,
        )


__all__ = ["TAKEOFF_ALT_ACCEPT_M", "Takeoff"]
