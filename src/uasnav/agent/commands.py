"""`uasnav` subcommands contributed by `uasnav.agent` (thin: parse, call the library).

* ``uasnav train [--world DIR] [--goal ID | --goal-conditioned] [--actions 4|8] [--episodes N]
  [--seed S] [--no-fly ID,ID] [--preset NAME] [--init CHECKPOINT] --out DIR``
* ``uasnav eval CHECKPOINT [--world DIR] [--episodes 100 | --all-starts] [--no-fly ID,ID] [--out DIR]``

Without ``--world`` the policy trains on the seeded synthetic landmark tiles (see
``uasnav.agent.landmark_images``).
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
from typing import Any

from uasnav.errors import ConfigError

logger = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Add this subpackage's subcommands to the `uasnav` parser."""
    train = subparsers.add_parser(
        "train",
        help="train the DCQN policy on a world's landmark grid",
        description="Train a DCQN (Double DQN, replay, target network) on the UASNAV grid. Writes a checkpoint, "
        "TensorBoard logs (OUT/tensorboard), training_curve.png, policy.png and result.json to OUT.",
    )
    train.add_argument(
        "--world", type=Path, default=None, help="world folder (default: synthetic landmark tiles)"
    )
    goal = train.add_mutually_exclusive_group()
    goal.add_argument(
        "--goal", default=None, help="fixed goal landmark id, e.g. r0c0 (default: the preset's)"
    )
    goal.add_argument(
        "--goal-conditioned", action="store_true", help="one policy for any goal (goal image observed)"
    )
    train.add_argument(
        "--actions", type=int, choices=(4, 8), default=None, help="4 (N, S, E, W) or 8 (with diagonals)"
    )
    train.add_argument("--episodes", type=int, default=None, help="training episodes")
    train.add_argument("--seed", type=int, default=None, help="root seed")
    train.add_argument(
        "--no-fly", default=None, metavar="ID,ID", help="no-fly landmarks (obstacles), comma-separated"
    )
    train.add_argument("--preset", default=None, help="training preset: paper (default) or goal-conditioned")
    train.add_argument(
        "--init", type=Path, default=None, metavar="CHECKPOINT", help="continue from a checkpoint"
    )
    train.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    train.add_argument("--out", type=Path, required=True, help="output folder (checkpoint and plots)")
    train.set_defaults(handler=_train)

    evaluate = subparsers.add_parser(
        "eval",
        help="evaluate a trained policy against the shortest path",
        description="Greedy episodes in the grid env: success rate, mean steps, steps / optimal, collisions, per start.",
    )
    evaluate.add_argument("checkpoint", type=Path, help="checkpoint folder written by `uasnav train`")
    evaluate.add_argument(
        "--world", type=Path, default=None, help="check the checkpoint against this world folder"
    )
    evaluate.add_argument(
        "--episodes", type=int, default=100, help="random-start episodes (default 100, the paper)"
    )
    evaluate.add_argument(
        "--all-starts", action="store_true", help="instead: every start (and every goal, goal-conditioned)"
    )
    evaluate.add_argument("--no-fly", default=None, metavar="ID,ID", help="obstacles placed after training")
    evaluate.add_argument("--seed", type=int, default=0, help="seed of the evaluation episodes")
    evaluate.add_argument("--out", type=Path, default=None, help="write evaluation.json and policy.png here")
    evaluate.set_defaults(handler=_eval)


def _no_fly(text: str | None) -> tuple[str, ...] | None:
    if text is None:
        return None
    return tuple(part.strip() for part in text.split(",") if part.strip())


def _load_world_images(
    world_dir: Path | None, size_px: tuple[int, int], grid: Any = None
) -> tuple[Any, Any, Any]:
    from uasnav.agent.landmark_images import from_world, synthetic_landmarks
    from uasnav.world.grid import LandmarkGrid

    if world_dir is None:
        grid = grid if grid is not None else LandmarkGrid()
        return None, grid, synthetic_landmarks(grid, size_px=size_px)
    from uasnav.world import load_world

    world = load_world(world_dir)
    return world, world.grid, from_world(world, size_px)


