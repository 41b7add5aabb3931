"""Arrival over a landmark, from the sequence of centre offsets while approaching it.

Two rules, as in the paper and beyond it:

* **radius** — arrived as soon as the measured offset is under ``radius_m``;
* **minimum** (the paper's) — arrived when the offset has passed its minimum: it rose by
  ``rise_m`` above the smallest offset seen, and that minimum was within ``capture_m`` (so
  noise far away is not an arrival).

``rule="either"`` (the default) fires on whichever comes first. Frames without a recognition of
the target are counted; after ``max_missed`` of them in a row the track resets (the minimum
seen before a long gap says nothing about where the vehicle is now).

The offset itself (``MatchResult.offset_east_m / offset_north_m``) is what a centring controller
servos to zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from pydantic import Field

from uasnav.config import FrozenModel
from uasnav.errors import VisionError


class ArrivalConfig(FrozenModel):
    rule: Literal["radius", "minimum", "either"] = "either"
    radius_m: float = Field(default=1.0, gt=0.0)
    rise_m: float = Field(default=0.75, gt=0.0, description="rise above the minimum that proves it passed")
    capture_m: float = Field(default=8.0, gt=0.0, description="a minimum farther than this is not an arrival")
    max_missed: int = Field(default=5, ge=1)


@dataclass(frozen=True)
class ArrivalState:
    """The detector's view after one update; ``arrived`` latches until :meth:`reset`."""

    arrived: bool
    reason: str
    offset_m: float
    min_offset_m: float
    samples: int


class ArrivalDetector:
    """Feed it one offset per frame (or ``None`` when the target was not recognised)."""

    def __init__(self, config: ArrivalConfig | None = None) -> None:
        self.config = config if config is not None else ArrivalConfig()
        self.reset()

    def reset(self) -> None:
        self._min_offset_m = math.inf
        self._samples = 0
        self._missed = 0
        self._arrived = False
        self._reason = ""
        self._last_m = math.nan

    @property
    def arrived(self) -> bool:
        return self._arrived

    def update(self, offset_east_m: float | None, offset_north_m: float | None = None) -> ArrivalState:
        """One frame: the target's offset in metres, or ``None`` when it was not recognised."""
        if self._arrived:
            return self._state()
        if offset_east_m is None or offset_north_m is None:
            self._missed += 1
            if self._missed >= self.config.max_missed:
                self._min_offset_m = math.inf
                self._samples = 0
            return self._state()
        if not (math.isfinite(offset_east_m) and math.isfinite(offset_north_m)):
            raise VisionError(f"offset must be finite metres, got ({offset_east_m!r}, {offset_north_m!r})")
        self._missed = 0
        distance = math.hypot(offset_east_m, offset_north_m)
        self._last_m = distance
        self._samples += 1
        rule = self.config.rule
        if rule in ("radius", "either") and distance <= self.config.radius_m:
            self._arrived, self._reason = True, f"offset {distance:.2f} m <= radius {self.config.radius_m} m"
        elif (
            rule in ("minimum", "either")
            and self._min_offset_m <= self.config.capture_m
            and distance >= self._min_offset_m + self.config.rise_m
        ):
            self._arrived, self._reason = (
                True,
                (f"passed the minimum offset {self._min_offset_m:.2f} m (now {distance:.2f} m)"),
            )
        self._min_offset_m = min(self._min_offset_m, distance)
        return self._state()

    def _state(self) -> ArrivalState:
        return ArrivalState(self._arrived, self._reason, self._last_m, self._min_offset_m, self._samples)


__all__ = ["ArrivalConfig", "ArrivalDetector", "ArrivalState"]
