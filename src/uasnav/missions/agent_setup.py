"""From a mission plan to the agent's parts: policy, recognizer, navigator and its safety caps.

Shared by every backend (lockstep, SITL, a real drone): the navigator is assembled here once.

* **Policy**: ``oracle`` (grid shortest path) or ``dcqn``: the given checkpoint (which must
  exist), or, when none is given, a cached one for (world, goal), trained on the fly (the paper's
  fixed-goal preset) when absent and allowed. A DCQN policy that does not reach the goal from
  every start of the mission's grid is refused (:func:`policy_refusal`): it is not flown, and a
  freshly trained one is not cached.
* **Recognizer**: the mission's vision preset, fed the vehicle's compass heading and, with the
  camera's field of view, each frame's ground sample distance from the altitude.
* **Evidence fusion** (``vision.fusion``, on by default): the Bayes filter over the grid whose
  belief the navigator's landmark decisions rest on; off, each frame decides alone.
* **Threads**: :func:`agent_threads` sets the recogniser's libraries to the measured counts in
  the process that runs the navigator (every backend runs it in the mission's own process).
"""

from __future__ import annotations

import logging
import math
import os
import shutil
from pathlib import Path
from typing import Any, Literal

from uasnav.agent.navigation_log import AgentFailsafe
from uasnav.agent.navigator import NavigationObserver, Navigator, NavigatorConfig, StopRequest
from uasnav.agent.safety import Geofence, SafetyLimits
from uasnav.agent.sighting import DirectionPolicy, SightingRecognizer
from uasnav.agent.vision_link import FrameFusion, VisionRecognizer
from uasnav.errors import CheckpointError
from uasnav.link.frame_source import FrameSource
from uasnav.link.vehicle import Vehicle
from uasnav.missions.plan import MissionPlan
from uasnav.missions.spec import MissionSpec
from uasnav.world.cache import cache_root
from uasnav.world.grid import LandmarkGrid

_log = logging.getLogger(__name__)

#: what an operator's stop (SIGINT, SIGTERM) does to the navigator (NavigatorConfig.on_stop)
StopAction = Literal["failsafe", "abort"]


def build_policy(plan: MissionPlan, *, progress: bool = False) -> Any:
    """The mission's policy (``uasnav.agent.policy.Policy``), training a DCQN if needed and allowed."""
    from uasnav.agent.policy import OraclePolicy

    spec, world, grid, goal = plan.spec, plan.world, plan.grid, plan.goal
    if spec.policy.kind == "oracle":
        return OraclePolicy(grid, plan.directions)
    from uasnav.agent.checkpoint import META_NAME, load_checkpoint, world_manifest_hash
    from uasnav.agent.dcqn_policy import DcqnPolicy  # torch: only for a learned policy

    if spec.policy.checkpoint is not None:
        # A path that was given must hold a checkpoint: training into it would hide a typo.
        path = Path(spec.policy.checkpoint).expanduser()
        if not (path / META_NAME).is_file() and not path.is_file():
            raise CheckpointError(
                f"mission {spec.name!r}: policy.checkpoint {str(path)!r} holds no checkpoint; give a trained one "
                "(`uasnav train`), or leave policy.checkpoint out to use (or train) the cached one"
            )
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
    env = checkpoint.config.env
    if not env.goal_conditioned and env.goal is None:
        raise CheckpointError(f"checkpoint {path} has neither a fixed goal nor goal conditioning")
    fixed_goal = None if env.goal_conditioned or env.goal is None else grid.landmark(env.goal).index
    if fixed_goal is not None and fixed_goal != goal.index:
        raise CheckpointError(
            f"checkpoint {path} was trained for goal {grid.landmark(fixed_goal).id}, the mission's goal is {goal.id}"
        )
    if tuple(checkpoint.config.env.directions) != plan.directions:
        raise CheckpointError(
            f"checkpoint {path} was trained with {len(checkpoint.config.env.directions)} actions, the mission's "
            f"policy.actions is {spec.policy.actions}"
        )
    policy = DcqnPolicy(
        checkpoint.net, checkpoint.images_rgb, checkpoint.config.env.directions, fixed_goal=fixed_goal
    )
    refusal = policy_refusal(policy, grid, goal.index)
    if refusal is not None:
        raise CheckpointError(f"mission {spec.name!r}: the DCQN policy {path} {refusal}")
    return policy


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
    refusal = None if result.final is None else report_refusal(result.final, world.grid)
    if refusal is not None:
        # Not cached: the next run trains again instead of flying a policy known to fail.
        raise CheckpointError(
            f"mission {spec.name!r}: the DCQN trained for goal {goal.id} (seed {spec.seed}) {refusal}"
        )
    temporary = path.parent / f".{path.name}.{os.getpid()}.tmp"
    save_checkpoint(temporary, result.net, config, world.grid, images, world=world, summary=summary)
    try:
        temporary.rename(path)
    except OSError:
        shutil.rmtree(temporary, ignore_errors=True)


def report_refusal(report: Any, grid: LandmarkGrid) -> str | None:
    """Why a policy must not fly, from its rollouts from every start (None: it arrives from all).

    ``report`` is a ``uasnav.agent.evaluation.EvaluationReport`` over every start of ``grid``.
    """
    failed = [outcome.start for outcome in report.outcomes if not outcome.success]
    if not failed:
        return None
    names = ", ".join(grid.landmark(cell).id for cell in failed[:8]) + (", ..." if len(failed) > 8 else "")
    return (
        f"does not reach the goal from {len(failed)} of {report.episodes} starts ({names}): a flight "
        "from there would never arrive. Refusing to fly it; retrain (`uasnav train --world ... "
        "--goal ... --seed S --out DIR`, then policy.checkpoint=DIR/checkpoint) or fly policy.kind=oracle"
    )


