"""From a mission spec to the agent's parts: world folder, policy, recogniser, navigator config.

Shared by the runners (``sitl``/``lockstep``) and ``uasnav fly``.

* **World**: ``world`` is a folder, or a preset name built once into the cache
  (``$UASNAV_CACHE/worlds/<name>-<hash>``, default ``~/.cache/uasnav``), keyed by the spec with
  the mission's ``world_overrides``. The build goes to a temporary folder renamed into place, so
  concurrent sweep workers never see half a world.
* **Policy**: ``oracle`` (grid shortest path) or ``dcqn``: the given checkpoint, or a cached one
  for (world, goal), trained on the fly (the paper's fixed-goal preset) when absent and allowed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import shutil
from pathlib import Path
from typing import Any

from uasnav.agent.navigator import Navigator, NavigatorConfig
from uasnav.agent.safety import Geofence, SafetyLimits
from uasnav.errors import CheckpointError, ConfigError
from uasnav.missions.spec import MissionSpec

_log = logging.getLogger(__name__)


def cache_root() -> Path:
    return Path(os.environ.get("UASNAV_CACHE", Path.home() / ".cache" / "uasnav")).expanduser()


def _world_spec(spec: MissionSpec) -> Any:
    from uasnav.config import apply_overrides, validate_mapping
    from uasnav.world.spec import WorldSpec, preset_data, preset_names

    if spec.world not in preset_names():
        raise ConfigError(
            f"mission {spec.name!r}: world {spec.world!r} is neither a world folder nor a preset "
            f"({', '.join(preset_names())})"
        )
    data = preset_data(spec.world)
    overrides = [f"{key}={json.dumps(value)}" for key, value in _flatten(spec.world_overrides)]
    data = apply_overrides(data, overrides)
    # Only the reference is built: one cached world serves every flight condition of a sweep
    # (the simulator renders a flight condition's ground on demand from the layout).
    data["conditions"] = [spec.reference_condition]
    data["reference_condition"] = spec.reference_condition
    return validate_mapping(WorldSpec, data, source=f"mission {spec.name!r} world")


def _flatten(mapping: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    items: list[tuple[str, Any]] = []
    for key, value in mapping.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            items.extend(_flatten(value, path + "."))
        else:
            items.append((path, value))
    return items


def ensure_world(spec: MissionSpec, *, progress: bool = False) -> Path:
    """The world folder of a mission (built into the cache on first use)."""
    from uasnav.world import build_world, load_world
    from uasnav.world.builder import stale_reason

    folder = Path(spec.world).expanduser()
    if folder.is_dir():
        return folder
    world_spec = _world_spec(spec)
    digest = hashlib.sha256(
        json.dumps(world_spec.model_dump(mode="json"), sort_keys=True).encode()
    ).hexdigest()[:12]
    target = cache_root() / "worlds" / f"{world_spec.name}-{digest}"
    if target.is_dir():
        reason: str | None
        try:
            cached = load_world(target)
            reason = stale_reason(cached, world_spec)
            if reason is None and cached.has_layout:
                cached.layout()  # a layout from an older uasnav fails here, not in the simulator
        except Exception as error:  # a broken cache entry is rebuilt, not trusted
            reason = str(error)
        if reason is None:
            return target
        _log.warning("rebuilding cached world %s (%s)", target, reason)
        shutil.rmtree(target, ignore_errors=True)
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.parent / f".{target.name}.{os.getpid()}.tmp"
    shutil.rmtree(temporary, ignore_errors=True)
    _log.info("building world %s into %s", world_spec.name, target)
    build_world(world_spec, temporary, overwrite=True, progress=progress)
    try:
        temporary.rename(target)
    except OSError:
        # Another worker finished first: use theirs.
        shutil.rmtree(temporary, ignore_errors=True)
    return target


def build_policy(spec: MissionSpec, world: Any, *, progress: bool = False) -> Any:
    """The mission's policy (``uasnav.agent.policy.Policy``), training a DCQN if needed and allowed."""
    from uasnav.agent.policy import DcqnPolicy, OraclePolicy
    from uasnav.world.grid import ALL_DIRECTIONS, CARDINAL_DIRECTIONS

    directions = CARDINAL_DIRECTIONS if spec.policy.actions == 4 else ALL_DIRECTIONS
    grid = world.grid
    if spec.policy.kind == "oracle":
        return OraclePolicy(grid, directions)
    from uasnav.agent.checkpoint import META_NAME, load_checkpoint, world_manifest_hash

    goal = grid.landmark(spec.goal)
    if spec.policy.checkpoint is not None:
        path = Path(spec.policy.checkpoint).expanduser()
    else:
        path = (
            cache_root()
            / "policies"
            / f"{world_manifest_hash(world)[:12]}-{goal.id}-a{spec.policy.actions}-s{spec.seed}"
        )
    if not (path / META_NAME).is_file() and not path.is_file():
        if not spec.policy.train_if_missing:
            raise CheckpointError(
                f"mission {spec.name!r}: no policy checkpoint at {path}; train one (`uasnav train --world ... "
                f"--goal {goal.id}`) or set policy.train_if_missing=true"
            )
        _train_policy(spec, world, path, progress=progress)
    checkpoint = load_checkpoint(path, world=world)
    fixed_goal = (
        None if checkpoint.config.env.goal_conditioned else grid.landmark(checkpoint.config.env.goal).index
    )
    if fixed_goal is not None and fixed_goal != goal.index:
        raise CheckpointError(
            f"checkpoint {path} was trained for goal {grid.landmark(fixed_goal).id}, the mission's goal is {goal.id}"
        )
    return DcqnPolicy(
        checkpoint.net, checkpoint.images_rgb, checkpoint.config.env.directions, fixed_goal=fixed_goal
    )


