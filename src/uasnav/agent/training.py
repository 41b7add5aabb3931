"""DQN training of the DCQN on the UASNAV grid: replay, target network, Double DQN, epsilon schedule.

A compact loop of our own (why not Stable-Baselines3: see docs/policy.md). The data come from
``num_envs`` real :class:`~uasnav.agent.grid_env.GridEnv` instances stepped in lockstep; the
agent acts on their image observations. Learning uses the replay of landmark indices (see
:mod:`uasnav.agent.replay`): each gradient step runs the encoder once over the distinct
landmark images in the batch (at most N = 100), so its cost does not grow with the batch.

Per update (Double DQN, van Hasselt et al. 2016)::

    a* = argmax_a Q_online(s', g)
    y  = reward_scale * r + gamma * (1 - terminated) * Q_target(s', g)[a*]
    loss = Huber(Q_online(s, g)[a], y)

``terminated`` (goal reached) stops bootstrapping; truncation by the time limit does not.
``reward_scale`` multiplies the paper's rewards (0.1, -0.001, -0.0001) for the regression only;
a positive scale does not change the optimal policy. Seeded: one ``SeedSequence`` gives the
network initialisation, the envs, the replay sampling and the exploration. Exploration is
epsilon-greedy, with untried actions first (:mod:`uasnav.agent.exploration`). Every
(landmark, action) pair gets a transition in the replay; without that, a corner policy looped
for ever (issue 23).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from pydantic import Field
from torch import nn

from uasnav.agent.dcqn import Dcqn, DcqnConfig, images_to_tensor
from uasnav.agent.evaluation import EvaluationReport, all_pairs, rollout_actions_table
from uasnav.agent.exploration import EpsilonSchedule, untried_first
from uasnav.agent.grid_env import GridEnv, GridEnvConfig, image_effects_perturber
from uasnav.agent.landmark_images import LandmarkImages
from uasnav.agent.replay import RelabelSpec, ReplayBuffer
from uasnav.agent.shortest_path import blocked_mask
from uasnav.config import FrozenModel
from uasnav.errors import ConfigError
from uasnav.world.grid import LandmarkGrid

logger = logging.getLogger(__name__)


class TrainingConfig(FrozenModel):
    """Everything a training run depends on (saved in the checkpoint)."""

    episodes: int = Field(default=200, ge=1)
    seed: int = Field(default=0, ge=0)
    num_envs: int = Field(default=4, ge=1)
    gamma: float = Field(default=0.95, gt=0.0, lt=1.0)
    learning_rate: float = Field(default=1e-3, gt=0.0)
    batch_size: int = Field(default=128, ge=1)
    replay_capacity: int = Field(default=100_000, ge=1)
    learning_starts: int = Field(default=256, ge=1, description="transitions before the first update")
    updates_per_step: int = Field(default=1, ge=1, description="gradient updates per lockstep of all envs")
    target_update_interval: int = Field(default=50, ge=1, description="updates between target syncs")
    epsilon: EpsilonSchedule = EpsilonSchedule()
    untried_first: bool = Field(
        default=True,
        description="over a landmark with an action never taken, take one of those (exploration.untried_first)",
    )
    reward_scale: float = Field(default=10.0, gt=0.0)
    max_grad_norm: float = Field(default=10.0, gt=0.0)
    relabel: RelabelSpec = RelabelSpec()
    eval_interval_episodes: int = Field(default=10, ge=1)
    eval_pairs: int = Field(default=1000, ge=1, description="(start, goal) pairs per periodic evaluation")
    stop_when_optimal: bool = False
    # One intra-op thread: these small convolutions gain little from two, and on a shared CPU a
    # second OpenMP thread spin-waiting for a busy core made forward passes ~8x slower (measured).
    torch_threads: int | None = Field(default=1, ge=1, description="torch CPU threads (None: leave as is)")
    env: GridEnvConfig = GridEnvConfig()
    dcqn: DcqnConfig | None = None

    def network_config(self) -> DcqnConfig:
        """The DCQN config, with actions/goal-conditioning/resolution taken from ``env``."""
        base = self.dcqn if self.dcqn is not None else DcqnConfig()
        return base.replaced(
            num_actions=self.env.actions,
            goal_conditioned=self.env.goal_conditioned,
            image_size_px=self.env.observation_size_px,
        )


#: Named presets (``uasnav train --preset NAME``).
PRESETS: dict[str, TrainingConfig] = {
    # The paper: fixed goal, 4 actions, 200 episodes. Two updates per lockstep: on the default
    # world's look-alike residential tiles one update left seed 2 unconverged at 200 episodes;
    # with two, seeds 2 and 3 were optimal from episode 40 and 50 on (measured).
    "paper": TrainingConfig(updates_per_step=2),
    # Any start to any goal: hindsight relabelling, more envs and episodes.
    "goal-conditioned": TrainingConfig(
        episodes=3000,
        num_envs=16,
        updates_per_step=2,
        batch_size=256,
        learning_rate=5e-4,
        target_update_interval=200,
        epsilon=EpsilonSchedule(start=1.0, end=0.05, decay_episodes=2000),
        relabel=RelabelSpec(reached_fraction=0.2, random_fraction=0.3),
        eval_interval_episodes=500,
        env=GridEnvConfig(goal=None, goal_conditioned=True),
    ),
}


@dataclass(frozen=True)
class EpisodeRecord:
    """One finished training episode."""

    episode: int
    reward: float
    steps: int
    optimal_steps: int
    success: bool
    collisions: int
    epsilon: float
    env_steps: int
    wall_s: float


@dataclass(frozen=True)
class EvalRecord:
    """A periodic greedy evaluation during training."""

    episode: int
    success_rate: float
    mean_steps_over_optimal: float
    optimal: bool
    wall_s: float


@dataclass
class TrainingResult:
    net: Dcqn
    config: TrainingConfig
    episodes: list[EpisodeRecord] = field(default_factory=list)
    evaluations: list[EvalRecord] = field(default_factory=list)
    converged_episode: int | None = None
    wall_time_s: float = 0.0
    env_steps: int = 0
    updates: int = 0
    final: EvaluationReport | None = None
    #: ``[N, A]``: the (landmark, action) pairs taken during training (the replay holds them)
    tried: npt.NDArray[np.bool_] | None = None
    #: ``[N]``: the landmarks an episode can be at and leave (not blocked, not the fixed goal)
    leavable: npt.NDArray[np.bool_] | None = None

    @property
    def untried_actions(self) -> int:
        """(landmark, action) pairs never taken at a landmark an episode can leave."""
        if self.tried is None or self.leavable is None:
            return 0
        return int((~self.tried[self.leavable]).sum())

    def summary(self) -> dict[str, Any]:
        final = self.final.summary() if self.final is not None else {}
        return {
            "episodes": len(self.episodes),
            "converged_episode": self.converged_episode,
            "wall_time_s": self.wall_time_s,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "untried_actions": self.untried_actions,
            "final": final,
        }


def evaluation_pairs(
    grid: LandmarkGrid,
    env_config: GridEnvConfig,
    blocked: npt.NDArray[np.bool_],
    *,
    limit: int | None,
    seed: int,
) -> list[tuple[int, int]]:
    """All (start, goal) pairs of the task (fixed goal: every start), or a seeded sample of ``limit``."""
    goals = None if env_config.goal is None else [grid.landmark(env_config.goal).index]
    pairs = all_pairs(grid, goals, blocked)
    if limit is not None and len(pairs) > limit:
        rng = np.random.default_rng(np.random.SeedSequence(seed))
        chosen = rng.choice(len(pairs), size=limit, replace=False)
        pairs = [pairs[i] for i in sorted(chosen)]
    return pairs


def greedy_action_table(net: Dcqn, images: torch.Tensor) -> npt.NDArray[np.int64]:
    """``[N]`` (fixed goal) or ``[N_goal, N]`` greedy actions of ``net`` over ``images [N, 3, H, W]``."""
    was_training = net.training
    net.eval()
    table = net.q_table(images).argmax(dim=-1).numpy()
    net.train(was_training)
    return np.asarray(table, dtype=np.int64)


def _stack_observations(
    observations: list[Any], goal_conditioned: bool
) -> tuple[torch.Tensor, torch.Tensor | None]:
    if goal_conditioned:
        obs = images_to_tensor(np.stack([o["observation"] for o in observations]))
        goal = images_to_tensor(np.stack([o["goal"] for o in observations]))
        return obs, goal
    return images_to_tensor(np.stack(observations)), None


def train(
    grid: LandmarkGrid,
    images: LandmarkImages | npt.NDArray[np.uint8],
    config: TrainingConfig | None = None,
    *,
    init_net: Dcqn | None = None,
    log_dir: Path | None = None,
    progress: bool = False,
    on_episode: Callable[[EpisodeRecord], None] | None = None,
) -> TrainingResult:
    """Train a DCQN on ``grid`` with landmark observations ``images`` (``[N, H, W, 3]`` uint8).

    ``init_net`` continues from a trained network (retraining after the map changed).
    ``log_dir`` receives TensorBoard event files. Returns the trained network, the episode and
    evaluation history, the first episode at which the greedy policy was optimal from every
    evaluated start (``converged_episode``) and a final evaluation over all pairs.
    """
    cfg = config if config is not None else TrainingConfig()
    env_cfg = cfg.env
    if env_cfg.random_no_fly:
        raise ConfigError(
            "training with random_no_fly is not supported (no-fly cells are not observed, so a "
            "changing map is learnt by retraining): set env.no_fly instead"
        )
    images_rgb = images.images_rgb if isinstance(images, LandmarkImages) else images
    net_cfg = cfg.network_config()
    if init_net is not None and init_net.config != net_cfg:
        raise ConfigError(f"init_net has config {init_net.config}, this run needs {net_cfg}")
    seeds = np.random.SeedSequence(cfg.seed).spawn(4)
    torch_seed = int(seeds[0].generate_state(1)[0])
    replay_rng = np.random.default_rng(seeds[2])
    explore_rng = np.random.default_rng(seeds[3])
    env_seeds = [int(s.generate_state(1)[0]) for s in seeds[1].spawn(cfg.num_envs)]

    previous_threads = torch.get_num_threads()
    if cfg.torch_threads is not None:
        torch.set_num_threads(cfg.torch_threads)
    # Fork the global torch RNG so that seeding the initialisation has no side effect outside.
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(torch_seed)
        net = Dcqn(net_cfg)
        if init_net is not None:
            net.load_state_dict(init_net.state_dict(), strict=True)
        target = Dcqn(net_cfg)
        target.load_state_dict(net.state_dict(), strict=True)
        target.eval()
        try:
            result = _train_loop(
                cfg,
                grid,
                images_rgb,
                net,
                target,
                env_seeds,
                replay_rng,
                explore_rng,
                log_dir,
                progress,
                on_episode,
            )
        finally:
            torch.set_num_threads(previous_threads)
    return result


def _train_loop(
    cfg: TrainingConfig,
    grid: LandmarkGrid,
    images_rgb: npt.NDArray[np.uint8],
    net: Dcqn,
    target: Dcqn,
    env_seeds: list[int],
    replay_rng: np.random.Generator,
    explore_rng: np.random.Generator,
    log_dir: Path | None,
    progress: bool,
    on_episode: Callable[[EpisodeRecord], None] | None,
) -> TrainingResult:
    env_cfg = cfg.env
    goal_conditioned = env_cfg.goal_conditioned
    envs = [GridEnv(grid, images_rgb, env_cfg) for _ in range(cfg.num_envs)]
    images = images_to_tensor(images_rgb)
    blocked = blocked_mask(grid, env_cfg.no_fly)
    eval_pairs = evaluation_pairs(grid, env_cfg, blocked, limit=cfg.eval_pairs, seed=cfg.seed)
    replay = ReplayBuffer(cfg.replay_capacity, grid.size)
    optimizer = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, foreach=True)
    relabel = cfg.relabel if goal_conditioned else None
    effects = env_cfg.image_effects
    augment = None
    if effects is not None and not effects.is_identity:
        perturb = image_effects_perturber(effects)

        def augment(ids: torch.Tensor) -> torch.Tensor:
            # Fresh perturbations of the batch's tiles each update (data augmentation).
            return images_to_tensor(np.stack([perturb(images_rgb[i], replay_rng) for i in ids.tolist()]))

    writer = None
    if log_dir is not None:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(log_dir=str(log_dir))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.episodes, desc="train", unit="episode")

    result = TrainingResult(net=net, config=cfg)
    t0 = time.monotonic()
    observations: list[Any] = []
    infos: list[dict[str, Any]] = []
    for env, seed in zip(envs, env_seeds, strict=True):
        obs, info = env.reset(seed=seed)
        observations.append(obs)
        infos.append(info)
    episode_reward = np.zeros(cfg.num_envs)
    episode_collisions = np.zeros(cfg.num_envs, dtype=np.int64)
    target_embeddings = target.embed(images).detach()
    episodes_done = 0
    tried = np.zeros((grid.size, env_cfg.actions), dtype=bool)  # (landmark, action) taken so far
    while episodes_done < cfg.episodes:
        epsilon = cfg.epsilon.value(episodes_done)
        with torch.no_grad():
            obs_t, goal_t = _stack_observations(observations, goal_conditioned)
            greedy = net(obs_t, goal_t).argmax(dim=1).numpy()
        explore = explore_rng.random(cfg.num_envs) < epsilon
        actions = np.where(explore, explore_rng.integers(0, env_cfg.actions, size=cfg.num_envs), greedy)
        cells = np.array([i["landmark_index"] for i in infos], dtype=np.int64)
        if cfg.untried_first:
            actions = untried_first(actions, cells, tried, explore_rng)
        tried[cells, actions] = True
        goals = np.array([i["goal_index"] for i in infos], dtype=np.int64)
        next_cells = np.empty(cfg.num_envs, dtype=np.int64)
        collided = np.zeros(cfg.num_envs, dtype=bool)
        for k, env in enumerate(envs):
            obs, reward, terminated, truncated, info = env.step(int(actions[k]))
            next_cells[k] = info["landmark_index"]
            collided[k] = info["collided"]
            episode_reward[k] += reward
            episode_collisions[k] += int(info["collided"])
            result.env_steps += 1
            stopping = cfg.stop_when_optimal and result.converged_episode is not None
            if (terminated or truncated) and episodes_done < cfg.episodes and not stopping:
                record = EpisodeRecord(
                    episode=episodes_done,
                    reward=float(episode_reward[k]),
                    steps=int(info["steps"]),
                    optimal_steps=int(info["optimal_steps"]),
                    success=bool(terminated),
                    collisions=int(episode_collisions[k]),
                    epsilon=epsilon,
                    env_steps=result.env_steps,
                    wall_s=time.monotonic() - t0,
                )
                result.episodes.append(record)
                episodes_done += 1
                if writer is not None:
                    writer.add_scalar("episode/reward", record.reward, record.episode)
                    writer.add_scalar(
                        "episode/steps_over_optimal", record.steps / record.optimal_steps, record.episode
                    )
                    writer.add_scalar("episode/success", float(record.success), record.episode)
                    writer.add_scalar("episode/epsilon", epsilon, record.episode)
                if bar is not None:
                    bar.update(1)
                if on_episode is not None:
                    on_episode(record)
                episode_reward[k] = 0.0
                episode_collisions[k] = 0
                obs, info = env.reset()
                if episodes_done % cfg.eval_interval_episodes == 0:
                    _periodic_eval(
                        result, net, images, grid, env_cfg, eval_pairs, blocked, episodes_done, t0, writer
                    )
            observations[k] = obs
            infos[k] = info
        replay.add(cells, goals, actions.astype(np.int64), next_cells, collided)
        if cfg.stop_when_optimal and result.converged_episode is not None:
            break  # before any further update: the network returned is the one evaluated optimal
        if len(replay) >= cfg.learning_starts:
            for _ in range(cfg.updates_per_step):
                loss = _update(
                    cfg,
                    net,
                    target_embeddings,
                    target,
                    optimizer,
                    replay,
                    images,
                    replay_rng,
                    relabel,
                    augment,
                )
                result.updates += 1
                if result.updates % cfg.target_update_interval == 0:
                    target.load_state_dict(net.state_dict(), strict=True)
                    with torch.no_grad():
                        target_embeddings = target.embed(images)
                if writer is not None and result.updates % 50 == 0:
                    writer.add_scalar("train/loss", loss, result.updates)
    if bar is not None:
        bar.close()
    result.wall_time_s = time.monotonic() - t0
    result.tried = tried
    result.leavable = ~blocked
    if env_cfg.goal is not None:
        result.leavable[grid.landmark(env_cfg.goal).index] = False
    final_pairs = evaluation_pairs(grid, env_cfg, blocked, limit=None, seed=cfg.seed)
    result.final = rollout_actions_table(
        grid,
        env_cfg.directions,
        greedy_action_table(net, images),
        final_pairs,
        blocked=blocked,
        max_steps=env_cfg.max_episode_steps,
    )
    if writer is not None:
        for key, value in result.final.summary().items():
            writer.add_scalar(f"final/{key}", float(value), len(result.episodes))
        writer.close()
    logger.info(
        "trained %d episodes in %.1f s: %s", len(result.episodes), result.wall_time_s, result.final.summary()
    )
    return result


def _periodic_eval(
    result: TrainingResult,
    net: Dcqn,
    images: torch.Tensor,
    grid: LandmarkGrid,
    env_cfg: GridEnvConfig,
    pairs: list[tuple[int, int]],
    blocked: npt.NDArray[np.bool_],
    episodes_done: int,
    t0: float,
    writer: Any,
) -> None:
    report = rollout_actions_table(
        grid,
        env_cfg.directions,
        greedy_action_table(net, images),
        pairs,
        blocked=blocked,
        max_steps=env_cfg.max_episode_steps,
    )
    record = EvalRecord(
        episode=episodes_done,
        success_rate=report.success_rate,
        mean_steps_over_optimal=report.mean_steps_over_optimal,
        optimal=report.is_optimal,
        wall_s=time.monotonic() - t0,
    )
    result.evaluations.append(record)
    if record.optimal and result.converged_episode is None:
        result.converged_episode = episodes_done
    if not record.optimal:
        # Converged means optimal from this point on; a later relapse resets it.
        result.converged_episode = None
    if writer is not None:
        writer.add_scalar("eval/success_rate", record.success_rate, episodes_done)
        if not math.isnan(record.mean_steps_over_optimal):
            writer.add_scalar("eval/steps_over_optimal", record.mean_steps_over_optimal, episodes_done)
    logger.debug("eval at episode %d: %s", episodes_done, record)


def _update(
    cfg: TrainingConfig,
    net: Dcqn,
    target_embeddings: torch.Tensor,
    target: Dcqn,
    optimizer: torch.optim.Optimizer,
    replay: ReplayBuffer,
    images: torch.Tensor,
    rng: np.random.Generator,
    relabel: RelabelSpec | None,
    augment: Callable[[torch.Tensor], torch.Tensor] | None = None,
) -> float:
    batch = replay.sample(cfg.batch_size, rng, cfg.env.rewards, relabel)
    cell = torch.from_numpy(batch.cell)
    next_cell = torch.from_numpy(batch.next_cell)
    goal = torch.from_numpy(batch.goal)
    ids = torch.cat([cell, next_cell, goal]) if cfg.env.goal_conditioned else torch.cat([cell, next_cell])
    unique, inverse = torch.unique(ids, return_inverse=True)
    b = len(batch.cell)
    batch_images = images[unique] if augment is None else augment(unique)
    embeddings = net.embed(batch_images)  # [U, D], U <= N distinct landmarks in the batch
    e_cell, e_next = embeddings[inverse[:b]], embeddings[inverse[b : 2 * b]]
    e_goal = embeddings[inverse[2 * b :]] if cfg.env.goal_conditioned else None
    q = net.q_from_embeddings(e_cell, e_goal).gather(1, torch.from_numpy(batch.action)[:, None])[:, 0]
    with torch.no_grad():
        e_goal_detached = None if e_goal is None else e_goal.detach()
        best_next = net.q_from_embeddings(e_next.detach(), e_goal_detached).argmax(dim=1, keepdim=True)
        t_goal = target_embeddings[goal] if cfg.env.goal_conditioned else None
        q_next = target.q_from_embeddings(target_embeddings[next_cell], t_goal).gather(1, best_next)[:, 0]
        not_done = 1.0 - torch.from_numpy(batch.terminated.astype(np.float32))
        y = cfg.reward_scale * torch.from_numpy(batch.reward) + cfg.gamma * not_done * q_next
    loss = nn.functional.smooth_l1_loss(q, y)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    nn.utils.clip_grad_norm_(net.parameters(), cfg.max_grad_norm)
    optimizer.step()
    return float(loss.detach())


def plot_training_curves(path: Path, result: TrainingResult, *, window: int = 10) -> Path:
    """PNG: episode reward (the paper's Figure 4) and steps / optimal, with greedy evaluations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    episodes = np.array([r.episode for r in result.episodes])
    rewards = np.array([r.reward for r in result.episodes])
    ratios = np.array([r.steps / r.optimal_steps for r in result.episodes])
    success = np.array([r.success for r in result.episodes])
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    top.plot(episodes, rewards, color="tab:blue", alpha=0.35, linewidth=0.8, label="episode reward")
    if len(rewards) >= window:
        smooth = np.convolve(rewards, np.ones(window) / window, mode="valid")
        top.plot(episodes[window - 1 :], smooth, color="tab:blue", label=f"mean of {window}")
    top.set_ylabel("episode reward")
    top.legend(loc="lower right")
    top.grid(alpha=0.3)
    bottom.semilogy(
        episodes[success],
        ratios[success],
        ".",
        color="tab:green",
        markersize=3,
        label="training episode (reached)",
    )
    bottom.semilogy(
        episodes[~success],
        ratios[~success],
        "x",
        color="tab:red",
        markersize=3,
        label="training episode (time limit)",
    )
    if result.evaluations:
        ev_ep = [e.episode for e in result.evaluations]
        ev_ratio = [e.mean_steps_over_optimal if e.success_rate > 0 else np.nan for e in result.evaluations]
        bottom.semilogy(
            ev_ep, ev_ratio, "-o", color="black", markersize=3, label="greedy eval: mean steps/optimal"
        )
        ax2 = bottom.twinx()
        ax2.plot(
            ev_ep,
            [e.success_rate for e in result.evaluations],
            "--",
            color="tab:purple",
            label="greedy eval: success",
        )
        ax2.set_ylim(-0.02, 1.02)
        ax2.set_ylabel("greedy success rate")
    if result.converged_episode is not None:
        for axes in (top, bottom):
            axes.axvline(result.converged_episode, color="gray", linestyle=":")
    bottom.axhline(1.0, color="gray", linewidth=0.8)
    bottom.set_xlabel("episode")
    bottom.set_ylabel("steps / optimal")
    bottom.legend(loc="upper right", fontsize=8)
    bottom.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


__all__ = [
    "PRESETS",
    "EpisodeRecord",
    "EpsilonSchedule",
    "EvalRecord",
    "TrainingConfig",
    "TrainingResult",
    "evaluation_pairs",
    "greedy_action_table",
    "plot_training_curves",
    "train",
]
