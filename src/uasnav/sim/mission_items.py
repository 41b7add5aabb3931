"""Mission items as the vehicle stores them, and how their coordinates are read.

Items are kept exactly as MISSION_ITEM_INT carries them (so a download returns what was
uploaded). Coordinates of global frames are deg_e7 integers; a float MISSION_ITEM is converted on
arrival. The frames MAVSDK 4.1 sends are 3 (GLOBAL_RELATIVE_ALT) and 0 (GLOBAL) for the
installed binary, 6 and 5 (their ``_INT`` twins) in its source, and 2 (MISSION) for
non-positional items; all are accepted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink2


class MavFrame(IntEnum):
    """The MAV_FRAME values missions and commands use (pymavlink's numbers)."""

    GLOBAL = mavlink2.MAV_FRAME_GLOBAL
    LOCAL_NED = mavlink2.MAV_FRAME_LOCAL_NED
    MISSION = mavlink2.MAV_FRAME_MISSION
    GLOBAL_RELATIVE_ALT = mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT
    GLOBAL_INT = mavlink2.MAV_FRAME_GLOBAL_INT
    GLOBAL_RELATIVE_ALT_INT = mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    GLOBAL_TERRAIN_ALT = mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT
    GLOBAL_TERRAIN_ALT_INT = mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT


ALTITUDE_AMSL_FRAMES = frozenset({MavFrame.GLOBAL, MavFrame.GLOBAL_INT})
ALTITUDE_RELATIVE_FRAMES = frozenset(
    {
        MavFrame.GLOBAL_RELATIVE_ALT,
        MavFrame.GLOBAL_RELATIVE_ALT_INT,
        # Flat ground: terrain altitude is altitude above home.
        MavFrame.GLOBAL_TERRAIN_ALT,
        MavFrame.GLOBAL_TERRAIN_ALT_INT,
    }
)
GLOBAL_FRAMES = ALTITUDE_AMSL_FRAMES | ALTITUDE_RELATIVE_FRAMES
ACCEPTED_FRAMES = GLOBAL_FRAMES | {MavFrame.MISSION}


class MavCmd(IntEnum):
    """The MAV_CMD ids the mission executor and the command handler know."""

    NAV_WAYPOINT = mavlink2.MAV_CMD_NAV_WAYPOINT
    NAV_LOITER_UNLIM = mavlink2.MAV_CMD_NAV_LOITER_UNLIM
    NAV_LOITER_TIME = mavlink2.MAV_CMD_NAV_LOITER_TIME
    NAV_RETURN_TO_LAUNCH = mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH
    NAV_LAND = mavlink2.MAV_CMD_NAV_LAND
    NAV_TAKEOFF = mavlink2.MAV_CMD_NAV_TAKEOFF
    NAV_DELAY = mavlink2.MAV_CMD_NAV_DELAY
    DO_SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
    DO_CHANGE_SPEED = mavlink2.MAV_CMD_DO_CHANGE_SPEED
    DO_SET_HOME = mavlink2.MAV_CMD_DO_SET_HOME
    DO_REPOSITION = mavlink2.MAV_CMD_DO_REPOSITION
    DO_SET_MISSION_CURRENT = mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT
    PREFLIGHT_REBOOT_SHUTDOWN = mavlink2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN
    MISSION_START = mavlink2.MAV_CMD_MISSION_START
    COMPONENT_ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
    GET_MESSAGE_INTERVAL = mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL
    SET_MESSAGE_INTERVAL = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
    REQUEST_MESSAGE = mavlink2.MAV_CMD_REQUEST_MESSAGE
    REQUEST_PROTOCOL_VERSION = mavlink2.MAV_CMD_REQUEST_PROTOCOL_VERSION
    REQUEST_AUTOPILOT_CAPABILITIES = mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
    DO_ORBIT = mavlink2.MAV_CMD_DO_ORBIT
    INJECT_FAILURE = mavlink2.MAV_CMD_INJECT_FAILURE
    PREFLIGHT_CALIBRATION = mavlink2.MAV_CMD_PREFLIGHT_CALIBRATION


# Items the executor flies; every other command is a "do" item done the moment it is reached.
NAV_COMMANDS = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_RETURN_TO_LAUNCH,
        MavCmd.NAV_LAND,
        MavCmd.NAV_TAKEOFF,
        MavCmd.NAV_DELAY,
    }
)


@dataclass(frozen=True)
class MissionItem:
    """One stored item, fields as in MISSION_ITEM_INT (x/y deg_e7 for global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0

    @property
    def has_position(self) -> bool:
        """True when x/y hold a latitude/longitude (0/0 means "here", as PX4 reads it)."""
        return self.frame in GLOBAL_FRAMES and not (self.x == 0 and self.y == 0)

    @property
    def latitude_deg(self) -> float:
        return self.x * 1e-7

    @property
    def longitude_deg(self) -> float:
        return self.y * 1e-7

    def altitude_above_home_m(self, home_amsl_m: float) -> float:
        """Target altitude above home, NaN when the item has none."""
        if not math.isfinite(self.z) or self.frame not in GLOBAL_FRAMES:
            return math.nan
        if self.frame in ALTITUDE_AMSL_FRAMES:
            return self.z - home_amsl_m
        return self.z


def deg_e7(value_deg: float) -> int:
    """A latitude/longitude in degrees as the deg_e7 integer MAVLink's ``_INT`` messages carry."""
    if not math.isfinite(value_deg):
        return 0
    return round(value_deg * 1e7)


__all__ = [
    "ACCEPTED_FRAMES",
    "ALTITUDE_AMSL_FRAMES",
    "ALTITUDE_RELATIVE_FRAMES",
    "GLOBAL_FRAMES",
    "NAV_COMMANDS",
    "MavCmd",
    "MavFrame",
    "MissionItem",
    "deg_e7",
]
