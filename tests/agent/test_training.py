"""Real (short) DQN training runs on a 3 x 3 grid, evaluated through the Gymnasium env."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch

from uasnav.agent.dcqn_policy import DcqnPolicy
from uasnav.agent.evaluation import all_pairs, evaluate_policy
from uasnav.agent.grid_env import GridEnv, GridEnvConfig
from uasnav.agent.landmark_images import synthetic_landmarks
from uasnav.agent.replay import RelabelSpec, ReplayBuffer
from uasnav.agent.training import EpsilonSchedule, TrainingConfig, train
from uasnav.errors import ConfigError
from uasnav.world.grid import LandmarkGrid

GRID = LandmarkGrid(rows=3, cols=3)
SIZE = (32, 24)
IMAGES = synthetic_landmarks(GRID, size_px=SIZE, seed=1)


def _config(**changes: object) -> TrainingConfig:
    base = TrainingConfig(
        episodes=120,
        num_envs=4,
        learning_starts=64,
        batch_size=64,
        target_update_interval=25,
        epsilon=EpsilonSchedule(decay_episodes=60),
        eval_interval_episodes=10,
        torch_threads=1,
        env=GridEnvConfig(goal="r0c0", observation_size_px=SIZE, max_episode_steps=30),
    )
    return base.replaced(**changes)


def test_fixed_goal_training_reaches_the_goal_optimally_from_every_start() -> None:
    result = train(GRID, IMAGES, _config())
    env = GridEnv(GRID, IMAGES, result.config.env)
    policy = DcqnPolicy(result.net, IMAGES.images_rgb, env.directions, fixed_goal=0)
    report = evaluate_policy(policy, env, all_pairs(GRID, [0]))
    assert report.episodes == 8
    assert report.success_rate == 1.0
    assert report.is_optimal, report.summary()
    assert report.total_collisions == 0
    # The training-time (vectorised) evaluation agrees with the env episodes.
    assert result.final is not None and result.final.outcomes == report.outcomes
    assert result.converged_episode is not None and result.converged_episode <= 120
    # Episode rewards of the paper's terms: a successful episode earns 0.1 - 0.0001 * steps - collisions.
    last = result.episodes[-1]
    assert last.reward <= 0.1 - 0.0001 * last.steps + 1e-9


def test_goal_conditioned_training_with_hindsight_reaches_every_goal() -> None:
    env_cfg = GridEnvConfig(goal=None, goal_conditioned=True, observation_size_px=SIZE, max_episode_steps=30)
    cfg = _config(
        episodes=250,
        env=env_cfg,
        relabel=RelabelSpec(reached_fraction=0.2, random_fraction=0.3),
        epsilon=EpsilonSchedule(decay_episodes=120),
        eval_interval_episodes=50,
    )
    result = train(GRID, IMAGES, cfg)
    env = GridEnv(GRID, IMAGES, env_cfg)
    policy = DcqnPolicy(result.net, IMAGES.images_rgb, env.directions)
    report = evaluate_policy(policy, env, all_pairs(GRID))
    assert report.episodes == 72
    assert report.success_rate == 1.0, report.summary()
    assert report.mean_steps_over_optimal <= 1.02


def test_training_is_deterministic_for_a_seed() -> None:
    cfg = _config(episodes=8)
    a, b = train(GRID, IMAGES, cfg), train(GRID, IMAGES, cfg)
    assert [e.reward for e in a.episodes] == [e.reward for e in b.episodes]
    for pa, pb in zip(a.net.parameters(), b.net.parameters(), strict=True):
        torch.testing.assert_close(pa, pb, rtol=0, atol=0)
    c = train(GRID, IMAGES, cfg.replaced(seed=1))
    assert [e.reward for e in a.episodes] != [e.reward for e in c.episodes]


def test_replay_rewards_match_the_env_and_relabelling_recomputes_them() -> None:
    env = GridEnv(GRID, IMAGES, GridEnvConfig(goal="r1c1", observation_size_px=SIZE))
    replay = ReplayBuffer(1000, GRID.size)
    rng = np.random.default_rng(0)
    env_rewards: dict[tuple[int, int, int], float] = {}
    _, info = env.reset(seed=0)
    for _ in range(400):
        a = int(rng.integers(0, 4))
        cell = info["landmark_index"]
        _, reward, terminated, truncated, info = env.step(a)
        replay.add(
            np.array([cell]),
            np.array([4]),
            np.array([a]),
            np.array([info["landmark_index"]]),
            np.array([info["collided"]]),
        )
        env_rewards[(cell, a, 4)] = reward
        if terminated or truncated:
            _, info = env.reset()
    batch = replay.sample(256, rng, env.config.rewards)
    for k in range(256):
        assert batch.reward[k] == pytest.approx(env_rewards[(batch.cell[k], batch.action[k], batch.goal[k])])
        assert batch.terminated[k] == (batch.next_cell[k] == 4)
    relabelled = replay.sample(256, rng, env.config.rewards, RelabelSpec(reached_fraction=1.0))
    moved = relabelled.next_cell != relabelled.cell
    assert np.all(relabelled.goal[moved] == relabelled.next_cell[moved])
    assert np.all(relabelled.terminated[moved])
    assert np.allclose(relabelled.reward[moved], 0.1 - 0.0001)
    assert np.all(relabelled.goal != relabelled.cell)


def test_random_no_fly_training_is_refused() -> None:
    with pytest.raises(ConfigError, match="random_no_fly"):
        train(
            GRID, IMAGES, _config(env=GridEnvConfig(goal="r0c0", observation_size_px=SIZE, random_no_fly=1))
        )


def test_stop_when_optimal_returns_the_network_it_evaluated() -> None:
    result = train(GRID, IMAGES, _config(episodes=300, stop_when_optimal=True, eval_interval_episodes=5))
    assert result.converged_episode is not None and len(result.episodes) == result.converged_episode
    assert result.final is not None and result.final.is_optimal


def test_image_effects_perturb_the_tiles_each_update_learns_from(monkeypatch: pytest.MonkeyPatch) -> None:
    # GridEnvConfig.image_effects perturbs the env's observations and, at learning time, the tiles
    # of every batch (the replay holds indices, so without this the network learns on clean tiles).
    from uasnav.agent import training
    from uasnav.perturbation import ImageEffects

    calls = {"count": 0}
    make = training.image_effects_perturber

    def counting_perturber(effects: ImageEffects) -> Any:
        perturb = make(effects)

        def counted(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
            calls["count"] += 1
            return perturb(image, rng)

        return counted

    monkeypatch.setattr(training, "image_effects_perturber", counting_perturber)
    env = GridEnvConfig(
        goal="r0c0",
        observation_size_px=SIZE,
        max_episode_steps=30,
        image_effects=ImageEffects(noise_std=0.02),
    )
    result = train(GRID, IMAGES, _config(episodes=6, env=env))
    assert result.updates > 0
    # Each update perturbs the distinct tiles of its batch: at least one per update.
    assert calls["count"] >= result.updates
