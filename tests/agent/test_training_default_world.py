"""The default training on the default world: optimal from every start (issue 23).

Slow (minutes): the paper's 200 episodes and the goal-conditioned preset's 3000. The default
suite keeps the fast path: tests/agent/test_exploration.py (the cause itself: every
(landmark, action) pair taken) and the small-grid runs of tests/agent/test_training.py.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from uasnav.agent.dcqn_policy import DcqnPolicy
from uasnav.agent.evaluation import all_pairs, evaluate_policy
from uasnav.agent.grid_env import GridEnv
from uasnav.agent.landmark_images import from_world
from uasnav.agent.training import PRESETS, train

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def default_world(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """`uasnav world build --conditions reference`: the default residential block (about 10 s)."""
    from uasnav.world import build_world, load_preset, load_world

    spec = load_preset("residential-block").replaced(conditions=["reference"])
    return load_world(build_world(spec, tmp_path_factory.mktemp("default-world")))


def _failures(report: Any, grid: Any) -> list[str]:
    return [
        f"{grid.landmark(o.start).id}->{grid.landmark(o.goal).id}: "
        + (f"{o.steps}/{o.optimal_steps} steps" if o.success else f"no arrival, {o.collisions} collisions")
        for o in report.outcomes
        if not (o.success and o.steps == o.optimal_steps)
    ]


@pytest.mark.parametrize("goal", ["r0c9", "r0c0"])  # the paper mission's goal; the preset's default
def test_default_training_reaches_the_goal_optimally_from_every_start(default_world: Any, goal: str) -> None:
    """`uasnav train --world WORLD --goal r0c9` then `uasnav eval --all-starts`: 99/99 at 1.000."""
    grid = default_world.grid
    images = from_world(default_world)
    config = PRESETS["paper"].replaced(env=PRESETS["paper"].env.replaced(goal=goal))
    result = train(grid, images, config)
    env = GridEnv(grid, images, config.env)
    goal_index = grid.landmark(goal).index
    policy = DcqnPolicy(result.net, images.images_rgb, env.directions, fixed_goal=goal_index)
    report = evaluate_policy(policy, env, all_pairs(grid, [goal_index]))
    assert report.episodes == 99
    assert _failures(report, grid) == []
    assert report.total_collisions == 0
    assert result.untried_actions == 0


def test_goal_conditioned_8_action_policy_reaches_a_sample_of_goals_optimally(default_world: Any) -> None:
    """`uasnav train --world WORLD --goal-conditioned --actions 8`: every start, 12 goals (the four
    corners and 8 drawn with a fixed seed), optimal in steps."""
    grid = default_world.grid
    images = from_world(default_world)
    preset = PRESETS["goal-conditioned"]
    config = preset.replaced(env=preset.env.replaced(actions=8))
    result = train(grid, images, config)
    corners = [grid.landmark(name).index for name in ("r0c0", "r0c9", "r9c0", "r9c9")]
    others = np.setdiff1d(np.arange(grid.size), corners)
    drawn = np.random.default_rng(23).choice(others, size=8, replace=False)
    goals = sorted([*corners, *(int(g) for g in drawn)])
    env = GridEnv(grid, images, config.env)
    policy = DcqnPolicy(result.net, images.images_rgb, env.directions)
    report = evaluate_policy(policy, env, all_pairs(grid, goals))
    assert report.episodes == 12 * 99
    assert _failures(report, grid) == []
    assert result.untried_actions == 0
