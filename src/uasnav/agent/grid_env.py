"""The paper's UASNAV environment as a Gymnasium env (``uasnav/Grid-v0``).

State: the landmark the vehicle is over. Observation: that landmark's reference tile, uint8
``[H, W, 3]`` RGB (default 64x48), or, goal-conditioned, a Dict ``{"observation", "goal"}`` of
two such tiles. Actions: ``Discrete(4)`` = N, S, E, W (the paper: forward, backward, right,
left of a north-oriented vehicle), or ``Discrete(8)`` adding NE, NW, SE, SW.

Rewards (the paper), each term reported in ``info["reward_terms"]`` and summing to the reward:
``goal`` +0.1 on reaching the goal, ``collision`` -0.001 for a move that would leave the grid or
enter a no-fly cell (the agent stays where it is), ``step`` -0.0001 on every step.
``terminated`` at the goal; ``truncated`` when ``max_episode_steps`` is reached (the env counts
its own steps so the time limit holds without a wrapper). No-fly cells may change between
episodes: ``reset(options={"no_fly": [...]})`` for one episode, ``random_no_fly`` cells drawn
at each reset, or :meth:`GridEnv.set_no_fly` for all later episodes. Randomness comes only
from ``self.np_random``.

The dynamics are the tables of :func:`uasnav.agent.shortest_path.transition_table`, the same
ones the vectorised trainer steps, so the trainer and this env cannot disagree.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from pydantic import Field, field_validator

from uasnav.agent.landmark_images import DEFAULT_SIZE_PX, LandmarkImages, synthetic_landmarks, validate_images
from uasnav.agent.shortest_path import UNREACHABLE, blocked_mask, distance_field, transition_table
from uasnav.config import FrozenModel
from uasnav.errors import ConfigError
from uasnav.perturbation import ImageEffects
from uasnav.world.grid import ALL_DIRECTIONS, CARDINAL_DIRECTIONS, Direction, LandmarkGrid

ENV_ID = "uasnav/Grid-v0"

#: Perturbs one observation: (image_rgb [H, W, 3] uint8, rng) -> image_rgb of the same shape.
ObservationPerturber = Callable[[npt.NDArray[np.uint8], np.random.Generator], npt.NDArray[np.uint8]]


class RewardSpec(FrozenModel):
    """The paper's reward terms (dimensionless)."""

    goal: float = 0.1
    collision: float = -0.001
    step: float = -0.0001


class GridEnvConfig(FrozenModel):
    """How the environment is set up. ``None`` start/goal = sampled at each reset."""

    actions: Literal[4, 8] = 4
    goal: int | str | None = "r0c0"
    start: int | str | None = None
    goal_conditioned: bool = False
    max_episode_steps: int = Field(default=100, ge=1)
    rewards: RewardSpec = RewardSpec()
    no_fly: tuple[int | str, ...] = ()
    random_no_fly: int = Field(default=0, ge=0, description="extra no-fly cells drawn at each reset")
    observation_size_px: tuple[int, int] = DEFAULT_SIZE_PX
    #: Training-time image perturbation (the image half of the shared Perturbation spec),
    #: applied afresh to every observation with the env's RNG.
    image_effects: ImageEffects | None = None

    @field_validator("observation_size_px")
    @classmethod
    def _positive_size(cls, value: tuple[int, int]) -> tuple[int, int]:
        if value[0] < 8 or value[1] < 8:
            raise ValueError(f"observation_size_px (width, height) must be at least 8 x 8, got {value}")
        return value

    @property
    def directions(self) -> tuple[Direction, ...]:
        return CARDINAL_DIRECTIONS if self.actions == 4 else ALL_DIRECTIONS


@dataclass(frozen=True)
class RewardTerms:
    """One step's reward, split by cause; ``total`` is their sum."""

    goal: float
    collision: float
    step: float

    @property
    def total(self) -> float:
        return self.goal + self.collision + self.step

    def as_dict(self) -> dict[str, float]:
        return {"goal": self.goal, "collision": self.collision, "step": self.step}


def reward_terms(spec: RewardSpec, *, reached_goal: bool, collided: bool) -> RewardTerms:
    """The paper's reward for one step (pure)."""
    return RewardTerms(
        goal=spec.goal if reached_goal else 0.0,
        collision=spec.collision if collided else 0.0,
        step=spec.step,
    )