def _train_policy(spec: MissionSpec, world: Any, path: Path, *, progress: bool) -> None:
    from uasnav.agent.checkpoint import save_checkpoint
    from uasnav.agent.landmark_images import from_world
    from uasnav.agent.training import PRESETS, train

    goal = world.grid.landmark(spec.goal)
    config = PRESETS["paper"]
    config = config.replaced(
        # Measured (docs/policy.md): 8 actions need about 400 episodes where 4 need 200.
        episodes=config.episodes if spec.policy.actions == 4 else max(config.episodes, 400),
        seed=spec.seed,
        torch_threads=1,
        env=config.env.replaced(goal=goal.id, goal_conditioned=False, actions=spec.policy.actions),
    )
    images = from_world(world, config.env.observation_size_px)
    _log.info("training a DCQN for goal %s (%d episodes) into %s", goal.id, config.episodes, path)
    result = train(world.grid, images, config, progress=progress)
    summary = result.summary()
    if summary["final"]["success_rate"] < 1.0:
        _log.warning(
            "the trained policy reaches the goal from %.0f%% of starts",
            100 * summary["final"]["success_rate"],
        )
    temporary = path.parent / f".{path.name}.{os.getpid()}.tmp"
    save_checkpoint(temporary, result.net, config, world.grid, images, world=world, summary=summary)
    try:
        temporary.rename(path)
    except OSError:
        shutil.rmtree(temporary, ignore_errors=True)


def navigator_config(spec: MissionSpec, *, failsafe: str | None = None) -> NavigatorConfig:
    return NavigatorConfig(
        start_id=spec.start,
        goal_id=spec.goal,
        altitude_m=spec.altitude_m,
        cruise_speed_m_s=spec.cruise_speed_m_s,
        centering_gain_per_s=spec.centering_gain_per_s,
        arrival_radius_m=spec.arrival_radius_m,
        frame_rate_hz=spec.vision.frame_rate_hz,
        candidates=spec.vision.candidates,
        travel_factor=spec.lost.travel_factor,
        max_relocalisations=spec.lost.max_relocalisations,
        blank_frames_before_hold=spec.lost.blank_frames_before_hold,
        time_limit_s=spec.time_limit_s,
        failsafe=failsafe or spec.failsafe,
    )


def mission_recogniser(spec: MissionSpec, world: Any, vehicle: Any) -> Any:
    """The mission's recogniser, fed the vehicle's compass heading and, with the camera's field
    of view, each frame's ground sample distance from the altitude."""
    from uasnav.agent.vision_link import build_recogniser

    hfov_deg = spec.vision.camera_hfov_deg
    return build_recogniser(
        world,
        spec.vision.backend,
        heading_ned_rad=lambda: vehicle.telemetry().yaw_ned_rad,
        altitude_m=lambda: vehicle.telemetry().altitude_m,
        camera_hfov_rad=None if hfov_deg is None else math.radians(hfov_deg),
    )


def mission_navigator(
    spec: MissionSpec,
    grid: Any,
    policy: Any,
    *,
    vehicle: Any,
    frames: Any,
    recogniser: Any,
    failsafe: str | None = None,
    stop_requested: object = None,
) -> Navigator:
    """The navigator every mission flies (lockstep, SITL, a real drone)."""
    return Navigator(
        navigator_config(spec, failsafe=failsafe),
        vehicle=vehicle,
        frames=frames,
        recogniser=recogniser,
        policy=policy,
        grid=grid,
        safety=safety_limits(spec, grid),
        directions=policy.directions,
        stop_requested=stop_requested,
    )


def safety_limits(spec: MissionSpec, grid: Any) -> SafetyLimits:
    return SafetyLimits(
        geofence=Geofence.around_grid(grid, spec.safety.geofence_margin_m),
        max_speed_m_s=spec.safety.max_speed_m_s,
        max_altitude_m=spec.safety.max_altitude_m,
        min_altitude_m=spec.safety.min_altitude_m,
    )


__all__ = [
    "build_policy",
    "cache_root",
    "ensure_world",
    "mission_navigator",
    "mission_recogniser",
    "navigator_config",
    "safety_limits",
]
