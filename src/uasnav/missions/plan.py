"""A mission spec resolved once: its world folder, the loaded world, start and goal landmarks, the
policy's action set and the optimal path the flight is measured against.

Every mission entry point (``uasnav mission run``, sweeps, ``uasnav fly``, the simulator
process) starts from :func:`resolve_plan`, so a missing world or a landmark outside the grid
fails once, before anything starts, with the mission's name in the message.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uasnav.agent.shortest_path import ShortestPath, shortest_path
from uasnav.errors import ConfigError, UasnavError
from uasnav.missions.spec import MissionSpec
from uasnav.world.folder import World
from uasnav.world.grid import ALL_DIRECTIONS, CARDINAL_DIRECTIONS, Direction, Landmark, LandmarkGrid


@dataclass(frozen=True)
class MissionPlan:
    """A :class:`~uasnav.missions.spec.MissionSpec` with everything it names looked up."""

    spec: MissionSpec
    world_dir: Path
    world: World
    start: Landmark
    goal: Landmark
    #: the policy's moves (the paper's 4, or 8 with the diagonals)
    directions: tuple[Direction, ...]
    #: the optimal path for those moves (None when the goal is unreachable)
    optimum: ShortestPath | None

    @property
    def grid(self) -> LandmarkGrid:
        return self.world.grid

    @property
    def optimal_visits(self) -> int | None:
        """Landmarks an optimal flight visits, the start included (the progress bar's total)."""
        return None if self.optimum is None else self.optimum.steps + 1


def mission_world_overrides(spec: MissionSpec) -> dict[str, Any]:
    """The world-preset overrides a mission implies: its own, and only its reference epoch built.

    One cached world then serves every flight condition of a sweep: the simulator renders a
    flight condition's ground on demand from the layout.
    """
    return {
        **spec.world_overrides,
        "conditions": [spec.reference_condition],
        "reference_condition": spec.reference_condition,
    }


def mission_world_dir(spec: MissionSpec, *, progress: bool = False) -> Path:
    """The mission's world folder: its ``world`` folder, or its preset built into the cache."""
    from uasnav.world.cache import resolve_world

    folder = Path(spec.world).expanduser()
    if folder.is_dir():
        return resolve_world(folder)
    return resolve_world(
        spec.world,
        mission_world_overrides(spec),
        progress=progress,
        source=f"mission {spec.name!r} world",
    )


def _landmark(grid: LandmarkGrid, spec: MissionSpec, key: str) -> Landmark:
    try:
        return grid.landmark(getattr(spec, key))
    except ConfigError as error:
        raise ConfigError(f"mission {spec.name!r}: {key}: {error}") from None


def check_mission_inputs(spec: MissionSpec) -> LandmarkGrid:
    """Refuse, in well under a second and before anything is built, what :func:`resolve_plan` would.

    The world (a folder that exists, or a preset whose ``world_overrides`` validate against its
    :class:`~uasnav.world.spec.WorldSpec`), start and goal inside its grid, and a given policy
    checkpoint that exists. Raises :class:`~uasnav.errors.ConfigError` naming the mission and
    the value (the CLI: one line, exit 2); returns the grid.
    """
    from uasnav.world.cache import preset_spec
    from uasnav.world.folder import load_world
    from uasnav.world.spec import preset_names

    folder = Path(spec.world).expanduser()
    if folder.is_dir():
        if spec.world_overrides:
            raise ConfigError(
                f"mission {spec.name!r}: world {spec.world!r} is a built folder; world_overrides apply "
                f"to presets only (got {spec.world_overrides})"
            )
        try:
            grid = load_world(folder).grid
        except UasnavError as error:
            raise ConfigError(f"mission {spec.name!r}: world {spec.world!r}: {error}") from None
    elif spec.world in preset_names():
        world_spec = preset_spec(
            spec.world, mission_world_overrides(spec), source=f"mission {spec.name!r} world_overrides"
        )
        grid = world_spec.grid.grid()
    else:
        raise ConfigError(
            f"mission {spec.name!r}: world {spec.world!r} is neither a world folder (no such folder) nor a "
            f"preset ({', '.join(preset_names())})"
        )
    for key in ("start", "goal"):
        _landmark(grid, spec, key)
    checkpoint = spec.policy.checkpoint
    if spec.policy.kind == "dcqn" and checkpoint is not None and not Path(checkpoint).expanduser().exists():
        raise ConfigError(
            f"mission {spec.name!r}: policy.checkpoint {checkpoint!r} does not exist; give a trained "
            "checkpoint, or leave policy.checkpoint out to use (or train) the cached one"
        )
    return grid


def resolve_plan(spec: MissionSpec, *, progress: bool = False) -> MissionPlan:
    """Find (or build) the mission's world and look up what the spec names in it."""
    from uasnav.world.folder import load_world

    check_mission_inputs(spec)
    world_dir = mission_world_dir(spec, progress=progress)
    world = load_world(world_dir)
    start = _landmark(world.grid, spec, "start")
    goal = _landmark(world.grid, spec, "goal")
    directions = CARDINAL_DIRECTIONS if spec.policy.actions == 4 else ALL_DIRECTIONS
    return MissionPlan(
        spec=spec,
        world_dir=world_dir,
        world=world,
        start=start,
        goal=goal,
        directions=directions,
        optimum=shortest_path(world.grid, start.index, goal.index, directions=directions),
    )


__all__ = [
    "MissionPlan",
    "check_mission_inputs",
    "mission_world_dir",
    "mission_world_overrides",
    "resolve_plan",
]