def rewards_batch(
    spec: RewardSpec, reached_goal: npt.NDArray[np.bool_], collided: npt.NDArray[np.bool_]
) -> npt.NDArray[np.float32]:
    """Vectorised :func:`reward_terms` total: ``[B]`` float32 from ``[B]`` bool flags."""
    return (
        np.where(reached_goal, spec.goal, 0.0) + np.where(collided, spec.collision, 0.0) + spec.step
    ).astype(np.float32)


class GridEnv(gym.Env[Any, np.int64]):
    """UASNAV landmark-grid navigation (see module docstring).

    Args:
        grid: the landmark grid (default: the paper's 10 x 10, 40 m x 30 m).
        observations_rgb: ``[N, H, W, 3]`` uint8 tiles in landmark-index order, already at the
            env's resolution; default: :func:`synthetic_landmarks` at ``observation_size_px``.
        config: :class:`GridEnvConfig` (or keyword overrides via ``**config_changes``).
        perturb: optional training-time image perturbation applied to each observation.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 - gymnasium declares it so

    def __init__(
        self,
        grid: LandmarkGrid | None = None,
        observations_rgb: npt.NDArray[np.uint8] | LandmarkImages | None = None,
        config: GridEnvConfig | None = None,
        *,
        render_mode: str | None = None,
        perturb: ObservationPerturber | None = None,
        **config_changes: Any,
    ) -> None:
        super().__init__()
        base = config if config is not None else GridEnvConfig()
        self.config = base.replaced(**config_changes) if config_changes else base
        self.grid = grid if grid is not None else LandmarkGrid()
        if observations_rgb is None:
            observations_rgb = synthetic_landmarks(self.grid, size_px=self.config.observation_size_px)
        if isinstance(observations_rgb, LandmarkImages):
            self.landmark_images: LandmarkImages | None = observations_rgb
            observations_rgb = observations_rgb.images_rgb
        else:
            self.landmark_images = None
        self.observations_rgb = validate_images(self.grid, observations_rgb)
        height, width = self.observations_rgb.shape[1:3]
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"render_mode {render_mode!r} is not supported; use one of {self.metadata['render_modes']}"
            )
        self.render_mode = render_mode
        if (
            perturb is None
            and self.config.image_effects is not None
            and not self.config.image_effects.is_identity
        ):
            perturb = image_effects_perturber(self.config.image_effects)
        self.perturb = perturb
        self.directions = self.config.directions
        self.action_space = gym.spaces.Discrete(len(self.directions))
        image_space = gym.spaces.Box(0, 255, shape=(height, width, 3), dtype=np.uint8)
        if self.config.goal_conditioned:
            self.observation_space = gym.spaces.Dict({"observation": image_space, "goal": image_space})
        else:
            self.observation_space = image_space
        self._fixed_goal = None if self.config.goal is None else self.grid.landmark(self.config.goal).index
        self._fixed_start = None if self.config.start is None else self.grid.landmark(self.config.start).index
        if self._fixed_goal is None and not self.config.goal_conditioned:
            raise ConfigError(
                "goal=None samples a goal each episode, which the agent cannot see without "
                "goal_conditioned=True: set a fixed goal (e.g. 'r0c0') or goal_conditioned=True"
            )
        self._base_no_fly = blocked_mask(self.grid, self.config.no_fly)
        self._check_not_blocked(self._base_no_fly)
        self._cell = 0
        self._goal = 0 if self._fixed_goal is None else self._fixed_goal
        self._blocked = self._base_no_fly.copy()
        self._next_cell, self._collided = transition_table(self.grid, self.directions, self._blocked)
        self._steps = 0
        self._optimal_steps = 0
        self._needs_reset = True

    @classmethod
    def from_world(
        cls, world: Any, config: GridEnvConfig | None = None, *, condition: Any = None, **kwargs: Any
    ) -> GridEnv:
        """An env over a ``uasnav.world.World``'s grid and matching tiles (downsampled)."""
        from uasnav.agent.landmark_images import from_world

        cfg = config if config is not None else GridEnvConfig()
        images = from_world(world, cfg.observation_size_px, condition=condition)
        return cls(world.grid, images, cfg, **kwargs)

    # -- state -------------------------------------------------------------------------------

    @property
    def landmark_index(self) -> int:
        return self._cell

    @property
    def goal_index(self) -> int:
        return self._goal

    @property
    def no_fly_mask(self) -> npt.NDArray[np.bool_]:
        """``[N]`` bool: the no-fly cells of the current episode (read-only copy)."""
        return self._blocked.copy()

    def set_no_fly(self, cells: Iterable[int | str]) -> None:
        """Replace the configured no-fly cells for all later episodes (the map changed)."""
        mask = blocked_mask(self.grid, cells)
        self._check_not_blocked(mask)
        self._base_no_fly = mask

    def _check_not_blocked(self, mask: npt.NDArray[np.bool_]) -> None:
        for name, cell in (("goal", self._fixed_goal), ("start", self._fixed_start)):
            if cell is not None and mask[cell]:
                raise ConfigError(f"the fixed {name} {self.grid.landmark(cell).id} is a no-fly cell")

    # -- gymnasium API -----------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"start", "goal", "no_fly"}
        if unknown:
            raise ConfigError(f"unknown reset options {sorted(unknown)}; valid: 'start', 'goal', 'no_fly'")
        rng = self.np_random
        goal = self._pick("goal", options.get("goal"), self._fixed_goal)
        start_option = options.get("start")
        if "no_fly" in options:
            blocked = blocked_mask(self.grid, options["no_fly"])
        else:
            blocked = self._base_no_fly.copy()
        start = self._pick("start", start_option, self._fixed_start)
        for cell, name in ((goal, "goal"), (start, "start")):
            if cell is not None and blocked[cell]:
                raise ConfigError(f"the {name} {self.grid.landmark(cell).id} is a no-fly cell this episode")
        # Bounded rejection sampling: at most 1000 draws for a layout where start reaches goal.
        for _ in range(1000):
            mask = blocked.copy()
            goal_pool = np.flatnonzero(
                ~mask & (np.arange(self.grid.size) != (start if start is not None else -1))
            )
            goal_i = goal if goal is not None else int(rng.choice(goal_pool))
            if self.config.random_no_fly:
                free = np.flatnonzero(~mask)
                free = free[(free != goal_i) & (free != (start if start is not None else -1))]
                count = min(self.config.random_no_fly, max(free.size - 1, 0))
                mask[rng.choice(free, size=count, replace=False)] = True
            candidates = np.flatnonzero(~mask & (np.arange(self.grid.size) != goal_i))
            if candidates.size == 0:
                raise ConfigError("no free start cell: the goal is the only cell not blocked")
            start_i = start if start is not None else int(rng.choice(candidates))
            if start_i == goal_i:
                raise ConfigError(
                    f"start and goal are both {self.grid.landmark(goal_i).id}: give different cells"
                )
            steps = distance_field(self.grid, goal_i, self.directions, mask)
            if steps[start_i] != UNREACHABLE:
                break
            if goal is not None and start is not None and not self.config.random_no_fly:
                raise ConfigError(
                    f"goal {self.grid.landmark(goal_i).id} cannot be reached from "
                    f"{self.grid.landmark(start_i).id} with these no-fly cells"
                )
        else:
            raise ConfigError("could not draw a start, goal and no-fly layout with a path in 1000 tries")
        self._blocked = mask
        self._next_cell, self._collided = transition_table(self.grid, self.directions, mask)
        self._goal = goal_i
        self._cell = start_i
        self._steps = 0
        self._optimal_steps = int(steps[start_i])
        self._needs_reset = False
        info = self._info(RewardTerms(0.0, 0.0, 0.0), collided=False)
        return self._observation(), info

    def _pick(self, name: str, option: Any, fixed: int | None) -> int | None:
        if option is None:
            return fixed
        return self.grid.landmark(int(option) if isinstance(option, np.integer) else option).index

    def step(self, action: np.int64 | int) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise ConfigError("step() called before reset() or after the episode ended: call reset() first")
        if not self.action_space.contains(np.int64(action)):
            raise ConfigError(f"action {action!r} is not in Discrete({len(self.directions)})")
        a = int(action)
        collided = bool(self._collided[self._cell, a])
        self._cell = int(self._next_cell[self._cell, a])
        self._steps += 1
        reached = self._cell == self._goal
        terms = reward_terms(self.config.rewards, reached_goal=reached, collided=collided)
        terminated = reached
        truncated = (not terminated) and self._steps >= self.config.max_episode_steps
        self._needs_reset = terminated or truncated
        return self._observation(), terms.total, terminated, truncated, self._info(terms, collided=collided)

    def _image(self, cell: int) -> npt.NDArray[np.uint8]:
        image = self.observations_rgb[cell]
        if self.perturb is not None:
            image = np.asarray(self.perturb(image, self.np_random), dtype=np.uint8)
            if image.shape != self.observations_rgb.shape[1:]:
                raise ConfigError(
                    f"perturb returned shape {image.shape}, expected {self.observations_rgb.shape[1:]}"
                )
        else:
            image = image.copy()
        return image

    def _observation(self) -> Any:
        if self.config.goal_conditioned:
            return {"observation": self._image(self._cell), "goal": self._image(self._goal)}
        return self._image(self._cell)

    def _info(self, terms: RewardTerms, *, collided: bool) -> dict[str, Any]:
        return {
            "landmark_index": self._cell,
            "landmark_id": self.grid.landmark(self._cell).id,
            "goal_index": self._goal,
            "goal_id": self.grid.landmark(self._goal).id,
            "reward_terms": terms.as_dict(),
            "collided": collided,
            "steps": self._steps,
            "optimal_steps": self._optimal_steps,
        }

    def render(self) -> npt.NDArray[np.uint8] | None:  # type: ignore[override]
        """``rgb_array``: the grid as a map (tiles; no-fly dark, goal green frame, agent red)."""
        if self.render_mode is None:
            return None
        h, w = self.observations_rgb.shape[1:3]
        canvas = np.zeros((self.grid.rows * h, self.grid.cols * w, 3), dtype=np.uint8)
        for cell in range(self.grid.size):
            r, c = divmod(cell, self.grid.cols)
            tile = self.observations_rgb[cell].astype(np.float32)
            if self._blocked[cell]:
                tile *= 0.25
            canvas[r * h : (r + 1) * h, c * w : (c + 1) * w] = tile.astype(np.uint8)
        for cell, colour in ((self._goal, (0, 255, 0)), (self._cell, (255, 0, 0))):
            r, c = divmod(cell, self.grid.cols)
            block = canvas[r * h : (r + 1) * h, c * w : (c + 1) * w]
            block[:2], block[-2:], block[:, :2], block[:, -2:] = colour, colour, colour, colour
        return canvas


