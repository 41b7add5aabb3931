"""An uploaded mission and how far the vehicle is through it (MISSION_CURRENT's view).

:func:`check_mission` judges an upload as PX4 does (its ``MAV_MISSION_RESULT``, pymavlink's
constants); :class:`MissionProgress` holds the items, the current item, the MISSION_STATE and
the per-item timers the commander's mission executor uses.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.sim.flight_modes import MissionState
from uasnav.sim.mission_items import ACCEPTED_FRAMES, NAV_COMMANDS, MissionItem

#: the most items a mission may have (MAV_MISSION_NO_SPACE above)
MAX_MISSION_ITEMS = 2000


class MissionCheck(NamedTuple):
    """An upload's ``MAV_MISSION_RESULT`` and the item that decided a refusal (None: the whole list)."""

    result: int
    item: MissionItem | None = None

    @property
    def accepted(self) -> bool:
        return self.result == mavlink2.MAV_MISSION_ACCEPTED


def check_mission(items: Sequence[MissionItem], target_ok: Callable[[float, float], bool]) -> MissionCheck:
    """The ``MAV_MISSION_RESULT`` of an upload: accepted, or why not (and which item).

    ``target_ok(latitude_deg, longitude_deg)`` says whether a navigation item's position can be
    flown to.
    """
    if len(items) > MAX_MISSION_ITEMS:
        return MissionCheck(int(mavlink2.MAV_MISSION_NO_SPACE))
    for item in items:
        if item.frame not in ACCEPTED_FRAMES and item.command in NAV_COMMANDS:
            return MissionCheck(int(mavlink2.MAV_MISSION_UNSUPPORTED_FRAME), item)
        positioned = item.has_position and item.command in NAV_COMMANDS
        if positioned and not target_ok(item.latitude_deg, item.longitude_deg):
            return MissionCheck(int(mavlink2.MAV_MISSION_INVALID_PARAM5_X), item)
    return MissionCheck(int(mavlink2.MAV_MISSION_ACCEPTED))


@dataclass
class MissionProgress:
    """The mission the vehicle holds and where it is in it."""

    items: list[MissionItem] = field(default_factory=list)
    current: int = 0
    state: MissionState = MissionState.NO_MISSION
    #: the speed a DO_CHANGE_SPEED item set (NaN: cruise)
    speed_m_s: float = math.nan
    #: end of a waypoint's hold time, NaN when not holding
    hold_until_s: float = math.nan
    #: the vehicle was landed when the mission started: climb first
    takeoff_first: bool = False

    @classmethod
    def uploaded(cls, items: Sequence[MissionItem]) -> MissionProgress:
        """A fresh mission, not started (no mission when empty)."""
        return cls(items=list(items), state=MissionState.NOT_STARTED if items else MissionState.NO_MISSION)

    def start(self, *, landed: bool) -> None:
        """The vehicle entered Mission mode."""
        self.state = MissionState.ACTIVE
        self.hold_until_s = math.nan
        self.takeoff_first = landed

    def pause(self) -> None:
        """The vehicle left Mission mode while the mission was active."""
        if self.state is MissionState.ACTIVE:
            self.state = MissionState.PAUSED

    def set_current(self, seq: int) -> None:
        self.current = seq
        self.hold_until_s = math.nan

    @property
    def on_last_item(self) -> bool:
        return self.current + 1 >= len(self.items)


__all__ = ["MAX_MISSION_ITEMS", "MissionCheck", "MissionProgress", "check_mission"]
