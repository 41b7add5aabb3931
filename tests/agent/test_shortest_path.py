"""The BFS / Dijkstra oracle on hand-made grids with obstacles, and the evaluation built on it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uasnav.agent.evaluation import all_pairs, evaluate_policy, rollout_actions_table
from uasnav.agent.grid_env import GridEnv, GridEnvConfig
from uasnav.agent.landmark_images import synthetic_landmarks
from uasnav.agent.policy import OraclePolicy
from uasnav.agent.shortest_path import (
    UNREACHABLE,
    blocked_mask,
    distance_field,
    metres_field,
    optimal_actions,
    shortest_path,
    transition_table,
)
from uasnav.world.grid import ALL_DIRECTIONS, CARDINAL_DIRECTIONS, Direction, LandmarkGrid

# 4 x 4 grid (index = 4 * row + col), '#' = no-fly:
#   r0:  .  .  .  .
#   r1:  #  #  #  .
#   r2:  .  .  .  .
#   r3:  .  #  #  #
GRID = LandmarkGrid(rows=4, cols=4, spacing_east_m=40.0, spacing_north_m=30.0)
WALLS = ("r1c0", "r1c1", "r1c2", "r3c1", "r3c2", "r3c3")


def test_bfs_goes_around_the_wall() -> None:
    mask = blocked_mask(GRID, WALLS)
    steps = distance_field(GRID, GRID.landmark("r0c0").index, CARDINAL_DIRECTIONS, mask)
    expected = np.array(
        [
            [0, 1, 2, 3],
            [UNREACHABLE, UNREACHABLE, UNREACHABLE, 4],
            [8, 7, 6, 5],
            [9, UNREACHABLE, UNREACHABLE, UNREACHABLE],
        ]
    )
    np.testing.assert_array_equal(steps.reshape(4, 4), expected)
    path = shortest_path(GRID, "r3c0", "r0c0", blocked=WALLS)
    assert path is not None and path.steps == 9
    assert [GRID.landmark(c).id for c in path.cells][:3] == ["r3c0", "r2c0", "r2c1"]
    # N, then 3 E, 2 N, 3 W: six 40 m moves and three 30 m moves.
    assert path.length_m == pytest.approx(3 * 40 + 3 * 40 + 3 * 30)


def test_unreachable_and_blocked_endpoints() -> None:
    walls = ("r1c0", "r1c1", "r1c2", "r1c3")  # a full wall cuts the grid in two
    assert shortest_path(GRID, "r3c3", "r0c0", blocked=walls) is None
    assert shortest_path(GRID, "r1c0", "r0c0", blocked=walls) is None
    assert shortest_path(GRID, "r0c3", "r0c0", blocked=walls).steps == 3  # type: ignore[union-attr]


def test_eight_moves_fewer_steps_and_metres_tie_break() -> None:
    open_grid = LandmarkGrid(rows=3, cols=3)
    four = shortest_path(open_grid, "r2c0", "r0c2", directions=CARDINAL_DIRECTIONS)
    eight = shortest_path(open_grid, "r2c0", "r0c2", directions=ALL_DIRECTIONS)
    assert four is not None and eight is not None
    assert (four.steps, four.length_m) == (4, pytest.approx(2 * 40 + 2 * 30))
    assert (eight.steps, eight.length_m) == (2, pytest.approx(2 * 50))  # two 40 x 30 m diagonals
    # Same row, two columns: E, E (80 m) beats NE, SE (100 m) at equal steps.
    along = shortest_path(open_grid, "r1c0", "r1c2", directions=ALL_DIRECTIONS)
    assert along is not None and along.directions == (Direction.EAST, Direction.EAST)


def test_metres_metric_can_take_more_steps() -> None:
    # A tall, narrow spacing makes diagonals expensive: 10 m east-west, 100 m north-south.
    grid = LandmarkGrid(rows=2, cols=3, spacing_east_m=100.0, spacing_north_m=10.0)
    by_steps = shortest_path(grid, "r0c0", "r1c1", directions=ALL_DIRECTIONS, metric="steps")
    by_metres = shortest_path(grid, "r0c0", "r1c1", directions=ALL_DIRECTIONS, metric="metres")
    assert by_steps is not None and by_metres is not None
    assert by_steps.steps == 1 and by_steps.length_m == pytest.approx(math.hypot(100, 10))
    field = metres_field(grid, grid.landmark("r1c1").index, ALL_DIRECTIONS)
    assert field[0] == pytest.approx(by_metres.length_m)
    assert by_metres.length_m <= by_steps.length_m


def test_transition_table_collisions() -> None:
    next_cell, collided = transition_table(GRID, CARDINAL_DIRECTIONS, blocked_mask(GRID, WALLS))
    north, south, east, west = range(4)
    r0c0 = 0
    assert collided[r0c0, north] and collided[r0c0, west] and next_cell[r0c0, north] == r0c0
    assert collided[r0c0, south]  # r1c0 is a wall
    assert not collided[r0c0, east] and next_cell[r0c0, east] == 1


def test_optimal_actions_mask() -> None:
    grid = LandmarkGrid(rows=3, cols=3)
    mask = optimal_actions(grid, 0, CARDINAL_DIRECTIONS)
    # From r2c2 both north and west are optimal; from the goal nothing is.
    assert mask[8].tolist() == [True, False, False, True]
    assert not mask[0].any()


def test_table_rollouts_agree_with_env_episodes() -> None:
    """The vectorised evaluation (used in training) equals stepping the real env."""
    images = synthetic_landmarks(GRID, size_px=(16, 12))
    for directions, actions in ((CARDINAL_DIRECTIONS, 4), (ALL_DIRECTIONS, 8)):
        env = GridEnv(
            GRID,
            images,
            GridEnvConfig(
                goal=None, goal_conditioned=True, actions=actions, no_fly=WALLS, observation_size_px=(16, 12)
            ),
        )
        oracle = OraclePolicy(GRID, directions, WALLS)
        mask = blocked_mask(GRID, WALLS)
        pairs = [
            (s, g)
            for s, g in all_pairs(GRID, None, mask)
            if distance_field(GRID, g, directions, mask)[s] != UNREACHABLE
        ]
        via_env = evaluate_policy(oracle, env, pairs)
        table = np.zeros((GRID.size, GRID.size), dtype=np.int64)
        for s, g in pairs:
            table[g, s] = directions.index(oracle.act(s, g))
        via_table = rollout_actions_table(GRID, directions, table, pairs, blocked=mask)
        assert via_env.outcomes == via_table.outcomes
        assert via_env.is_optimal and via_env.success_rate == 1.0 and via_env.total_collisions == 0
