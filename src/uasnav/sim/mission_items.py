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


class MavFrame(IntEnum):
    GLOBAL = 0
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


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

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    NAV_DELAY = 93
    DO_SET_MODE = 176
    DO_CHANGE_SPEED = 178
    DO_SET_HOME = 179
    DO_REPOSITION = 192
    DO_SET_MISSION_CURRENT = 224
    PREFLIGHT_REBOOT_SHUTDOWN = 246
    MISSION_START = 300
    COMPONENT_ARM_DISARM = 400
    GET_MESSAGE_INTERVAL = 510
    SET_MESSAGE_INTERVAL = 511
    REQUEST_MESSAGE = 512
    REQUEST_PROTOCOL_VERSION = 519
    REQUEST_AUTOPILOT_CAPABILITIES = 520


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
