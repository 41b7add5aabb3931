"""How close a fixed-goal policy is to leaving the shortest path (issue 23). Prints; asserts nothing.

    python benchmarks/policy_margins.py RUN/checkpoint [RUN2/checkpoint ...]
    python benchmarks/policy_margins.py --train --world WORLD --goal r0c9 --seeds 0,1
    python benchmarks/policy_margins.py --train --world WORLD --goal r0c9 --seeds 1 \\
        --no-untried-first --drop r0c0:N,r0c0:W      # the causal check of docs/policy.md

For each policy it prints three things. The all-starts result. The mean |Q - Q*| over every
(landmark, action) pair, where Q* comes from value iteration with the training's scaled rewards
and gamma. The worst landmark's margin over its true margin. A landmark's margin is the Q-value
of its best optimal move minus that of its best other move; at 0 the policy ties, below 0 it
leaves the shortest path. With ``--train`` it also prints the (landmark, action) pairs the run
never tried. ``--drop`` keeps the listed pairs out of the replay, as if they were never tried:
the agent still takes them, only the learner never sees them.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from uasnav.agent import training
from uasnav.agent.dcqn import Dcqn, images_to_tensor
from uasnav.agent.replay import ReplayBuffer
from uasnav.agent.shortest_path import optimal_actions, transition_table
from uasnav.agent.training import PRESETS, TrainingConfig, train
from uasnav.world.grid import Direction, LandmarkGrid


def optimal_q(
    grid: LandmarkGrid, goal: int, directions: tuple[Direction, ...], config: TrainingConfig
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Q* ``[N, A]`` of the fixed-goal task in the training's units, and the collision table."""
    next_cell, collided = transition_table(grid, directions, None)
    rewards, scale = config.env.rewards, config.reward_scale
    reached = next_cell == goal
    reward = scale * (
        np.where(reached, rewards.goal, 0.0) + np.where(collided, rewards.collision, 0.0) + rewards.step
    )
    value = np.zeros(grid.size)
    q = reward
    for _ in range(10 * grid.size):  # contraction by gamma per sweep; plenty for gamma 0.95
        q = reward + config.gamma * np.where(reached, 0.0, value[next_cell])
        value = q.max(axis=1)
        value[goal] = 0.0
    return q, collided


def margins(
    net: Dcqn, images_rgb: npt.NDArray[np.uint8], grid: LandmarkGrid, config: TrainingConfig
) -> dict[str, Any]:
    directions = config.env.directions
    goal = grid.landmark(config.env.goal).index
    q = net.eval().q_table(images_to_tensor(images_rgb)).numpy().astype(np.float64)
    q_star, _ = optimal_q(grid, goal, directions, config)
    optimal = optimal_actions(grid, goal, directions, None)
    cells = [c for c in range(grid.size) if c != goal]
    learned = np.array([q[c][optimal[c]].max() - q[c][~optimal[c]].max() for c in cells])
    true = np.array([q_star[c][optimal[c]].max() - q_star[c][~optimal[c]].max() for c in cells])
    ratio = learned / true
    worst = np.argsort(ratio)[:3]
    return {
        "mean_abs_q_error": round(float(np.abs(q - q_star)[cells].mean()), 4),
        "worst_margin_over_true": round(float(ratio.min()), 3),
        "worst_landmarks": [f"{grid.landmark(cells[i]).id} {ratio[i]:.2f}" for i in worst],
    }


def _greedy_eval(
    net: Dcqn, images_rgb: npt.NDArray[np.uint8], grid: LandmarkGrid, config: TrainingConfig
) -> str:
    from uasnav.agent.evaluation import all_pairs, rollout_actions_table
    from uasnav.agent.training import greedy_action_table

    goal = grid.landmark(config.env.goal).index
    report = rollout_actions_table(
        grid,
        config.env.directions,
        greedy_action_table(net, images_to_tensor(images_rgb)),
        all_pairs(grid, [goal]),
        max_steps=config.env.max_episode_steps,
    )
    failed = [grid.landmark(o.start).id for o in report.outcomes if not o.success]
    return (
        f"{sum(o.success for o in report.outcomes)}/{report.episodes} reached, steps/optimal "
        f"{report.mean_steps_over_optimal:.3f}, {report.total_collisions} collisions"
        + (f", loops from {', '.join(failed)}" if failed else "")
    )


