"""Evaluation of a policy against the shortest-path oracle, and the policy-arrows plot.

Two ways to run the same episodes:

* :func:`evaluate_policy` steps the real :class:`~uasnav.agent.grid_env.GridEnv` with a
  :class:`~uasnav.agent.policy.Policy` (the reference; what ``uasnav eval`` reports).
* :func:`rollout_actions_table` rolls greedy action tables ``[N]`` / ``[G, N]`` through the
  grid's transition table, vectorised (used during training to detect convergence; tested to
  agree with the env).

Every episode is compared with the BFS optimum (steps) and the Dijkstra optimum (metres).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from uasnav.agent.grid_env import GridEnv
from uasnav.agent.landmark_images import LandmarkImages
from uasnav.agent.policy import Policy
from uasnav.agent.shortest_path import UNREACHABLE, distance_field, metres_field, transition_table
from uasnav.errors import ConfigError
from uasnav.world.grid import Direction, LandmarkGrid


@dataclass(frozen=True)
class EpisodeOutcome:
    """One evaluation episode."""

    start: int
    goal: int
    steps: int
    optimal_steps: int
    success: bool
    collisions: int
    path_length_m: float
    optimal_path_length_m: float

    @property
    def steps_over_optimal(self) -> float:
        return self.steps / self.optimal_steps if self.optimal_steps > 0 else math.nan


@dataclass(frozen=True)
class EvaluationReport:
    """Aggregates over episodes. Ratios (steps / optimal) are over successful episodes."""

    outcomes: tuple[EpisodeOutcome, ...]

    @property
    def episodes(self) -> int:
        return len(self.outcomes)

    @property
    def success_rate(self) -> float:
        return float(np.mean([o.success for o in self.outcomes])) if self.outcomes else math.nan

    def _mean(self, values: Iterable[float]) -> float:
        array = np.asarray(list(values), dtype=float)
        return float(array.mean()) if array.size else math.nan

    @property
    def mean_steps(self) -> float:
        return self._mean(o.steps for o in self.outcomes if o.success)

    @property
    def mean_optimal_steps(self) -> float:
        return self._mean(o.optimal_steps for o in self.outcomes)

    @property
    def mean_steps_over_optimal(self) -> float:
        return self._mean(o.steps_over_optimal for o in self.outcomes if o.success)

    @property
    def max_steps_over_optimal(self) -> float:
        ratios = [o.steps_over_optimal for o in self.outcomes if o.success]
        return float(max(ratios)) if ratios else math.nan

    @property
    def total_collisions(self) -> int:
        return int(sum(o.collisions for o in self.outcomes))

    @property
    def mean_path_length_m(self) -> float:
        return self._mean(o.path_length_m for o in self.outcomes if o.success)

    @property
    def mean_optimal_path_length_m(self) -> float:
        return self._mean(o.optimal_path_length_m for o in self.outcomes)

    @property
    def is_optimal(self) -> bool:
        """Every episode reached the goal in the BFS-optimal number of steps."""
        return bool(self.outcomes) and all(o.success and o.steps == o.optimal_steps for o in self.outcomes)

    def summary(self) -> dict[str, float | int]:
        return {
            "episodes": self.episodes,
            "success_rate": self.success_rate,
            "mean_steps": self.mean_steps,
            "mean_optimal_steps": self.mean_optimal_steps,
            "mean_steps_over_optimal": self.mean_steps_over_optimal,
            "max_steps_over_optimal": self.max_steps_over_optimal,
            "collisions": self.total_collisions,
            "mean_path_length_m": self.mean_path_length_m,
            "mean_optimal_path_length_m": self.mean_optimal_path_length_m,
        }

    def per_start(self) -> dict[int, dict[str, float]]:
        """Per start landmark: episodes, success rate, mean steps / optimal, collisions."""
        table: dict[int, dict[str, float]] = {}
        for start in sorted({o.start for o in self.outcomes}):
            sub = EvaluationReport(tuple(o for o in self.outcomes if o.start == start))
            table[start] = {
                "episodes": sub.episodes,
                "success_rate": sub.success_rate,
                "mean_steps_over_optimal": sub.mean_steps_over_optimal,
                "collisions": sub.total_collisions,
            }
        return table

    def write_json(self, path: Path, extra: dict[str, Any] | None = None) -> Path:
        data = {
            "schema": "uasnav.agent.evaluation/1",
            "summary": self.summary(),
            **(extra or {}),
            "per_start": {str(k): v for k, v in self.per_start().items()},
            "episodes": [asdict(o) for o in self.outcomes],
        }
        path.write_text(json.dumps(data, indent=2, allow_nan=True), encoding="utf-8")
        return path


class _Optima:
    """Cached BFS steps and Dijkstra metres per goal."""

    def __init__(
        self, grid: LandmarkGrid, directions: Sequence[Direction], blocked: npt.NDArray[np.bool_]
    ) -> None:
        self.grid, self.directions, self.blocked = grid, tuple(directions), blocked
        self._steps: dict[int, npt.NDArray[np.int64]] = {}
        self._metres: dict[int, npt.NDArray[np.float64]] = {}

    def steps(self, goal: int) -> npt.NDArray[np.int64]:
        if goal not in self._steps:
            self._steps[goal] = distance_field(self.grid, goal, self.directions, self.blocked)
        return self._steps[goal]

    def metres(self, goal: int) -> npt.NDArray[np.float64]:
        if goal not in self._metres:
            self._metres[goal] = metres_field(self.grid, goal, self.directions, self.blocked)
        return self._metres[goal]


def all_pairs(
    grid: LandmarkGrid, goals: Sequence[int] | None = None, blocked: npt.NDArray[np.bool_] | None = None
) -> list[tuple[int, int]]:
    """Every (start, goal) with start != goal and neither blocked; ``goals`` defaults to all."""
    mask = np.zeros(grid.size, dtype=bool) if blocked is None else blocked
    goal_list = range(grid.size) if goals is None else goals
    return [(s, g) for g in goal_list if not mask[g] for s in range(grid.size) if s != g and not mask[s]]


def evaluate_policy(
    policy: Policy,
    env: GridEnv,
    pairs: Sequence[tuple[int, int]] | None = None,
    *,
    episodes: int | None = None,
    seed: int = 0,
) -> EvaluationReport:
    """Run greedy episodes of ``policy`` in ``env`` and compare each with the optimum.

    ``pairs`` of (start, goal) are run in order; otherwise ``episodes`` episodes with the env's own
    start/goal sampling (seeded with ``seed``), like the paper's 100 evaluation episodes. The
    env's current no-fly cells are the obstacles of every episode.
    """
    if tuple(policy.directions) != tuple(env.directions):
        raise ConfigError(f"policy acts in {len(policy.directions)} directions, env in {len(env.directions)}")
    if pairs is None and episodes is None:
        raise ConfigError("give the (start, goal) pairs or a number of episodes")
    optima: _Optima | None = None
    outcomes: list[EpisodeOutcome] = []
    jobs: list[dict[str, Any] | None] = (
        [{"start": s, "goal": g} for s, g in pairs] if pairs is not None else [None] * int(episodes or 0)
    )
    for k, options in enumerate(jobs):
        _, info = env.reset(seed=seed if k == 0 else None, options=options)
        if optima is None or not np.array_equal(optima.blocked, env.no_fly_mask):
            optima = _Optima(env.grid, env.directions, env.no_fly_mask)
        start, goal = info["landmark_index"], info["goal_index"]
        collisions, length_m, done, success = 0, 0.0, False, False
        while not done:
            direction = policy.act(info["landmark_index"], info["goal_index"])
            _, _, terminated, truncated, info = env.step(env.directions.index(direction))
            collisions += int(info["collided"])
            if not info["collided"]:
                length_m += env.grid.step_length_m(direction)
            done, success = terminated or truncated, terminated
        outcomes.append(
            EpisodeOutcome(
                start=start,
                goal=goal,
                steps=int(info["steps"]),
                optimal_steps=int(optima.steps(goal)[start]),
                success=bool(success),
                collisions=collisions,
                path_length_m=length_m,
                optimal_path_length_m=float(optima.metres(goal)[start]),
            )
        )
    return EvaluationReport(tuple(outcomes))


def rollout_actions_table(
    grid: LandmarkGrid,
    directions: Sequence[Direction],
    actions: npt.NDArray[np.int64],
    pairs: Sequence[tuple[int, int]],
    *,
    blocked: npt.NDArray[np.bool_] | None = None,
    max_steps: int = 100,
) -> EvaluationReport:
    """Vectorised greedy rollouts of an action table (``[N]`` fixed goal or ``[G, N]``)."""
    mask = np.zeros(grid.size, dtype=bool) if blocked is None else blocked
    next_cell, collided = transition_table(grid, directions, mask)
    lengths_m = np.array([grid.step_length_m(d) for d in directions])
    starts = np.array([s for s, _ in pairs], dtype=np.int64)
    goals = np.array([g for _, g in pairs], dtype=np.int64)
    cell = starts.copy()
    steps = np.zeros(len(pairs), dtype=np.int64)
    collisions = np.zeros(len(pairs), dtype=np.int64)
    metres = np.zeros(len(pairs))
    active = cell != goals
    for _ in range(max_steps):
        if not active.any():
            break
        a = actions[cell] if actions.ndim == 1 else actions[goals, cell]
        hit = collided[cell, a]
        moved_m = np.where(hit, 0.0, lengths_m[a])
        steps += active
        collisions += active & hit
        metres += np.where(active, moved_m, 0.0)
        cell = np.where(active, next_cell[cell, a], cell)
        active &= cell != goals
    optima = _Optima(grid, directions, mask)
    outcomes = tuple(
        EpisodeOutcome(
            start=int(s),
            goal=int(g),
            steps=int(steps[k]),
            optimal_steps=int(optima.steps(int(g))[s]),
            success=bool(cell[k] == g),
            collisions=int(collisions[k]),
            path_length_m=float(metres[k]),
            optimal_path_length_m=float(optima.metres(int(g))[s]),
        )
        for k, (s, g) in enumerate(zip(starts, goals, strict=True))
        if optima.steps(int(g))[s] != UNREACHABLE
    )
    return EvaluationReport(outcomes)


def plot_policy_arrows(
    path: Path,
    grid: LandmarkGrid,
    directions: Sequence[Direction],
    actions: npt.NDArray[np.int64],
    goal: int,
    *,
    images: LandmarkImages | None = None,
    blocked: npt.NDArray[np.bool_] | None = None,
    optimal: npt.NDArray[np.bool_] | None = None,
    title: str = "",
) -> Path:
    """PNG of the greedy policy ``actions [N]`` as arrows at the landmarks, over the mosaic.

    Arrows are green where the action lies on a shortest path (``optimal [N, A]``), red otherwise.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(8, 6.5))
    half_w = grid.extent_m[0] / 2.0
    half_h = grid.extent_m[1] / 2.0
    if (
        images is not None
        and images.mosaic_rgb is not None
        and images.mosaic_gsd_m
        and images.mosaic_origin_enu_m
    ):
        east0, north0 = images.mosaic_origin_enu_m
        height_px, width_px = images.mosaic_rgb.shape[:2]
        extent = (
            east0,
            east0 + width_px * images.mosaic_gsd_m,
            north0 - height_px * images.mosaic_gsd_m,
            north0,
        )
        axes.imshow(images.mosaic_rgb, extent=extent, origin="upper")
    mask = np.zeros(grid.size, dtype=bool) if blocked is None else blocked
    for landmark in grid.landmarks:
        x, y = landmark.center_east_m, landmark.center_north_m
        if mask[landmark.index]:
            axes.add_patch(
                matplotlib.patches.Rectangle(
                    (x - grid.spacing_east_m / 2, y - grid.spacing_north_m / 2),
                    grid.spacing_east_m,
                    grid.spacing_north_m,
                    color="black",
                    alpha=0.6,
                )
            )
            continue
        if landmark.index == goal:
            axes.plot(x, y, marker="*", color="gold", markersize=18, markeredgecolor="black")
            continue
        a = int(actions[landmark.index])
        direction = directions[a]
        dx = direction.d_col * grid.spacing_east_m * 0.35
        dy = -direction.d_row * grid.spacing_north_m * 0.35
        good = optimal is None or bool(optimal[landmark.index, a])
        axes.arrow(
            x - dx / 2,
            y - dy / 2,
            dx,
            dy,
            width=1.2,
            head_width=5,
            length_includes_head=True,
            color="lime" if good else "red",
            alpha=0.9,
        )
    axes.set_xlim(grid.center_east_m - half_w, grid.center_east_m + half_w)
    axes.set_ylim(grid.center_north_m - half_h, grid.center_north_m + half_h)
    axes.set_xlabel("east (m)")
    axes.set_ylabel("north (m)")
    axes.set_aspect("equal")
    axes.set_title(title or f"greedy policy to {grid.landmark(goal).id}")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


__all__ = [
    "EpisodeOutcome",
    "EvaluationReport",
    "all_pairs",
    "evaluate_policy",
    "plot_policy_arrows",
    "rollout_actions_table",
]
