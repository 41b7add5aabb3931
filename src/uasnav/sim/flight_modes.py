"""PX4 flight modes, landed states and command results as MAVLink carries them.

PX4 packs its mode into HEARTBEAT ``custom_mode`` as ``main_mode << 16 | sub_mode << 24``
(``px4_custom_mode.h``); MAVSDK decodes it back into its ``FlightMode``. ``DO_SET_MODE`` carries
the same (main, sub) pair in param2/param3.

The MAVLink enumerations below take their values from pymavlink's common dialect (never copied
by hand): named members where the code reads them, MAVLink's numbers on the wire.
"""

from __future__ import annotations

from enum import Enum, IntEnum

from pymavlink.dialects.v20 import common as mavlink2


class Px4Mode(Enum):
    """A PX4 (main_mode, sub_mode) pair."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    ORBIT = (3, 1)  # PX4_CUSTOM_SUB_MODE_POSCTL_ORBIT (MAV_CMD_DO_ORBIT)
    AUTO_READY = (4, 1)
    AUTO_TAKEOFF = (4, 2)
    AUTO_LOITER = (4, 3)  # "Hold"
    AUTO_MISSION = (4, 4)
    AUTO_RTL = (4, 5)
    AUTO_LAND = (4, 6)
    AUTO_FOLLOW_TARGET = (4, 8)  # MAVSDK's FollowMe
    ACRO = (5, 0)
    OFFBOARD = (6, 0)
    STABILIZED = (7, 0)

    @property
    def main_mode(self) -> int:
        return self.value[0]

    @property
    def sub_mode(self) -> int:
        return self.value[1]

    @property
    def custom_mode(self) -> int:
        """The HEARTBEAT ``custom_mode`` word."""
        return (self.main_mode << 16) | (self.sub_mode << 24)

    @property
    def is_auto(self) -> bool:
        return self.main_mode == 4

    @property
    def needs_manual_control(self) -> bool:
        """The modes flown from the sticks (PX4's ``mode_req_manual_control``)."""
        return self in (Px4Mode.MANUAL, Px4Mode.ALTCTL, Px4Mode.POSCTL, Px4Mode.ACRO, Px4Mode.STABILIZED)

    @property
    def label(self) -> str:
        """The name PX4's messages and QGroundControl give the mode ("Hold", "Return", ...)."""
        return _MODE_LABELS.get(self, self.name)

    @classmethod
    def from_main_sub(cls, main_mode: int, sub_mode: int) -> Px4Mode | None:
        """The mode of a ``DO_SET_MODE`` (main, sub) pair; None when PX4 has no such mode.

        PX4 treats AUTO with sub-mode 0 as the current auto mode; we map it to Hold.
        """
        if main_mode == 4 and sub_mode == 0:
            return cls.AUTO_LOITER
        for mode in cls:
            if mode.value == (main_mode, sub_mode):
                return mode
        if main_mode != 4:  # outside AUTO the sub-mode is a variant (e.g. Position slow): the main mode
            for mode in cls:
                if mode.value == (main_mode, 0):
                    return mode
        return None

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> Px4Mode | None:
        return cls.from_main_sub((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


_MODE_LABELS = {
    Px4Mode.AUTO_LOITER: "Hold",
    Px4Mode.AUTO_RTL: "Return",
    Px4Mode.AUTO_MISSION: "Mission",
    Px4Mode.AUTO_TAKEOFF: "Takeoff",
    Px4Mode.AUTO_LAND: "Land",
    Px4Mode.POSCTL: "Position",
    Px4Mode.ALTCTL: "Altitude",
    Px4Mode.STABILIZED: "Stabilized",
    Px4Mode.MANUAL: "Manual",
    Px4Mode.ORBIT: "Orbit",
    Px4Mode.AUTO_FOLLOW_TARGET: "Follow target",
}


class LandedState(IntEnum):
    """MAV_LANDED_STATE."""

    UNDEFINED = mavlink2.MAV_LANDED_STATE_UNDEFINED
    ON_GROUND = mavlink2.MAV_LANDED_STATE_ON_GROUND
    IN_AIR = mavlink2.MAV_LANDED_STATE_IN_AIR
    TAKEOFF = mavlink2.MAV_LANDED_STATE_TAKEOFF
    LANDING = mavlink2.MAV_LANDED_STATE_LANDING


class CommandResult(IntEnum):
    """MAV_RESULT."""

    ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
    TEMPORARILY_REJECTED = mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
    DENIED = mavlink2.MAV_RESULT_DENIED
    UNSUPPORTED = mavlink2.MAV_RESULT_UNSUPPORTED
    FAILED = mavlink2.MAV_RESULT_FAILED
    IN_PROGRESS = mavlink2.MAV_RESULT_IN_PROGRESS


class MissionState(IntEnum):
    """MISSION_STATE (MISSION_CURRENT.mission_state, a MAVLink 2 extension)."""

    UNKNOWN = mavlink2.MISSION_STATE_UNKNOWN
    NO_MISSION = mavlink2.MISSION_STATE_NO_MISSION
    NOT_STARTED = mavlink2.MISSION_STATE_NOT_STARTED
    ACTIVE = mavlink2.MISSION_STATE_ACTIVE
    PAUSED = mavlink2.MISSION_STATE_PAUSED
    COMPLETE = mavlink2.MISSION_STATE_COMPLETE


class Severity(IntEnum):
    """MAV_SEVERITY for STATUSTEXT."""

    EMERGENCY = mavlink2.MAV_SEVERITY_EMERGENCY
    ALERT = mavlink2.MAV_SEVERITY_ALERT
    CRITICAL = mavlink2.MAV_SEVERITY_CRITICAL
    ERROR = mavlink2.MAV_SEVERITY_ERROR
    WARNING = mavlink2.MAV_SEVERITY_WARNING
    NOTICE = mavlink2.MAV_SEVERITY_NOTICE
    INFO = mavlink2.MAV_SEVERITY_INFO
    DEBUG = mavlink2.MAV_SEVERITY_DEBUG


__all__ = ["CommandResult", "LandedState", "MissionState", "Px4Mode", "Severity"]
