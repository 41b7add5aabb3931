"""What each PX4 mode needs from the estimator, as PX4's commander judges it (multicopter).

The facts follow PX4's ``src/modules/commander/ModeUtil/mode_requirements.cpp`` (rotary wing)
and its failsafe framework (``failsafe/framework.cpp``), reduced to what this vehicle models:

===================  =========================================================================
mode                 needs
===================  =========================================================================
Hold (AUTO_LOITER)   global position (GPS, or a local position with a global reference)
Return (AUTO_RTL)    global position and a home position; prevents arming
Mission              global position and a valid mission
Takeoff              local position (rotary wing: no global position needed)
Land                 local position (relaxed accuracy is enough); prevents arming
Offboard             an offboard setpoint stream (checked by the commander, not here)
Position             local position and manual control (``MANUAL_CONTROL`` sticks)
Altitude, Stabilized manual control
Orbit, Follow target global position (their centre and target are latitude/longitude)
===================  =========================================================================

PX4 applies them in three places, and so does the simulator's commander:

* **mode switch**: while armed, a switch to a mode that cannot run is refused
  (``TEMPORARILY_REJECTED``); while disarmed every switch is allowed (PX4's
  ``UserModeIntention::change``: "always allow mode change while disarmed");
* **arming**: refused while the current mode cannot run (PX4's ``ModeChecks``: "No valid global
  position estimate"), so a GPS-denied vehicle arms in Takeoff (``NAV_TAKEOFF`` while disarmed
  selects it; arming then climbs, as PX4's own ``commander takeoff`` does) or in Offboard;
* **fallbacks**: after take-off PX4 switches to Hold only if Hold can run (otherwise the vehicle
  stays in Takeoff, holding the take-off point); a failsafe action falls back Hold -> Return ->
  Land when its mode cannot run (a GPS-denied Hold or Return failsafe lands:
  ``failsafes.resolve_action``).

The GPS-denied vehicle (``gps_enabled=False``) models a flow + range-finder estimator: it has a
local position (dead-reckoned from flow, which PX4's checks see and MAVSDK reports as
``is_local_position_ok``) and no global or home position. The simulator still never *sends* a
horizontal position in that mode (``mavlink_telemetry.py``): the agent must not see one.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Flag, auto

from uasnav.sim.flight_modes import Px4Mode


class Needs(Flag):
    """Estimator facts a mode can require."""

    NOTHING = 0
    LOCAL_POSITION = auto()
    GLOBAL_POSITION = auto()
    HOME_POSITION = auto()
    MANUAL_CONTROL = auto()


MODE_NEEDS: dict[Px4Mode, Needs] = {
    Px4Mode.AUTO_LOITER: Needs.GLOBAL_POSITION | Needs.LOCAL_POSITION,
    Px4Mode.AUTO_RTL: Needs.GLOBAL_POSITION | Needs.LOCAL_POSITION | Needs.HOME_POSITION,
    Px4Mode.AUTO_MISSION: Needs.GLOBAL_POSITION | Needs.LOCAL_POSITION,
    Px4Mode.AUTO_TAKEOFF: Needs.LOCAL_POSITION,
    Px4Mode.AUTO_LAND: Needs.LOCAL_POSITION,
    Px4Mode.POSCTL: Needs.LOCAL_POSITION | Needs.MANUAL_CONTROL,
    Px4Mode.ALTCTL: Needs.MANUAL_CONTROL,
    Px4Mode.STABILIZED: Needs.MANUAL_CONTROL,
    Px4Mode.MANUAL: Needs.MANUAL_CONTROL,
    Px4Mode.ACRO: Needs.MANUAL_CONTROL,
    Px4Mode.ORBIT: Needs.GLOBAL_POSITION | Needs.LOCAL_POSITION,
    Px4Mode.AUTO_FOLLOW_TARGET: Needs.GLOBAL_POSITION | Needs.LOCAL_POSITION,
}

_WORDS = {
    Needs.GLOBAL_POSITION: "a global position",
    Needs.LOCAL_POSITION: "a local position",
    Needs.HOME_POSITION: "a home position",
    Needs.MANUAL_CONTROL: "manual control input",
}


@dataclass(frozen=True)
class Estimates:
    """What the vehicle's estimator has, and whether manual control input arrives."""

    local_position: bool = True
    global_position: bool = True
    home_position: bool = True
    manual_control: bool = True

    @classmethod
    def of_vehicle(cls, *, gps_enabled: bool, manual_control: bool = True) -> Estimates:
        """GPS: everything; GPS-denied (flow + range finder): a local position only."""
        return cls(
            local_position=True,
            global_position=gps_enabled,
            home_position=gps_enabled,
            manual_control=manual_control,
        )

    def has(self) -> Needs:
        have = Needs.NOTHING
        if self.local_position:
            have |= Needs.LOCAL_POSITION
        if self.global_position:
            have |= Needs.GLOBAL_POSITION
        if self.home_position:
            have |= Needs.HOME_POSITION
        if self.manual_control:
            have |= Needs.MANUAL_CONTROL
        return have


def missing(mode: Px4Mode, estimates: Estimates) -> Needs:
    """What ``mode`` needs and the estimator lacks (``Needs.NOTHING``: it can run)."""
    return MODE_NEEDS.get(mode, Needs.NOTHING) & ~estimates.has()


def can_run(mode: Px4Mode, estimates: Estimates) -> bool:
    return not missing(mode, estimates)


def describe(needs: Needs) -> str:
    """``"a global position and a home position"``."""
    words = [text for flag, text in _WORDS.items() if flag in needs]
    return " and ".join(words) or "nothing"


__all__ = ["MODE_NEEDS", "Estimates", "Needs", "can_run", "describe", "missing"]
