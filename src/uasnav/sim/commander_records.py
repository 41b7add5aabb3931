"""The records the commander takes and gives: offboard setpoints, command outcomes, events, status.

The MAVLink endpoint, the in-process ``SimVehicle`` and the telemetry read these; they hold no
behaviour (the commander, ``commander.py``, decides).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uasnav.sim.flight_modes import CommandResult, LandedState, MissionState, Px4Mode, Severity
from uasnav.sim.orbit import Orbit

Vec3 = tuple[float, float, float]
NAN = math.nan
NAN3: Vec3 = (NAN, NAN, NAN)


@dataclass(frozen=True)
class OffboardSetpoint:
    """A client setpoint already in the simulator's frames (the endpoint converts from NED/FRD).

    NaN components are not controlled. ``velocity_heading_flu_m_s`` (body-frame velocity, as
    ``MAV_FRAME_BODY_NED``) is rotated by the heading when used; it replaces the ENU velocity.
    An attitude or body-rate setpoint (``SET_ATTITUDE_TARGET``) comes with a thrust fraction and
    replaces the rest.
    """

    position_enu_m: Vec3 = NAN3
    velocity_enu_m_s: Vec3 = NAN3
    acceleration_enu_m_s2: Vec3 = NAN3
    velocity_heading_flu_m_s: Vec3 | None = None
    yaw_enu_rad: float = NAN
    yaw_rate_enu_rad_s: float = NAN
    attitude_enu_flu_wxyz: tuple[float, float, float, float] | None = None
    body_rate_flu_rad_s: Vec3 | None = None
    thrust_fraction: float = NAN

    @property
    def has_horizontal_position(self) -> bool:
        return math.isfinite(self.position_enu_m[0]) or math.isfinite(self.position_enu_m[1])


@dataclass(frozen=True)
class CommandOutcome:
    result: CommandResult
    text: str = ""
    #: the text was already sent as a STATUSTEXT (refusals are always told: the endpoint tells the rest)
    said: bool = False

    @property
    def accepted(self) -> bool:
        return self.result is CommandResult.ACCEPTED


ACCEPTED = CommandOutcome(CommandResult.ACCEPTED)


@dataclass(frozen=True)
class StatusText:
    severity: Severity
    text: str


@dataclass(frozen=True)
class MissionItemReached:
    seq: int


@dataclass(frozen=True)
class MissionCurrentChanged:
    seq: int


CommanderEvent = StatusText | MissionItemReached | MissionCurrentChanged


@dataclass(frozen=True)
class CommanderStatus:
    """What telemetry reports about the commander (a snapshot)."""

    armed: bool
    mode: Px4Mode
    landed_state: LandedState
    failsafe: str | None
    home_enu_m: Vec3
    mission_current: int
    mission_count: int
    mission_state: MissionState
    gps_enabled: bool
    #: the receiver has a fix (False without GPS, or with GPS failed by failure injection)
    gps_fix: bool = True
    #: the estimator has a global position (GPS, or dead reckoning for a while after losing it)
    global_position_valid: bool = True
    #: the orbit being flown in Orbit mode
    orbit: Orbit | None = None


__all__ = [
    "ACCEPTED",
    "NAN3",
    "CommandOutcome",
    "CommanderEvent",
    "CommanderStatus",
    "MissionCurrentChanged",
    "MissionItemReached",
    "OffboardSetpoint",
    "StatusText",
    "Vec3",
]
