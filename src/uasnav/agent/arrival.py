"""The one arrival rule: when the navigator counts the vehicle as over its target landmark.

While centring, every fix gives the vehicle's offset from the target's centre. Arrival needs

* the **mean** of the latest ``window`` offsets within ``radius_m`` (weak matches in snow or haze
  place the vehicle with metres of scatter: one noisy fix must neither fake nor deny arrival),
* a **settled** vehicle: the latest offset within 1.5 x the radius and the last command no
  faster than ``max_speed_m_s`` (the mean lags a vehicle that is still closing in: 5 m of
  overshoot at 3 m/s in SITL at 2x real time without it),
* both on ``frames`` consecutive fixes.

A centring that has not converged in time may still arrive, within twice the radius
(:meth:`ArrivalRule.update` with ``timed_out``). Pure bookkeeping: no clock, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ArrivalJudgement:
    """The rule's view after one fix."""

    arrived: bool
    #: distance of the mean of the latest fixes from the target's centre (m)
    mean_distance_m: float
    #: how many fixes the mean is over
    fixes: int


class ArrivalRule:
    """See the module docstring; one instance per navigator, :meth:`start` per centring."""

    def __init__(self, *, radius_m: float, frames: int, window: int, max_speed_m_s: float) -> None:
        self.radius_m = radius_m
        self.frames = frames
        self.window = window
        self.max_speed_m_s = max_speed_m_s
        self._offsets_m: list[tuple[float, float]] = []
        self._count = 0

    def start(self) -> None:
        """A new centring: forget the last landmark's fixes."""
        self._offsets_m = []
        self._count = 0

    def missed(self) -> None:
        """A frame without a fix: consecutive means consecutive."""
        self._count = 0

    def update(
        self, offset_east_m: float, offset_north_m: float, *, speed_m_s: float, timed_out: bool = False
    ) -> ArrivalJudgement:
        """One fix: the vehicle ``offset_*`` from the target's centre, flying at ``speed_m_s``."""
        self._offsets_m = [*self._offsets_m, (offset_east_m, offset_north_m)][-self.window :]
        mean_east = float(np.mean([o[0] for o in self._offsets_m]))
        mean_north = float(np.mean([o[1] for o in self._offsets_m]))
        distance_m = math.hypot(mean_east, mean_north)
        settled = (
            math.hypot(offset_east_m, offset_north_m) <= 1.5 * self.radius_m
            and speed_m_s <= self.max_speed_m_s
        )
        if distance_m <= self.radius_m and settled:
            self._count += 1
        else:
            self._count = 0
        arrived = self._count >= self.frames or (timed_out and distance_m <= 2.0 * self.radius_m)
        if arrived:
            self._count = 0
        return ArrivalJudgement(arrived, distance_m, len(self._offsets_m))


__all__ = ["ArrivalJudgement", "ArrivalRule"]
