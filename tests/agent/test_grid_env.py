"""The UASNAV grid env: Gymnasium contract, the paper's rewards, collisions, determinism."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from uasnav.agent.grid_env import ENV_ID, GridEnv, GridEnvConfig, RewardSpec  # registers uasnav/Grid-v0
from uasnav.agent.landmark_images import synthetic_landmarks
from uasnav.errors import ConfigError
from uasnav.world.grid import Direction, LandmarkGrid

GRID = LandmarkGrid(rows=4, cols=5)
IMAGES = synthetic_landmarks(GRID, size_px=(32, 24), seed=3)


def make(**changes: object) -> GridEnv:
    return GridEnv(GRID, IMAGES, GridEnvConfig(observation_size_px=(32, 24), **changes))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"actions": 8},
        {"goal": None, "goal_conditioned": True},
        {"goal": None, "goal_conditioned": True, "actions": 8, "random_no_fly": 3},
        {"start": "r3c4", "no_fly": ("r1c1", "r2c2")},
    ],
)
def test_passes_gymnasium_env_checker(changes: dict[str, object]) -> None:
    env = make(**changes)
    check_env(env, skip_render_check=True)
    if env.config.goal_conditioned:
        assert isinstance(env.observation_space, gym.spaces.Dict)
    assert env.action_space.n == env.config.actions


def test_registered_id_makes_the_paper_env() -> None:
    env = gym.make(ENV_ID, observation_size_px=(32, 24))
    obs, info = env.reset(seed=0)
    assert obs.shape == (24, 32, 3) and obs.dtype == np.uint8
    assert env.action_space.n == 4
    assert info["goal_id"] == "r0c0"
    assert env.unwrapped.grid.size == 100  # the paper's 10 x 10 block


def test_observation_is_the_landmark_tile() -> None:
    env = make(goal=None, goal_conditioned=True)
    obs, info = env.reset(seed=5)
    np.testing.assert_array_equal(obs["observation"], IMAGES.images_rgb[info["landmark_index"]])
    np.testing.assert_array_equal(obs["goal"], IMAGES.images_rgb[info["goal_index"]])


def test_reward_terms_sum_to_the_reward_and_follow_the_paper() -> None:
    env = make(actions=8, max_episode_steps=60)
    rng = np.random.default_rng(0)
    seen = {"goal": 0, "collision": 0}
    for episode in range(30):
        env.reset(seed=episode)
        done = False
        while not done:
            _, reward, terminated, truncated, info = env.step(int(rng.integers(0, 8)))
            terms = info["reward_terms"]
            assert reward == pytest.approx(sum(terms.values()), abs=1e-12)
            assert terms["step"] == -0.0001
            assert terms["goal"] == (0.1 if terminated else 0.0)
            assert terms["collision"] == (-0.001 if info["collided"] else 0.0)
            seen["goal"] += terminated
            seen["collision"] += info["collided"]
            done = terminated or truncated
    assert seen["goal"] > 0 and seen["collision"] > 0  # both terms were exercised


def test_collision_at_the_edge_and_into_no_fly_keeps_the_agent_in_place() -> None:
    env = make(goal="r3c4", no_fly=("r0c1",))
    _, info = env.reset(seed=0, options={"start": "r0c0"})
    north, east = env.directions.index(Direction.NORTH), env.directions.index(Direction.EAST)
    for action in (north, env.directions.index(Direction.WEST), east):  # edge, edge, no-fly cell
        _, reward, terminated, truncated, info = env.step(action)
        assert info["collided"] and info["landmark_id"] == "r0c0"
        assert reward == pytest.approx(-0.001 - 0.0001)
        assert not terminated and not truncated
    _, reward, _, _, info = env.step(env.directions.index(Direction.SOUTH))
    assert not info["collided"] and info["landmark_id"] == "r1c0" and reward == pytest.approx(-0.0001)


def test_goal_terminates_and_time_limit_truncates() -> None:
    env = make(goal="r0c1", max_episode_steps=3)
    env.reset(seed=0, options={"start": "r0c0"})
    _, reward, terminated, truncated, _ = env.step(env.directions.index(Direction.EAST))
    assert terminated and not truncated and reward == pytest.approx(0.1 - 0.0001)
    env.reset(options={"start": "r3c4"})
    flags = [env.step(env.directions.index(Direction.SOUTH))[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    with pytest.raises(ConfigError, match="reset"):
        env.step(0)


def test_two_seeded_rollouts_are_identical() -> None:
    def rollout(seed: int) -> list[tuple[object, ...]]:
        env = make(goal=None, goal_conditioned=True, actions=8, random_no_fly=4)
        env.action_space.seed(seed)
        out: list[tuple[object, ...]] = []
        obs, info = env.reset(seed=seed)
        for _ in range(200):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            out.append(
                (
                    obs["observation"].tobytes(),
                    obs["goal"].tobytes(),
                    reward,
                    terminated,
                    truncated,
                    info["landmark_index"],
                    env.no_fly_mask.tobytes(),
                )
            )
            if terminated or truncated:
                obs, info = env.reset()
        return out

    assert rollout(7) == rollout(7)
    assert rollout(7) != rollout(8)


def test_random_no_fly_changes_between_episodes_and_keeps_a_path() -> None:
    env = make(goal="r0c0", random_no_fly=5)
    masks = set()
    for episode in range(20):
        _, info = env.reset(seed=episode if episode == 0 else None)
        mask = env.no_fly_mask
        assert mask.sum() == 5 and not mask[0] and not mask[info["landmark_index"]]
        assert info["optimal_steps"] >= 1  # the oracle found a path around the obstacles
        masks.add(mask.tobytes())
    assert len(masks) > 10


def test_reset_options_and_set_no_fly() -> None:
    env = make(goal="r0c0")
    _, info = env.reset(seed=0, options={"start": "r2c3", "no_fly": ["r1c0", "r1c1", "r1c2"]})
    # Around the wall: r2c3 -> r1c3 -> r0c3 -> r0c2 -> r0c1 -> r0c0.
    assert info["landmark_id"] == "r2c3" and info["optimal_steps"] == 5
    assert env.no_fly_mask.sum() == 3
    _, info = env.reset(options={"start": "r2c3"})  # options last one episode only
    assert env.no_fly_mask.sum() == 0 and info["optimal_steps"] == 5
    env.set_no_fly(["r1c1"])
    env.reset(options={"start": "r3c3"})
    assert env.no_fly_mask.sum() == 1 and env.no_fly_mask[GRID.landmark("r1c1").index]


def test_unreachable_goal_and_bad_options_are_clear_errors() -> None:
    env = make(goal="r0c0")
    with pytest.raises(ConfigError, match="cannot be reached"):
        env.reset(seed=0, options={"start": "r2c3", "no_fly": ["r1c0", "r0c1"]})
    with pytest.raises(ConfigError, match="no-fly"):
        env.reset(options={"start": "r2c3", "no_fly": ["r2c3"]})
    with pytest.raises(ConfigError, match="unknown reset options"):
        env.reset(options={"begin": 1})
    with pytest.raises(ConfigError, match="goal_conditioned"):
        make(goal=None)
    with pytest.raises(ConfigError, match="start and goal"):
        make(goal="r0c0", start="r0c0").reset(seed=0)
    with pytest.raises(ConfigError, match="one image per landmark"):
        GridEnv(GRID, IMAGES.images_rgb[:5])


def test_custom_rewards_are_used() -> None:
    env = make(goal="r0c1", rewards=RewardSpec(goal=1.0, collision=-0.5, step=-0.01))
    env.reset(seed=0, options={"start": "r0c0"})
    assert env.step(env.directions.index(Direction.NORTH))[1] == pytest.approx(-0.51)
    assert env.step(env.directions.index(Direction.EAST))[1] == pytest.approx(0.99)


class _FakeWorld:
    """What GridEnv.from_world needs of a uasnav.world.World."""

    def __init__(self) -> None:
        self.grid = LandmarkGrid(rows=2, cols=3)
        rng = np.random.default_rng(0)
        self._tiles = rng.integers(0, 256, size=(6, 480, 640, 3), dtype=np.uint8)

    def landmark_tile(self, landmark, *, condition=None, kind="match"):  # type: ignore[no-untyped-def]
        return self._tiles[landmark.index]


def test_from_world_downsamples_the_matching_tiles() -> None:
    world = _FakeWorld()
    env = GridEnv.from_world(world, GridEnvConfig(observation_size_px=(64, 48), goal="r1c2"))
    obs, info = env.reset(seed=0)
    assert obs.shape == (48, 64, 3)
    expected = world._tiles[info["landmark_index"]].reshape(48, 10, 64, 10, 3).mean(axis=(1, 3))
    assert np.abs(obs.astype(float) - expected).max() <= 1.0  # area average


def test_image_effects_perturb_each_observation_reproducibly() -> None:
    from uasnav.perturbation import ImageEffects

    effects = ImageEffects(noise_std=0.05, exposure_ev=0.5)
    env = make(goal="r0c0", image_effects=effects)
    obs_a, info = env.reset(seed=3)
    clean = IMAGES.images_rgb[info["landmark_index"]].astype(int)
    assert obs_a.shape == clean.shape and obs_a.dtype == np.uint8
    assert obs_a.astype(int).mean() > clean.mean() + 5  # +0.5 EV brightens
    obs_b, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs_a, obs_b)  # same seed, same noise
    obs_c, _ = env.reset(options={"start": "r3c4"})
    obs_d, _, _, _, info_d = env.step(env.directions.index(Direction.SOUTH))  # a collision: same tile
    assert info_d["collided"] and info_d["landmark_id"] == "r3c4"
    assert not np.array_equal(obs_c, obs_d)  # fresh noise on every observation
    check_env(env, skip_render_check=True)