class _DroppingReplay(ReplayBuffer):
    """A replay that never stores the given (landmark, action) pairs."""

    drop: tuple[tuple[int, int], ...] = ()

    def add(self, cell: Any, goal: Any, action: Any, next_cell: Any, collided: Any) -> None:
        keep = np.ones(len(cell), dtype=bool)
        for landmark, action_index in self.drop:
            keep &= ~((cell == landmark) & (action == action_index))
        super().add(cell[keep], goal[keep], action[keep], next_cell[keep], collided[keep])


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("checkpoints", nargs="*", type=Path, help="fixed-goal checkpoint folders")
    parser.add_argument("--train", action="store_true", help="train the paper preset instead")
    parser.add_argument("--world", type=Path, default=None, help="world folder (default: synthetic tiles)")
    parser.add_argument("--goal", default="r0c9")
    parser.add_argument("--seeds", default="0")
    parser.add_argument(
        "--no-untried-first", action="store_true", help="plain epsilon-greedy (before issue 23)"
    )
    parser.add_argument(
        "--drop", default="", metavar="ID:DIR,...", help="pairs kept out of the replay, e.g. r0c0:N"
    )
    args = parser.parse_args()

    from uasnav.agent.checkpoint import load_checkpoint

    for path in args.checkpoints:
        checkpoint = load_checkpoint(path)
        row = {
            "checkpoint": str(path),
            "eval": _greedy_eval(checkpoint.net, checkpoint.images_rgb, checkpoint.grid, checkpoint.config),
        }
        row.update(margins(checkpoint.net, checkpoint.images_rgb, checkpoint.grid, checkpoint.config))
        print(json.dumps(row), flush=True)
    if not args.train:
        return
    from uasnav.agent.landmark_images import from_world, synthetic_landmarks
    from uasnav.world import load_world

    world = load_world(args.world) if args.world is not None else None
    grid = world.grid if world is not None else LandmarkGrid()
    images = from_world(world) if world is not None else synthetic_landmarks(grid)
    preset = PRESETS["paper"]
    letters = {"".join(part[0] for part in d.name.split("_")): i for i, d in enumerate(preset.env.directions)}
    drop = tuple(
        (grid.landmark(item.split(":")[0]).index, letters[item.split(":")[1]])
        for item in args.drop.split(",")
        if item
    )
    if drop:
        _DroppingReplay.drop = drop
        training.ReplayBuffer = _DroppingReplay  # type: ignore[misc]  # the experiment, not the library
    for seed in (int(s) for s in args.seeds.split(",")):
        config = preset.replaced(
            seed=seed, untried_first=not args.no_untried_first, env=preset.env.replaced(goal=args.goal)
        )
        t0 = time.monotonic()
        result = train(grid, images.images_rgb, config)
        untried = []
        if result.tried is not None and result.leavable is not None:
            untried = [
                f"{grid.landmark(c).id}:{config.env.directions[a].name}"
                for c in range(grid.size)
                for a in range(config.env.actions)
                if result.leavable[c] and not result.tried[c, a]
            ]
        row = {
            "seed": seed,
            "untried_first": config.untried_first,
            "dropped": args.drop or None,
            "eval": _greedy_eval(result.net, images.images_rgb, grid, config),
            "converged_episode": result.converged_episode,
            "untried": untried,
            "env_steps": result.env_steps,
            "updates": result.updates,
            "wall_s": round(time.monotonic() - t0, 1),
        }
        row.update(margins(result.net, images.images_rgb, grid, config))
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
