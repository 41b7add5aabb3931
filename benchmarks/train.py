"""Training figures of the DCQN policy (issue 5). Prints numbers; asserts nothing.

    python benchmarks/train.py --task paper --seeds 0,1,2          # fixed goal, 4 actions, 200 episodes
    python benchmarks/train.py --task goal-conditioned             # any start -> any goal
    python benchmarks/train.py --task actions                      # 4 vs 8 actions, path length in metres
    python benchmarks/train.py --task obstacles                    # obstacles placed/moved after training
    python benchmarks/train.py --task all --world worlds/default   # on a world folder's tiles

Timings are wall-clock seconds and process CPU seconds on this machine; a reference workload
(DCQN updates on a fixed batch) is timed first so runs on a loaded or different machine can be
compared by ratio.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from uasnav.agent.dcqn import Dcqn, images_to_tensor
from uasnav.agent.dcqn_policy import DcqnPolicy
from uasnav.agent.evaluation import evaluate_policy
from uasnav.agent.grid_env import GridEnv
from uasnav.agent.landmark_images import LandmarkImages, from_world, synthetic_landmarks
from uasnav.agent.policy import OraclePolicy
from uasnav.agent.shortest_path import blocked_mask
from uasnav.agent.training import (
    PRESETS,
    EpsilonSchedule,
    TrainingConfig,
    TrainingResult,
    evaluation_pairs,
    train,
)
from uasnav.world.grid import ALL_DIRECTIONS, CARDINAL_DIRECTIONS, LandmarkGrid


def reference_ms_per_update(threads: int) -> float:
    """Time of one DCQN update over 100 distinct 64x48 tiles (the training inner loop's cost)."""
    torch.set_num_threads(threads)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        net = Dcqn(PRESETS["paper"].network_config())
        images = images_to_tensor(np.random.default_rng(0).integers(0, 256, (100, 48, 64, 3), dtype=np.uint8))
        optimizer = torch.optim.Adam(net.parameters(), lr=1e-3, foreach=True)
        for _ in range(10):
            net.q_from_embeddings(net.embed(images)).square().mean().backward()
        t0 = time.monotonic()
        for _ in range(50):
            loss = net.q_from_embeddings(net.embed(images)).square().mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    return (time.monotonic() - t0) / 50 * 1000.0


def timed_train(
    grid: LandmarkGrid, images: LandmarkImages, config: TrainingConfig, **kwargs: Any
) -> tuple[TrainingResult, float]:
    cpu0 = time.process_time()
    result = train(grid, images, config, **kwargs)
    return result, time.process_time() - cpu0


def describe(name: str, result: TrainingResult, cpu_s: float) -> dict[str, Any]:
    final = result.final.summary() if result.final is not None else {}
    row = {
        "run": name,
        "episodes": len(result.episodes),
        "converged_episode": result.converged_episode,
        "wall_s": round(result.wall_time_s, 1),
        "cpu_s": round(cpu_s, 1),
        "env_steps": result.env_steps,
        "updates": result.updates,
        "success": final.get("success_rate"),
        "steps/opt": final.get("mean_steps_over_optimal"),
        "max steps/opt": final.get("max_steps_over_optimal"),
        "path_m": final.get("mean_path_length_m"),
        "opt path_m": final.get("mean_optimal_path_length_m"),
        "pairs": final.get("episodes"),
    }
    print(json.dumps(row), flush=True)
    return row


def task_paper(
    grid: LandmarkGrid, images: LandmarkImages, seeds: list[int], threads: int
) -> list[dict[str, Any]]:
    rows = []
    for seed in seeds:
        config = PRESETS["paper"].replaced(seed=seed, torch_threads=threads)
        result, cpu_s = timed_train(grid, images, config)
        row = describe(f"paper seed={seed}", result, cpu_s)
        # The paper's protocol: 100 evaluation episodes from uniform random starts, in the env.
        env = GridEnv(grid, images, config.env)
        goal = grid.landmark(config.env.goal or 0).index
        policy = DcqnPolicy(result.net, images.images_rgb, env.directions, fixed_goal=goal)
        report = evaluate_policy(policy, env, episodes=100, seed=seed)
        oracle = evaluate_policy(OraclePolicy(grid, env.directions), env, episodes=100, seed=seed)
        row["paper_eval"] = {
            "mean_steps": report.mean_steps,
            "oracle_mean_steps_same_starts": oracle.mean_steps,
            "success": report.success_rate,
        }
        print(json.dumps({"run": row["run"], "100 random-start episodes": row["paper_eval"]}), flush=True)
        rows.append(row)
    return rows


def task_goal_conditioned(
    grid: LandmarkGrid, images: LandmarkImages, seed: int, threads: int, actions: int = 4
) -> dict[str, Any]:
    base = PRESETS["goal-conditioned"]
    config = base.replaced(seed=seed, torch_threads=threads, env=base.env.replaced(actions=actions))

    def report(record: Any) -> None:
        if record.episode % 1000 == 999:
            print(
                f"  episode {record.episode + 1}: wall {record.wall_s:.0f} s, epsilon {record.epsilon:.2f}",
                flush=True,
            )

    result, cpu_s = timed_train(grid, images, config, on_episode=report)
    for evaluation in result.evaluations:
        print(
            f"  eval @ {evaluation.episode}: success {evaluation.success_rate:.4f}, "
            f"steps/opt {evaluation.mean_steps_over_optimal:.4f} ({evaluation.wall_s:.0f} s)",
            flush=True,
        )
    return describe(f"goal-conditioned actions={actions} seed={seed}", result, cpu_s)


def task_actions(grid: LandmarkGrid, images: LandmarkImages, seed: int, threads: int) -> list[dict[str, Any]]:
    rows = []
    for actions in (4, 8):
        base = PRESETS["paper"]
        config = base.replaced(seed=seed, torch_threads=threads, env=base.env.replaced(actions=actions))
        if actions == 8:
            # Twice the actions per state: 200 episodes leave ~2 % of starts unsolved (measured); give 400.
            config = config.replaced(episodes=400, epsilon=EpsilonSchedule(decay_episodes=200))
        result, cpu_s = timed_train(grid, images, config)
        rows.append(describe(f"fixed goal actions={actions} seed={seed}", result, cpu_s))
    # The oracle over every (start, goal) pair, for scale.
    for directions in (CARDINAL_DIRECTIONS, ALL_DIRECTIONS):
        env_cfg = PRESETS["goal-conditioned"].env.replaced(actions=len(directions))
        env = GridEnv(grid, images, env_cfg)
        pairs = evaluation_pairs(grid, env_cfg, blocked_mask(grid, ()), limit=None, seed=0)
        oracle = evaluate_policy(OraclePolicy(grid, directions), env, pairs)
        print(
            json.dumps(
                {
                    "run": f"oracle all pairs actions={len(directions)}",
                    "mean_steps": oracle.mean_steps,
                    "mean_path_m (min-step paths)": oracle.mean_path_length_m,
                    "mean_shortest_m": oracle.mean_optimal_path_length_m,
                }
            ),
            flush=True,
        )
    return rows


def task_obstacles(
    grid: LandmarkGrid, images: LandmarkImages, seed: int, threads: int
) -> list[dict[str, Any]]:
    """Train without obstacles, then place a wall, then move it; retrain from the last network."""
    rows = []
    base = PRESETS["paper"].replaced(seed=seed, torch_threads=threads)
    result, cpu_s = timed_train(grid, images, base)
    rows.append(describe("no obstacles", result, cpu_s))
    net = result.net
    maps = {
        "wall placed (r2c0..r2c6)": tuple(f"r2c{c}" for c in range(7)),
        "wall moved (r5c3..r5c9, r1c1..r1c4)": tuple(f"r5c{c}" for c in range(3, 10))
        + tuple(f"r1c{c}" for c in range(1, 5)),
    }
    for name, no_fly in maps.items():
        env_cfg = base.env.replaced(no_fly=no_fly)
        env = GridEnv(grid, images, env_cfg)
        goal = grid.landmark(env_cfg.goal or 0).index
        blocked = blocked_mask(grid, no_fly)
        pairs = evaluation_pairs(grid, env_cfg, blocked, limit=None, seed=0)
        before = evaluate_policy(
            DcqnPolicy(net, images.images_rgb, env.directions, fixed_goal=goal), env, pairs
        )
        print(json.dumps({"run": name, "before retraining": before.summary()}), flush=True)
        retrain_cfg = base.replaced(
            env=env_cfg,
            episodes=400,
            stop_when_optimal=True,
            eval_interval_episodes=5,
            epsilon=EpsilonSchedule(start=0.3, end=0.05, decay_episodes=50),
            learning_starts=128,
        )
        retrained, cpu_s = timed_train(grid, images, retrain_cfg, init_net=net)
        row = describe(f"{name}: retrained from the previous network", retrained, cpu_s)
        row["success_before"] = before.success_rate
        rows.append(row)
        scratch, cpu_s = timed_train(grid, images, retrain_cfg.replaced(epsilon=base.epsilon))
        describe(f"{name}: from scratch (stop when optimal)", scratch, cpu_s)
        net = retrained.net
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--task",
        default="paper",
        choices=("paper", "goal-conditioned", "goal-conditioned-8", "actions", "obstacles", "all"),
    )
    parser.add_argument("--seeds", default="0", help="comma-separated seeds (paper task)")
    parser.add_argument("--world", type=Path, default=None, help="world folder (default: synthetic tiles)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None, help="also write all rows to this file")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    if args.world is not None:
        from uasnav.world import load_world

        world = load_world(args.world)
        grid = world.grid
        images = from_world(world, PRESETS["paper"].env.observation_size_px)
    else:
        grid = LandmarkGrid()
        images = synthetic_landmarks(grid)
    print(
        f"landmarks: {images.source}, {grid.rows} x {grid.cols}; torch threads {args.threads}; "
        f"reference {reference_ms_per_update(args.threads):.1f} ms per DCQN update",
        flush=True,
    )
    rows: dict[str, Any] = {}
    if args.task in ("paper", "all"):
        rows["paper"] = task_paper(grid, images, seeds, args.threads)
    if args.task in ("actions", "all"):
        rows["actions"] = task_actions(grid, images, seeds[0], args.threads)
    if args.task in ("obstacles", "all"):
        rows["obstacles"] = task_obstacles(grid, images, seeds[0], args.threads)
    if args.task in ("goal-conditioned", "all"):
        rows["goal-conditioned"] = task_goal_conditioned(grid, images, seeds[0], args.threads)
    if args.task == "goal-conditioned-8":
        rows["goal-conditioned-8"] = task_goal_conditioned(grid, images, seeds[0], args.threads, actions=8)
    print(f"reference after: {reference_ms_per_update(args.threads):.1f} ms per DCQN update", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2, default=str), encoding="utf-8")


if __name__ == "__main__":
    main()
