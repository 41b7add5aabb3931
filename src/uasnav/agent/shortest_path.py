"""Shortest-path oracle over the landmark grid with no-fly cells (the evaluation reference).

Two metrics:

* ``steps``: the number of moves (what the paper's per-step reward minimises). Computed by BFS;
  among paths with the fewest steps the oracle reports the one shortest in metres, because with
  8 actions several minimum-step paths can differ in length (E, E = 80 m; NE, SE = 100 m).
* ``metres``: the flown distance (Dijkstra with the grid's step lengths: 40 m east-west, 30 m
  north-south, 50 m diagonal on the default grid).

Cells are landmark indices (``row * cols + col``); ``blocked`` is a boolean mask ``[N]``.
"""

from __future__ import annotations

import heapq
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from uasnav.errors import ConfigError
from uasnav.world.grid import CARDINAL_DIRECTIONS, Direction, LandmarkGrid

Metric = Literal["steps", "metres"]
#: Steps to a goal from a cell that cannot reach it.
UNREACHABLE = -1


@dataclass(frozen=True)
class ShortestPath:
    """One optimal path: ``cells`` from start to goal inclusive, ``directions`` between them."""

    cells: tuple[int, ...]
    directions: tuple[Direction, ...]
    length_m: float

    @property
    def steps(self) -> int:
        return len(self.directions)


def blocked_mask(
    grid: LandmarkGrid, blocked: Iterable[int | str] | npt.NDArray[np.bool_] | None
) -> npt.NDArray[np.bool_]:
    """Boolean mask ``[N]`` from landmark indices / ids (or an existing mask, validated)."""
    if blocked is None:
        return np.zeros(grid.size, dtype=bool)
    if isinstance(blocked, np.ndarray) and blocked.dtype == np.bool_:
        if blocked.shape != (grid.size,):
            raise ConfigError(
                f"blocked mask has shape {blocked.shape}, expected ({grid.size},) for this grid"
            )
        return blocked.copy()
    mask = np.zeros(grid.size, dtype=bool)
    for key in blocked:
        key_value = int(key) if isinstance(key, np.integer) else key
        mask[grid.landmark(key_value).index] = True
    return mask


