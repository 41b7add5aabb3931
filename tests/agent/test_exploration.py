"""Untried actions first: every (landmark, action) pair is taken during training (issue 23)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from uasnav.agent.grid_env import GridEnv, GridEnvConfig
from uasnav.agent.landmark_images import synthetic_landmarks
from uasnav.agent.replay import RelabelSpec
from uasnav.agent.training import EpsilonSchedule, TrainingConfig, train
from uasnav.world.grid import LandmarkGrid

GRID = LandmarkGrid(rows=5, cols=5)
SIZE = (32, 24)
IMAGES = synthetic_landmarks(GRID, size_px=SIZE, seed=1)


def test_untried_first_replaces_only_where_the_landmark_has_an_untried_action() -> None:
    from uasnav.agent.exploration import untried_first

    tried = np.ones((4, 4), dtype=bool)
    tried[1, 2] = False  # landmark 1: only action 2 untried
    tried[3, [0, 3]] = False  # landmark 3: actions 0 and 3 untried
    greedy = np.array([1, 1, 1, 1, 1], dtype=np.int64)
    cells = np.array([0, 1, 2, 3, 3], dtype=np.int64)
    rng = np.random.default_rng(0)
    out = untried_first(greedy, cells, tried, rng)
    assert out[0] == 1 and out[2] == 1  # nothing left to try there: the action is kept
    assert out[1] == 2
    assert set(out[3:].tolist()) <= {0, 3}
    assert greedy.tolist() == [1, 1, 1, 1, 1]  # the input is not changed
    # Seeded: the same generator state gives the same choices; draws only where something is untried.
    assert untried_first(greedy, cells, tried, np.random.default_rng(0)).tolist() == out.tolist()
    untouched = np.random.default_rng(5)
    untried_first(greedy, np.array([0, 2]), tried, untouched)
    assert untouched.random() == np.random.default_rng(5).random()


def test_untried_first_draws_every_untried_action() -> None:
    from uasnav.agent.exploration import untried_first

    tried = np.zeros((1, 8), dtype=bool)
    rng = np.random.default_rng(1)
    seen = {int(untried_first(np.array([0]), np.array([0]), tried, rng)[0]) for _ in range(200)}
    assert seen == set(range(8))


#: The paper's fixed-goal task, and the goal-conditioned 8-action task (every landmark a goal).
TASKS = {
    "fixed goal r0c4": GridEnvConfig(goal="r0c4", observation_size_px=SIZE, max_episode_steps=40),
    "goal-conditioned, 8 actions": GridEnvConfig(
        goal=None, goal_conditioned=True, actions=8, observation_size_px=SIZE, max_episode_steps=40
    ),
}


def _short_training(task: str, **changes: Any) -> TrainingConfig:
    # Short on purpose: coverage is what is tested, not convergence.
    base = TrainingConfig(
        episodes=60,
        num_envs=4,
        learning_starts=64,
        batch_size=64,
        updates_per_step=2,
        target_update_interval=25,
        epsilon=EpsilonSchedule(decay_episodes=20),
        eval_interval_episodes=20,
        torch_threads=1,
        relabel=RelabelSpec(reached_fraction=0.2, random_fraction=0.3),
        env=TASKS[task],
    )
    return base.replaced(**changes)


def _leavable(task: str) -> np.ndarray:
    leavable = np.ones(GRID.size, dtype=bool)
    goal = TASKS[task].goal
    if goal is not None:
        leavable[GRID.landmark(goal).index] = False  # an episode ends there
    return leavable


def _record_actions(monkeypatch: pytest.MonkeyPatch) -> np.ndarray:
    """Mark every (landmark, action) a training env takes, seen from the env's own step()."""
    taken = np.zeros((GRID.size, 8), dtype=bool)
    step = GridEnv.step

    def recording_step(self: GridEnv, action: Any) -> Any:
        taken[self.landmark_index, int(action)] = True
        return step(self, action)

    monkeypatch.setattr(GridEnv, "step", recording_step)
    return taken


@pytest.mark.parametrize(
    ("task", "seed"), [("fixed goal r0c4", 0), ("fixed goal r0c4", 2), ("goal-conditioned, 8 actions", 0)]
)
def test_training_takes_every_action_at_every_landmark(
    monkeypatch: pytest.MonkeyPatch, task: str, seed: int
) -> None:
    """The cause of issue 23. An action never taken at a landmark has no transition in the
    replay. The network then copies its Q-value from look-alike tiles, such as r1c0's N at
    r0c0, where N is a wall. With epsilon-greedy alone, this short fixed-goal run left 2-10
    pairs untried in 6 of seeds 0-7 (seed 0: r1c1 W, r2c1 N, r2c4 S; seed 2: 7 pairs). The
    goal-conditioned 8-action run left 4, 7 and 9 in seeds 0-2 (measured)."""
    taken = _record_actions(monkeypatch)
    actions = TASKS[task].actions
    result = train(GRID, IMAGES, _short_training(task, seed=seed))
    leavable = _leavable(task)
    untried = [
        f"{GRID.landmark(cell).id}:{direction.name}"
        for cell in range(GRID.size)
        for action, direction in enumerate(TASKS[task].directions)
        if leavable[cell] and not taken[cell, action]
    ]
    assert untried == []
    assert not taken[:, actions:].any()
    # The run's own count agrees (result.json and `uasnav train` report it).
    assert getattr(result, "untried_actions", None) == 0
    assert result.summary().get("untried_actions") == 0


def test_without_untried_first_training_leaves_pairs_untried(monkeypatch: pytest.MonkeyPatch) -> None:
    # The same short run with plain epsilon-greedy: the gap the fix closes (and the counter sees it).
    taken = _record_actions(monkeypatch)[:, :4]
    result = train(GRID, IMAGES, _short_training("fixed goal r0c4", untried_first=False))
    leavable = _leavable("fixed goal r0c4")
    assert result.untried_actions == int((~taken[leavable]).sum()) > 0
    assert result.tried is not None and np.array_equal(result.tried, taken)