def policy_refusal(policy: Any, grid: LandmarkGrid, goal_index: int) -> str | None:
    """:func:`report_refusal` for a ``DcqnPolicy``'s greedy moves from every start to ``goal_index``."""
    from uasnav.agent.evaluation import all_pairs, rollout_actions_table

    # A deterministic policy that has not arrived after visiting every landmark is looping.
    report = rollout_actions_table(
        grid, policy.directions, policy.greedy_actions(), all_pairs(grid, [goal_index]), max_steps=grid.size
    )
    return report_refusal(report, grid)


def navigator_config(
    spec: MissionSpec, *, failsafe: AgentFailsafe | None = None, on_stop: StopAction = "failsafe"
) -> NavigatorConfig:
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
        relocalise_climb_factor=spec.lost.climb_factor,
        time_limit_s=spec.time_limit_s,
        failsafe=failsafe or spec.failsafe,
        on_stop=on_stop,
    )


def mission_camera_pitch_deg(spec: MissionSpec, *, simulated: bool = True) -> float:
    """The camera mount pitch the agent rectifies with: ``vision.camera_pitch_deg``, else the
    simulated camera's (``sim.camera_pitch_deg``), else nadir on a real drone."""
    if spec.vision.camera_pitch_deg is not None:
        return spec.vision.camera_pitch_deg
    return spec.sim.camera_pitch_deg if simulated else -90.0


def mission_recognizer(plan: MissionPlan, vehicle: Vehicle, *, simulated: bool = True) -> VisionRecognizer:
    """The mission's recognizer, fed the vehicle's compass heading and, with the camera's field
    of view, each frame's ground sample distance from the altitude and its rectification by the
    attitude of the frame's moment (the camera's mount pitch: :func:`mission_camera_pitch_deg`)."""
    from uasnav.agent.vision_link import build_recognizer

    hfov_deg = plan.spec.vision.camera_hfov_deg
    return build_recognizer(
        plan.world,
        plan.spec.vision.preset,
        heading_ned_rad=lambda: vehicle.telemetry().yaw_ned_rad,
        altitude_m=lambda: vehicle.telemetry().altitude_m,
        camera_hfov_rad=None if hfov_deg is None else math.radians(hfov_deg),
        camera_pitch_rad=math.radians(mission_camera_pitch_deg(plan.spec, simulated=simulated)),
        rectify=plan.spec.vision.rectify,
    )


def mission_fusion(plan: MissionPlan) -> FrameFusion | None:
    """The evidence filter the navigator decides on (None: ``vision.fusion`` is off)."""
    return FrameFusion(plan.grid) if plan.spec.vision.fusion else None


def agent_report(navigator: Navigator) -> dict[str, Any]:
    """What ``result.json`` records of the agent beyond the flight: its evidence fusion (on or off,
    its settings, the recognitions it outvoted) and the injected faults."""
    fusion = navigator.fusion
    config = getattr(fusion, "config", None)
    report: dict[str, Any] = {
        "fusion": {
            "enabled": fusion is not None,
            "config": None if config is None else config.model_dump(mode="json"),
            "max_gap_s": navigator.config.fusion_max_gap_s,
            "rejected_frames": navigator.log.fusion_rejections,
        }
    }
    injected = getattr(navigator.recognizer, "injected", None)
    if injected is not None:
        report["injected_wrong_recognitions"] = injected
    return report


def agent_threads() -> dict[str, Any]:
    """Set torch / OpenCV / BLAS threads for the recogniser in this process; the counts in force."""
    from uasnav.vision.threads import configure_agent_threads

    return configure_agent_threads()


def mission_navigator(
    plan: MissionPlan,
    policy: DirectionPolicy,
    *,
    vehicle: Vehicle,
    frames: FrameSource,
    recognizer: SightingRecognizer,
    failsafe: AgentFailsafe | None = None,
    stop_requested: StopRequest | None = None,
    on_stop: StopAction = "failsafe",
    observer: NavigationObserver | None = None,
) -> Navigator:
    """The navigator every mission flies (lockstep, SITL, a real drone), with the mission's
    wrong-recognition fault in front of its recognizer when one is set."""
    faults = plan.spec.faults
    if faults.wrong_recognition_rate > 0.0:
        from uasnav.missions.instruments import WrongRecognitions

        recognizer = WrongRecognitions(
            recognizer, plan.grid, rate=faults.wrong_recognition_rate, seed=plan.spec.seed
        )
    return Navigator(
        navigator_config(plan.spec, failsafe=failsafe, on_stop=on_stop),
        vehicle=vehicle,
        frames=frames,
        recognizer=recognizer,
        policy=policy,
        grid=plan.grid,
        safety=safety_limits(plan.spec, plan.grid),
        directions=plan.directions,
        stop_requested=stop_requested,
        observer=observer,
        fusion=mission_fusion(plan),
    )


def safety_limits(spec: MissionSpec, grid: LandmarkGrid) -> SafetyLimits:
    return SafetyLimits(
        geofence=Geofence.around_grid(grid, spec.safety.geofence_margin_m),
        max_speed_m_s=spec.safety.max_speed_m_s,
        max_altitude_m=spec.safety.max_altitude_m,
        min_altitude_m=spec.safety.min_altitude_m,
    )


__all__ = [
    "agent_report",
    "agent_threads",
    "build_policy",
    "mission_camera_pitch_deg",
    "mission_fusion",
    "mission_navigator",
    "mission_recognizer",
    "navigator_config",
    "policy_refusal",
    "report_refusal",
    "safety_limits",
]
