"""PX4's multicopter land detector, simplified to what the simulator's truth offers.

Landed -> flying as soon as the vehicle is :data:`TAKEN_OFF_HEIGHT_M` above home and off the
ground; flying -> landed once it has rested (on the ground or below :data:`LANDED_HEIGHT_M`,
slower than :data:`LANDED_VZ_M_S` vertically and :data:`LANDED_VXY_M_S` horizontally) for
:data:`LANDED_TRIGGER_S`.
"""

from __future__ import annotations

import math
from enum import Enum

LANDED_HEIGHT_M = 0.15
TAKEN_OFF_HEIGHT_M = 0.5
LANDED_VZ_M_S = 0.25
LANDED_VXY_M_S = 0.5
LANDED_TRIGGER_S = 0.4


class LandEvent(Enum):
    TOOK_OFF = "took_off"
    LANDED = "landed"


class LandDetector:
    """See the module docstring. ``landed`` is the current verdict."""

    def __init__(self, *, landed: bool = True) -> None:
        self.landed = landed
        self._resting_s = 0.0

    def update(
        self,
        height_m: float,
        velocity_enu_m_s: tuple[float, float, float],
        on_ground: bool,
        dt_s: float,
    ) -> LandEvent | None:
        """One cycle: ``height_m`` above home; returns the change of verdict, if any."""
        vx, vy, vz = velocity_enu_m_s
        if self.landed:
            if height_m > TAKEN_OFF_HEIGHT_M and not on_ground:
                self.landed = False
                self._resting_s = 0.0
                return LandEvent.TOOK_OFF
            return None
        resting = (on_ground or height_m < LANDED_HEIGHT_M) and abs(vz) < LANDED_VZ_M_S
        resting = resting and math.hypot(vx, vy) < LANDED_VXY_M_S
        self._resting_s = self._resting_s + dt_s if resting else 0.0
        if self._resting_s >= LANDED_TRIGGER_S:
            self.landed = True
            return LandEvent.LANDED
        return None


__all__ = [
    "LANDED_HEIGHT_M",
    "LANDED_TRIGGER_S",
    "LANDED_VXY_M_S",
    "LANDED_VZ_M_S",
    "TAKEN_OFF_HEIGHT_M",
    "LandDetector",
    "LandEvent",
]
