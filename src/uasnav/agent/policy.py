"""The ``Policy`` protocol the navigator calls, and its implementations.

The navigator recognises the landmark the vehicle is over (an index into the world's grid) and
asks the policy which way to go next: ``policy.act(landmark_index, goal_index) -> Direction``.

* :class:`~uasnav.agent.dcqn_policy.DcqnPolicy` (its own module: it needs torch) — a trained DCQN.
* :class:`OraclePolicy` — the BFS shortest path (a baseline and a test double). This module
  imports no torch, so a mission flown by the oracle never loads it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from uasnav.agent.shortest_path import UNREACHABLE, blocked_mask, distance_field, transition_table
from uasnav.errors import ConfigError
from uasnav.world.grid import Direction, LandmarkGrid


@runtime_checkable
class Policy(Protocol):
    """Chooses the next move between landmarks."""

    @property
    def directions(self) -> tuple[Direction, ...]:
        """The action set, in action-index order (4: N, S, E, W; 8: then NE, NW, SE, SW)."""
        ...

    def act(self, landmark_index: int, goal_index: int) -> Direction:
        """The move to take from ``landmark_index`` towards ``goal_index``."""
        ...


def check_index(name: str, value: int, size: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not (0 <= int(value) < size):
        raise ConfigError(f"{name} {value!r} is not a landmark index in 0..{size - 1}")
    return int(value)


class OraclePolicy:
    """Shortest-path (BFS) policy; ties between optimal moves go to the lowest action index."""

    def __init__(
        self,
        grid: LandmarkGrid,
        directions: Sequence[Direction],
        blocked: Iterable[int | str] | npt.NDArray[np.bool_] | None = None,
    ) -> None:
        self.grid = grid
        self._directions = tuple(directions)
        self._blocked = blocked_mask(grid, blocked)
        self._next_cell, self._collided = transition_table(grid, self._directions, self._blocked)
        self._fields: dict[int, npt.NDArray[np.int64]] = {}

    @property
    def directions(self) -> tuple[Direction, ...]:
        return self._directions

    def act(self, landmark_index: int, goal_index: int) -> Direction:
        cell = check_index("landmark_index", landmark_index, self.grid.size)
        goal = check_index("goal_index", goal_index, self.grid.size)
        if goal not in self._fields:
            self._fields[goal] = distance_field(self.grid, goal, self._directions, self._blocked)
        steps = self._fields[goal]
        if steps[cell] in (UNREACHABLE, 0):
            raise ConfigError(f"no move from landmark {cell} to goal {goal}: already there or unreachable")
        for a in range(len(self._directions)):
            if not self._collided[cell, a] and steps[self._next_cell[cell, a]] == steps[cell] - 1:
                return self._directions[a]
        raise ConfigError(f"no optimal move from {cell} to {goal}")  # unreachable for a consistent field


__all__ = ["OraclePolicy", "Policy", "check_index"]
