"""Exploration during DQN training: the epsilon schedule, and untried actions first.

Epsilon-greedy alone leaves gaps. A landmark far from every greedy route (a corner away from
the goal) is visited in a handful of episodes, and an action there may never be taken. The
replay then holds no transition for it, and the network fills in that action's Q-value from
similar tiles. At r0c0 with the goal at r0c9, the nearest tile is r1c0's, where N is optimal.
So N can win at r0c0 too. It is a collision, and the vehicle stays. On the default world, the
paper preset for goal r0c9 left 1 (seed 0) and 3 (seed 1) pairs untried; goals r9c0 and r9c9 left
5 and 4, and 8 actions left 15 (measured; see docs/policy.md). Keeping r0c0's two wall moves out
of the replay made seed 1 loop from r0c0 to r4c0.

:func:`untried_first` closes the gap. Its bookkeeping is one bit per (landmark, action): has the
replay a transition for it? When the vehicle is over a landmark with an untried action, it takes
one of those, at random. Its visits to that landmark then teach a real target for every action.
A wall bump leaves the vehicle where it is, so every edge landmark's off-grid moves get tried on
its first visit. (This is optimism for untried actions, as in R-max.) The dynamics do not depend
on the goal, so one bit per (landmark, action) also serves the goal-conditioned task.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from pydantic import Field

from uasnav.config import FrozenModel


class EpsilonSchedule(FrozenModel):
    """Linear decay of the exploration rate over completed episodes."""

    start: float = Field(default=1.0, ge=0.0, le=1.0)
    end: float = Field(default=0.05, ge=0.0, le=1.0)
    decay_episodes: int = Field(default=100, ge=1)

    def value(self, episodes_done: int) -> float:
        fraction = min(1.0, episodes_done / self.decay_episodes)
        return self.start + (self.end - self.start) * fraction


def untried_first(
    actions: npt.NDArray[np.int64],
    cells: npt.NDArray[np.int64],
    tried: npt.NDArray[np.bool_],
    rng: np.random.Generator,
) -> npt.NDArray[np.int64]:
    """``actions [B]`` with each env's action replaced by an untried one where its cell has any.

    ``tried [N, A]`` marks the (landmark, action) pairs already taken; ``cells [B]`` are the
    envs' landmarks. An env whose landmark has untried actions takes one of them, drawn
    uniformly with ``rng``. The others keep their action. ``rng`` is drawn only for those envs,
    so a run stays deterministic for its seed. The caller marks the pairs it takes.
    """
    out = np.array(actions, dtype=np.int64, copy=True)
    for k, cell in enumerate(np.asarray(cells, dtype=np.int64)):
        untried = np.flatnonzero(~tried[cell])
        if untried.size:
            out[k] = untried[int(rng.integers(0, untried.size))]
    return out


__all__ = ["EpsilonSchedule", "untried_first"]