def image_effects_perturber(effects: ImageEffects) -> ObservationPerturber:
    """An :data:`ObservationPerturber` applying ``effects`` (``uasnav.image_effects``) to RGB tiles."""
    from uasnav.image_effects import apply_image_effects

    def perturb(image_rgb: npt.NDArray[np.uint8], rng: np.random.Generator) -> npt.NDArray[np.uint8]:
        return np.asarray(apply_image_effects(image_rgb, effects, rng, order="rgb"), dtype=np.uint8)

    return perturb


def make_grid_env(
    world: Any = None,
    *,
    grid: LandmarkGrid | None = None,
    observations_rgb: npt.NDArray[np.uint8] | LandmarkImages | None = None,
    config: GridEnvConfig | None = None,
    render_mode: str | None = None,
    **config_changes: Any,
) -> GridEnv:
    """Entry point of ``uasnav/Grid-v0``: ``gymnasium.make(ENV_ID, world="worlds/default", ...)``.

    ``world`` is a world folder (loaded with ``uasnav.world.load_world``) or a loaded World;
    without it the env uses ``grid`` (default 10 x 10) and synthetic tiles.
    """
    cfg = config if config is not None else GridEnvConfig()
    if config_changes:
        cfg = cfg.replaced(**config_changes)
    if world is not None:
        if isinstance(world, str) or hasattr(world, "__fspath__"):
            from uasnav.world import load_world  # type: ignore[attr-defined]

            world = load_world(world)
        return GridEnv.from_world(world, cfg, render_mode=render_mode)
    return GridEnv(grid, observations_rgb, cfg, render_mode=render_mode)


# Importing this module registers the environment, the Gymnasium 1.x way for third-party envs:
# ``import uasnav.agent.grid_env`` then ``gymnasium.make(ENV_ID)``, or in one step
# ``gymnasium.make("uasnav.agent.grid_env:uasnav/Grid-v0")``. The package ``uasnav.agent`` itself
# imports nothing, so the flying side never loads gymnasium.
if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="uasnav.agent.grid_env:make_grid_env")


__all__ = [
    "ENV_ID",
    "GridEnv",
    "GridEnvConfig",
    "ObservationPerturber",
    "RewardSpec",
    "RewardTerms",
    "image_effects_perturber",
    "make_grid_env",
    "reward_terms",
    "rewards_batch",
]
