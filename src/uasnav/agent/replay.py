"""Experience replay over landmark indices (with hindsight goal relabelling for goal-conditioned use).

A transition is stored as landmark indices, not pixels: the observation of landmark ``i`` is
the reference tile ``images[i]`` (a pure function of ``i``), so the trainer looks the images up
(and can perturb them afresh) when it learns. 100 000 transitions take ~5 MB instead of ~1 GB.

Hindsight relabelling (Andrychowicz et al. 2017, "HER"): the grid's dynamics do not depend on
the goal, so a transition collected while heading for goal ``g`` is equally a transition for
any other goal ``g'``; the reward and termination are recomputed for ``g'``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from pydantic import Field

from uasnav.agent.grid_env import RewardSpec, rewards_batch
from uasnav.config import FrozenModel
from uasnav.errors import ConfigError


class ReplayBatch(NamedTuple):
    """A sampled batch; every field is ``[B]``."""

    cell: npt.NDArray[np.int64]
    goal: npt.NDArray[np.int64]
    action: npt.NDArray[np.int64]
    reward: npt.NDArray[np.float32]
    next_cell: npt.NDArray[np.int64]
    terminated: npt.NDArray[np.bool_]


class RelabelSpec(FrozenModel):
    """Fractions of a batch whose goal is replaced: by the reached cell, or by a random cell."""

    reached_fraction: float = Field(default=0.0, ge=0.0, le=1.0)
    random_fraction: float = Field(default=0.0, ge=0.0, le=1.0)


class ReplayBuffer:
    """Ring buffer of transitions ``(cell, goal, action, next_cell, collided)``."""

    def __init__(self, capacity: int, num_cells: int) -> None:
        if capacity < 1:
            raise ConfigError(f"replay capacity must be at least 1, got {capacity}")
        self.capacity = capacity
        self.num_cells = num_cells
        self._cell = np.zeros(capacity, dtype=np.int64)
        self._goal = np.zeros(capacity, dtype=np.int64)
        self._action = np.zeros(capacity, dtype=np.int64)
        self._next_cell = np.zeros(capacity, dtype=np.int64)
        self._collided = np.zeros(capacity, dtype=bool)
        self._size = 0
        self._head = 0

    def __len__(self) -> int:
        return self._size

    def add(
        self,
        cell: npt.NDArray[np.int64],
        goal: npt.NDArray[np.int64],
        action: npt.NDArray[np.int64],
        next_cell: npt.NDArray[np.int64],
        collided: npt.NDArray[np.bool_],
    ) -> None:
        """Add ``[B]`` transitions (one per env)."""
        count = len(cell)
        slots = (self._head + np.arange(count)) % self.capacity
        self._cell[slots] = cell
        self._goal[slots] = goal
        self._action[slots] = action
        self._next_cell[slots] = next_cell
        self._collided[slots] = collided
        self._head = int((self._head + count) % self.capacity)
        self._size = min(self._size + count, self.capacity)

    def sample(
        self,
        batch_size: int,
        rng: np.random.Generator,
        rewards: RewardSpec,
        relabel: RelabelSpec | None = None,
    ) -> ReplayBatch:
        """Uniform batch; rewards and termination computed from (next_cell, goal) after relabelling."""
        if self._size == 0:
            raise ConfigError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self._size, size=batch_size)
        cell = self._cell[idx]
        goal = self._goal[idx].copy()
        next_cell = self._next_cell[idx]
        if relabel is not None and (relabel.reached_fraction or relabel.random_fraction):
            u = rng.random(batch_size)
            to_reached = u < relabel.reached_fraction
            to_random = (~to_reached) & (u < relabel.reached_fraction + relabel.random_fraction)
            goal[to_reached] = next_cell[to_reached]
            goal[to_random] = rng.integers(0, self.num_cells, size=int(to_random.sum()))
            # An episode never continues from its goal: such pairs would teach nothing real.
            starts_at_goal = goal == cell
            goal[starts_at_goal] = self._goal[idx][starts_at_goal]
        reached = next_cell == goal
        reward = rewards_batch(rewards, reached, self._collided[idx])
        return ReplayBatch(cell, goal, self._action[idx], reward, next_cell, reached)


__all__ = ["RelabelSpec", "ReplayBatch", "ReplayBuffer"]