def transition_table(
    grid: LandmarkGrid,
    directions: Sequence[Direction] = CARDINAL_DIRECTIONS,
    blocked: npt.NDArray[np.bool_] | None = None,
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    """The grid's deterministic dynamics as tables.

    Returns ``(next_cell [N, A], collided [N, A])``: a move that would leave the grid or enter a
    blocked cell is a collision and leaves the agent where it is (``next_cell == cell``).
    """
    mask = np.zeros(grid.size, dtype=bool) if blocked is None else blocked
    next_cell = np.empty((grid.size, len(directions)), dtype=np.int64)
    collided = np.zeros((grid.size, len(directions)), dtype=bool)
    for index in range(grid.size):
        row, col = divmod(index, grid.cols)
        for a, direction in enumerate(directions):
            r, c = row + direction.d_row, col + direction.d_col
            if grid.contains(r, c) and not mask[r * grid.cols + c]:
                next_cell[index, a] = r * grid.cols + c
            else:
                next_cell[index, a] = index
                collided[index, a] = True
    return next_cell, collided


def distance_field(
    grid: LandmarkGrid,
    goal: int,
    directions: Sequence[Direction] = CARDINAL_DIRECTIONS,
    blocked: npt.NDArray[np.bool_] | None = None,
) -> npt.NDArray[np.int64]:
    """BFS steps from every cell to ``goal``: ``[N]`` int, :data:`UNREACHABLE` where no path exists.

    Moves are reversible on this grid (a blocked cell blocks entry from every side), so BFS from
    the goal over reversed moves equals BFS towards it.
    """
    next_cell, collided = transition_table(grid, directions, blocked)
    steps = np.full(grid.size, UNREACHABLE, dtype=np.int64)
    mask = np.zeros(grid.size, dtype=bool) if blocked is None else blocked
    if mask[goal]:
        return steps
    steps[goal] = 0
    queue = deque([goal])
    while queue:
        cell = queue.popleft()
        # Reverse neighbours of `cell` are its forward neighbours (symmetric move set).
        for a in range(next_cell.shape[1]):
            if collided[cell, a]:
                continue
            other = int(next_cell[cell, a])
            if steps[other] == UNREACHABLE:
                steps[other] = steps[cell] + 1
                queue.append(other)
    return steps


def metres_field(
    grid: LandmarkGrid,
    goal: int,
    directions: Sequence[Direction] = CARDINAL_DIRECTIONS,
    blocked: npt.NDArray[np.bool_] | None = None,
) -> npt.NDArray[np.float64]:
    """Dijkstra: shortest flown distance in metres from every cell to ``goal``, ``[N]`` (inf: none)."""
    next_cell, collided = transition_table(grid, directions, blocked)
    lengths_m = [grid.step_length_m(d) for d in directions]
    metres = np.full(grid.size, np.inf)
    mask = np.zeros(grid.size, dtype=bool) if blocked is None else blocked
    if mask[goal]:
        return metres
    metres[goal] = 0.0
    heap: list[tuple[float, int]] = [(0.0, goal)]
    while heap:
        dist, cell = heapq.heappop(heap)
        if dist > metres[cell]:
            continue
        for a in range(next_cell.shape[1]):
            if collided[cell, a]:
                continue
            other = int(next_cell[cell, a])
            candidate = dist + lengths_m[a]
            if candidate < metres[other]:
                metres[other] = candidate
                heapq.heappush(heap, (candidate, other))
    return metres


def all_pairs_steps(
    grid: LandmarkGrid,
    directions: Sequence[Direction] = CARDINAL_DIRECTIONS,
    blocked: npt.NDArray[np.bool_] | None = None,
) -> npt.NDArray[np.int64]:
    """``[N_goal, N_start]`` BFS steps (row g is :func:`distance_field` of goal g)."""
    return np.stack([distance_field(grid, g, directions, blocked) for g in range(grid.size)])


def optimal_actions(
    grid: LandmarkGrid,
    goal: int,
    directions: Sequence[Direction] = CARDINAL_DIRECTIONS,
    blocked: npt.NDArray[np.bool_] | None = None,
) -> npt.NDArray[np.bool_]:
    """``[N, A]`` mask of the actions that lie on some minimum-step path to ``goal``."""
    steps = distance_field(grid, goal, directions, blocked)
    next_cell, collided = transition_table(grid, directions, blocked)
    here = steps[:, None]
    there = steps[next_cell]
    return (~collided) & (here > 0) & (there == here - 1)


def shortest_path(
    grid: LandmarkGrid,
    start: int | str,
    goal: int | str,
    *,
    directions: Sequence[Direction] = CARDINAL_DIRECTIONS,
    blocked: Iterable[int | str] | npt.NDArray[np.bool_] | None = None,
    metric: Metric = "steps",
) -> ShortestPath | None:
    """An optimal path from ``start`` to ``goal``, or None when the goal cannot be reached.

    ``metric="steps"`` minimises (steps, metres) lexicographically; ``"metres"`` minimises metres.
    """
    if metric not in ("steps", "metres"):
        raise ConfigError(f"metric must be 'steps' or 'metres', got {metric!r}")
    start_index = grid.landmark(start).index
    goal_index = grid.landmark(goal).index
    mask = blocked_mask(grid, blocked)
    if mask[start_index] or mask[goal_index]:
        return None
    next_cell, collided = transition_table(grid, directions, mask)
    lengths_m = [grid.step_length_m(d) for d in directions]
    best: dict[int, tuple[float, float]] = {start_index: (0.0, 0.0)}
    parent: dict[int, tuple[int, int]] = {}
    heap: list[tuple[float, float, int]] = [(0.0, 0.0, start_index)]
    while heap:
        primary, secondary, cell = heapq.heappop(heap)
        if (primary, secondary) > best[cell]:
            continue
        if cell == goal_index:
            break
        for a in range(len(directions)):
            if collided[cell, a]:
                continue
            other = int(next_cell[cell, a])
            if metric == "steps":
                cost = (primary + 1.0, secondary + lengths_m[a])
            else:
                cost = (primary + lengths_m[a], secondary + 1.0)
            if other not in best or cost < best[other]:
                best[other] = cost
                parent[other] = (cell, a)
                heapq.heappush(heap, (cost[0], cost[1], other))
    if goal_index not in best:
        return None
    cells = [goal_index]
    actions: list[Direction] = []
    while cells[-1] != start_index:
        previous, a = parent[cells[-1]]
        actions.append(directions[a])
        cells.append(previous)
    cells.reverse()
    actions.reverse()
    length_m = float(sum(grid.step_length_m(d) for d in actions))
    return ShortestPath(cells=tuple(cells), directions=tuple(actions), length_m=length_m)


def path_length_m(grid: LandmarkGrid, directions: Iterable[Direction]) -> float:
    """Metres flown along a sequence of moves (collisions excluded by the caller)."""
    return float(sum(grid.step_length_m(d) for d in directions))


__all__ = [
    "UNREACHABLE",
    "Metric",
    "ShortestPath",
    "all_pairs_steps",
    "blocked_mask",
    "distance_field",
    "metres_field",
    "optimal_actions",
    "path_length_m",
    "shortest_path",
    "transition_table",
]