def _train(args: argparse.Namespace) -> int:
    from uasnav.agent.checkpoint import load_checkpoint, save_checkpoint
    from uasnav.agent.dcqn import images_to_tensor
    from uasnav.agent.evaluation import plot_policy_arrows
    from uasnav.agent.shortest_path import blocked_mask, optimal_actions
    from uasnav.agent.training import PRESETS, greedy_action_table, plot_training_curves, train

    preset_name = args.preset or ("goal-conditioned" if args.goal_conditioned else "paper")
    if preset_name not in PRESETS:
        raise ConfigError(
            f"unknown training preset {preset_name!r}; choose one of {', '.join(sorted(PRESETS))}"
        )
    config = PRESETS[preset_name]
    env_changes: dict[str, Any] = {}
    if args.goal_conditioned:
        env_changes.update(goal=None, goal_conditioned=True)
    elif args.goal is not None:
        env_changes.update(goal=args.goal, goal_conditioned=False)
    if args.actions is not None:
        env_changes["actions"] = args.actions
    no_fly = _no_fly(args.no_fly)
    if no_fly is not None:
        env_changes["no_fly"] = no_fly
    changes: dict[str, Any] = {}
    if env_changes:
        changes["env"] = config.env.replaced(**env_changes)
    if args.episodes is not None:
        changes["episodes"] = args.episodes
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.threads is not None:
        changes["torch_threads"] = args.threads
    if changes:
        config = config.replaced(**changes)
    if args.out.exists() and any(args.out.iterdir()):
        logger.warning("output folder %s is not empty; files will be replaced", args.out)
    world, grid, images = _load_world_images(args.world, config.env.observation_size_px)
    init_net = None
    if args.init is not None:
        init_net = load_checkpoint(args.init, world=world, grid=grid).net
    args.out.mkdir(parents=True, exist_ok=True)
    result = train(grid, images, config, init_net=init_net, log_dir=args.out / "tensorboard", progress=True)
    summary = result.summary()
    save_checkpoint(args.out / "checkpoint", result.net, config, grid, images, world=world, summary=summary)
    plot_training_curves(args.out / "training_curve.png", result)
    table = greedy_action_table(result.net, images_to_tensor(images.images_rgb))
    blocked = blocked_mask(grid, config.env.no_fly)
    goal = grid.landmark(config.env.goal).index if config.env.goal is not None else 0
    actions = table if table.ndim == 1 else table[goal]
    plot_policy_arrows(
        args.out / "policy.png",
        grid,
        config.env.directions,
        actions,
        goal,
        images=images,
        blocked=blocked,
        optimal=optimal_actions(grid, goal, config.env.directions, blocked),
    )
    (args.out / "result.json").write_text(
        json.dumps(
            {"schema": "uasnav.agent.train/1", "config": config.model_dump(mode="json"), **summary}, indent=2
        )
        + "\n",
        encoding="utf-8",
    )
    final = summary["final"]
    print(
        f"trained {summary['episodes']} episodes in {summary['wall_time_s']:.1f} s "
        f"(converged at episode {summary['converged_episode']}); greedy over {final['episodes']} start/goal pairs: "
        f"success {final['success_rate']:.3f}, steps/optimal {final['mean_steps_over_optimal']:.3f}; "
        f"{summary['untried_actions']} (landmark, action) pairs never tried; checkpoint {args.out / 'checkpoint'}"
    )
    return 0


def _eval(args: argparse.Namespace) -> int:
    from uasnav.agent.checkpoint import load_checkpoint
    from uasnav.agent.dcqn_policy import DcqnPolicy
    from uasnav.agent.evaluation import all_pairs, evaluate_policy, plot_policy_arrows
    from uasnav.agent.grid_env import GridEnv
    from uasnav.agent.landmark_images import LandmarkImages, synthetic_landmarks
    from uasnav.agent.shortest_path import blocked_mask, optimal_actions

    world = None
    if args.world is not None:
        from uasnav.world import load_world

        world = load_world(args.world)
    checkpoint = load_checkpoint(args.checkpoint, world=world)
    config = checkpoint.config
    env_cfg = config.env
    no_fly = _no_fly(args.no_fly)
    if no_fly is not None:
        env_cfg = env_cfg.replaced(no_fly=no_fly)
    grid = checkpoint.grid
    env = GridEnv(grid, checkpoint.images_rgb, env_cfg)
    fixed_goal = None if env_cfg.goal is None else grid.landmark(env_cfg.goal).index
    policy = DcqnPolicy(checkpoint.net, checkpoint.images_rgb, env_cfg.directions, fixed_goal=fixed_goal)
    blocked = blocked_mask(grid, env_cfg.no_fly)
    if args.all_starts:
        pairs = all_pairs(grid, None if fixed_goal is None else [fixed_goal], blocked)
        report = evaluate_policy(policy, env, pairs)
    else:
        if args.episodes < 1:
            raise ConfigError(f"--episodes must be at least 1, got {args.episodes}")
        report = evaluate_policy(policy, env, episodes=args.episodes, seed=args.seed)
    summary = report.summary()
    print(json.dumps(summary, indent=2))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        report.write_json(args.out / "evaluation.json", extra={"checkpoint": str(checkpoint.path)})
        if checkpoint.images_source.startswith("synthetic:seed="):
            seed = int(checkpoint.images_source.split("=", 1)[1])
            decor = synthetic_landmarks(grid, seed=seed, size_px=env_cfg.observation_size_px)
        elif world is not None:
            from uasnav.agent.landmark_images import from_world

            decor = from_world(world, env_cfg.observation_size_px)
        else:
            decor = LandmarkImages(checkpoint.images_rgb)
        goal = 0 if fixed_goal is None else fixed_goal
        actions = policy.greedy_actions()
        plot_policy_arrows(
            args.out / "policy.png",
            grid,
            env_cfg.directions,
            actions if actions.ndim == 1 else actions[goal],
            goal,
            images=decor,
            blocked=blocked,
            optimal=optimal_actions(grid, goal, env_cfg.directions, blocked),
        )
        print(f"wrote {args.out / 'evaluation.json'} and {args.out / 'policy.png'}")
    return 0
