"""The navigator's vocabulary: its states, and typed records of everything it did.

:class:`NavigationLog` is what ``navigation.json`` holds (every transition, every velocity
command with the frame it came from, every recognition with the fix it gave);
:class:`NavigationOutcome` is how a flight ended from the agent's point of view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Literal

#: what the navigator does when it gives up: land where it is, or return to the launch point
AgentFailsafe = Literal["return", "land"]


class NavState(Enum):
    IDLE = "idle"
    TAKING_OFF = "taking_off"
    CONFIRMING_START = "confirming_start"
    DECIDING = "deciding"
    TRANSIT = "transit"
    CENTERING = "centering"
    LOST = "lost"
    HOLDING_BLIND = "holding_blind"
    RELOCALISING = "relocalising"
    LANDING = "landing"
    FAILSAFE = "failsafe"
    DONE = "done"
    ABORTED = "aborted"


TERMINAL_STATES = (NavState.DONE, NavState.ABORTED)


@dataclass(frozen=True)
class TransitionRecord:
    time_s: float
    source: str
    target: str
    reason: str


@dataclass(frozen=True)
class CommandRecord:
    """A velocity setpoint the navigator sent; ``frame_sequence`` is the frame it came from."""

    time_s: float
    north_m_s: float
    east_m_s: float
    down_m_s: float
    yaw_ned_rad: float
    state: str
    frame_sequence: int | None
    frame_recognised: bool
    limited_by: tuple[str, ...] = ()

    @property
    def is_motion(self) -> bool:
        return math.hypot(self.north_m_s, self.east_m_s) > 1e-9


@dataclass(frozen=True)
class RecognitionRecord:
    time_s: float
    frame_sequence: int
    landmark_id: str | None
    offset_east_m: float
    offset_north_m: float
    confidence: float
    latency_s: float
    state: str
    kind: str = "candidates"  # or "global"
    #: the vehicle position this fix implies (ENU m, tilt-corrected); NaN when it gave none
    estimate_east_m: float = math.nan
    estimate_north_m: float = math.nan
    #: where the answer places the vehicle at the frame's moment (ENU m, tilt-corrected): the
    #: evidence the fusion weighed; NaN without an answer
    position_east_m: float = math.nan
    position_north_m: float = math.nan
    #: whether the navigator acted on it (a fix): recognised, and agreeing with the fused evidence
    used: bool = False
    #: the evidence filter after this frame (None / NaN without fusion)
    fused_landmark_id: str | None = None
    fused_probability: float = math.nan
    #: a frame the recogniser refused alone whose placement counted toward the fused belief, weighed
    #: by its likelihood ratio (NaN: none); ``landmark_id`` stays None for it
    weak_landmark_id: str | None = None
    weak_likelihood_ratio: float = math.nan


@dataclass
class NavigationLog:
    transitions: list[TransitionRecord] = field(default_factory=list)
    commands: list[CommandRecord] = field(default_factory=list)
    recognitions: list[RecognitionRecord] = field(default_factory=list)
    visited: list[str] = field(default_factory=list)
    actions: list[str] = field(default_factory=list)
    frames_processed: int = 0
    blank_frames: int = 0
    relocalisations: int = 0
    #: recognised frames the navigator did not act on because the fused evidence outvoted them
    fusion_rejections: int = 0


@dataclass(frozen=True)
class NavigationOutcome:
    """How the flight ended, from the agent's point of view (ground truth is the runner's)."""

    reached_goal: bool
    final_state: NavState
    reason: str
    failsafe_engaged: AgentFailsafe | None
    start_time_s: float
    end_time_s: float
    log: NavigationLog

    @property
    def mission_time_s(self) -> float:
        return self.end_time_s - self.start_time_s


__all__ = [
    "TERMINAL_STATES",
    "AgentFailsafe",
    "CommandRecord",
    "NavState",
    "NavigationLog",
    "NavigationOutcome",
    "RecognitionRecord",
    "TransitionRecord",
]
