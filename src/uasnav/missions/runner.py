"""Run one mission, in one of two modes, and write its results folder whatever happens.

* ``sitl`` — the real path, as a user would run it: the simulator runs as its own process
  (:mod:`uasnav.missions.sim_process`), the agent talks to it through MAVSDK over UDP (via
  :class:`~uasnav.missions.mavlink_relay.MavlinkRelay`, which records the ``.tlog`` and can cut
  the link) and reads the camera's MJPEG stream with OpenCV.
* ``lockstep`` — the same navigator in-process with :class:`~uasnav.agent.sim_vehicle.SimVehicle`
  and frames rendered on demand: deterministic for a seed, faster than real time.

Both end with the simulator and the agent stopped (bounded teardown: SIGINT, then SIGTERM, then
SIGKILL for the simulator process) and a results folder (:mod:`uasnav.missions.results`) that
says why the mission ended.

Faults (``faults:`` in the mission) are injected at mission time (seconds since take-off
began): a blank camera (every frame black from then on) and link loss (the relay or the
in-process link stops carrying anything in either direction).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import logging
import math
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uasnav.agent.frame_source import CameraFrame, FrameSource
from uasnav.agent.navigator import NavigationOutcome, Navigator
from uasnav.errors import ConfigError, MissionError, SimError, UasnavError
from uasnav.missions.agent_setup import (
    build_policy,
    ensure_world,
    mission_navigator,
    mission_recogniser,
)
from uasnav.missions.results import (
    MissionResult,
    MosaicBackground,
    TruthSample,
    VideoRecorder,
    copy_if_exists,
    horizontal_path_length_m,
    latency_percentiles,
    plot_trajectory,
    read_truth_csv,
    write_navigation_log,
    write_result_json,
)
from uasnav.missions.spec import MissionSpec

_log = logging.getLogger(__name__)

SIM_READY_TIMEOUT_S = 180.0
TEARDOWN_STEP_S = 10.0


# --- frames with fault injection and recording ---------------------------------------------------


class _MissionFrames:
    """Wraps a frame source: injects the blank-camera fault, records the overlay video, reports progress."""

    def __init__(
        self,
        source: FrameSource,
        *,
        clock: Callable[[], float],
        blank_at_s: float | None,
        video: VideoRecorder | None,
        on_frame: Callable[[CameraFrame], None] | None = None,
    ) -> None:
        self.source = source
        self._clock = clock
        self._blank_at_s = blank_at_s
        self._video = video
        self._on_frame = on_frame
        self.mission_start_s: float | None = None
        self.navigator: Navigator | None = None

    def mission_time_s(self) -> float:
        return 0.0 if self.mission_start_s is None else self._clock() - self.mission_start_s

    def read(self, *, timeout_s: float = 1.0) -> CameraFrame | None:
        frame = self.source.read(timeout_s=timeout_s)
        if frame is None:
            return None
        if self._blank_at_s is not None and self.mission_time_s() >= self._blank_at_s:
            frame = CameraFrame(frame.timestamp_s, np.zeros_like(frame.image_bgr), frame.sequence)
        if self._on_frame is not None:
            self._on_frame(frame)
        if self._video is not None:
            self._video.add(frame.image_bgr, self._overlay())
        return frame

    def _overlay(self) -> list[str]:
        nav = self.navigator
        if nav is None:
            return []
        lines = [
            f"t={self.mission_time_s():6.1f} s  {nav.state.value}",
            f"at {nav.current.id} -> {nav.target.id}",
        ]
        if nav.log.recognitions:
            last = nav.log.recognitions[-1]
            if last.landmark_id is None:
                lines.append("no match")
            else:
                lines.append(
                    f"match {last.landmark_id} ({last.offset_east_m:+.1f}, {last.offset_north_m:+.1f}) m"
                )
        return lines

    def close(self) -> None:
        self.source.close()


# --- shared evaluation -----------------------------------------------------------------------------


def _evaluate(
    result: MissionResult,
    spec: MissionSpec,
    grid: Any,
    outcome: NavigationOutcome | None,
    truth: list[TruthSample],
) -> None:
    from uasnav.agent.shortest_path import shortest_path
    from uasnav.world.grid import ALL_DIRECTIONS, CARDINAL_DIRECTIONS

    directions = CARDINAL_DIRECTIONS if spec.policy.actions == 4 else ALL_DIRECTIONS
    optimum = shortest_path(grid, spec.start, spec.goal, directions=directions)
    if optimum is not None:
        result.optimal_steps = optimum.steps
        result.optimal_path_length_m = optimum.length_m
    goal = grid.landmark(spec.goal)
    if truth:
        result.path_length_m = horizontal_path_length_m(truth)
        last = truth[-1]
        result.final_error_m = math.hypot(
            last.east_m - goal.center_east_m, last.north_m - goal.center_north_m
        )
        if result.optimal_path_length_m:
            result.path_ratio = result.path_length_m / result.optimal_path_length_m
    if outcome is None:
        return
    log = outcome.log
    result.reached_goal = outcome.reached_goal
    result.failsafe_engaged = outcome.failsafe_engaged
    result.landmarks_visited = list(log.visited)
    result.steps = len(log.actions)
    if result.optimal_steps:
        result.steps_ratio = result.steps / result.optimal_steps
    result.mission_time_s = outcome.mission_time_s
    result.frames_processed = log.frames_processed
    result.latency_s = latency_percentiles([r.latency_s for r in log.recognitions])
    landed = bool(truth) and truth[-1].up_m < 0.5
    within = result.final_error_m is not None and result.final_error_m < spec.success_radius_m
    result.success = outcome.reached_goal and landed and within
    if not result.reason:
        if result.success:
            result.reason = f"reached {spec.goal}, landed {result.final_error_m:.2f} m from its centre"
        elif outcome.reached_goal and not within:
            result.reason = (
                f"agent believed it reached {spec.goal} but landed {result.final_error_m:.2f} m away "
                f"(success radius {spec.success_radius_m} m)"
            )
        elif outcome.reached_goal:
            result.reason = "agent reached the goal but the vehicle did not land"
        else:
            result.reason = outcome.reason or outcome.final_state.value


def _write_plots(
    out: Path,
    result: MissionResult,
    spec: MissionSpec,
    world: Any,
    outcome: NavigationOutcome | None,
    truth: list[TruthSample],
) -> None:
    grid = world.grid
    background = None
    try:
        mosaic = world.mosaic(spec.reference_condition)
        east_min, _, _, north_max = mosaic.bounds_enu_m()
        background = MosaicBackground(mosaic.image_rgb, east_min, north_max, mosaic.gsd_m)
    except Exception as error:  # the plot is still useful without the ground
        _log.warning("no mosaic background for the trajectory plot: %s", error)
    fixes: list[tuple[float, float]] = []
    if outcome is not None:
        for record in outcome.log.recognitions:
            if record.landmark_id is not None and math.isfinite(record.estimate_east_m):
                fixes.append((record.estimate_east_m, record.estimate_north_m))
    status = "success" if result.success else "failed"
    plot_trajectory(
        out / "trajectory.png",
        truth=truth,
        landmarks_enu_m=[(lm.id, lm.center_east_m, lm.center_north_m) for lm in grid.landmarks],
        recognitions_enu_m=fixes,
        start_id=spec.start,
        goal_id=spec.goal,
        background=background,
        title=f"{spec.name} [{result.mode}, {spec.condition_name}]: {status}",
    )
    result.files["trajectory"] = "trajectory.png"


class _Progress:
    """A tqdm bar over the optimal number of steps, showing the navigator's state."""

    def __init__(self, enabled: bool, total: int | None, label: str) -> None:
        self._bar = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit="landmark", file=sys.stderr, leave=True)
        self._shown = 0

    def update(self, navigator: Navigator | None) -> None:
        if self._bar is None or navigator is None:
            return
        visited = len(navigator.log.visited)
        if visited > self._shown:
            self._bar.update(visited - self._shown)
            self._shown = visited
        self._bar.set_postfix_str(
            f"{navigator.state.value} {navigator.current.id}->{navigator.target.id}", refresh=False
        )

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


# --- the public entry points ----------------------------------------------------------------------------


def run_mission(
    spec: MissionSpec, out_dir: str | Path, *, mode: str = "sitl", progress: bool = True
) -> MissionResult:
    """Fly ``spec`` in ``mode`` (``sitl`` | ``lockstep``); the results folder is written in every case."""
    if mode not in ("sitl", "lockstep"):
        raise ConfigError(f"mission mode {mode!r} must be 'sitl' or 'lockstep'")
    if not isinstance(spec.condition, str):
        raise ConfigError(f"mission {spec.name!r}: the simulator needs a named condition, got an inline spec")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "mission.yaml").write_text(
        yaml.safe_dump(spec.model_dump(mode="json"), sort_keys=False), encoding="utf-8"
    )
    result = MissionResult(
        mission=spec.name,
        mode=mode,
        condition=spec.condition_name,
        seed=spec.seed,
        success_radius_m=spec.success_radius_m,
        started_utc=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        extra={"start": spec.start, "goal": spec.goal},
    )
    started = time.monotonic()
    try:
        if mode == "lockstep":
            _run_lockstep(spec, out, result, progress)
        else:
            _run_sitl(spec, out, result, progress)
    except UasnavError as error:
        result.success = False
        result.reason = f"{type(error).__name__}: {error}"
        _log.error("mission %s failed: %s", spec.name, error)
    except BaseException as error:
        result.success = False
        result.reason = f"crashed: {type(error).__name__}: {error}"
        result.wall_time_s = time.monotonic() - started
        write_result_json(out, result)
        raise
    result.wall_time_s = time.monotonic() - started
    write_result_json(out, result)
    return result


def run_sweep_job(job: Any, run_dir: Path) -> None:
    """The sweep's run function: the job's mission with its overrides, in its mode."""
    from uasnav.missions.spec import resolve_mission

    spec = resolve_mission(job.mission, job.mission_overrides())
    run_mission(spec, run_dir, mode=job.mode, progress=False)


# --- lockstep ---------------------------------------------------------------------------------------------


def _run_lockstep(spec: MissionSpec, out: Path, result: MissionResult, progress: bool) -> None:
    from uasnav.agent.frame_source import CallableFrameSource
    from uasnav.agent.sim_vehicle import SimVehicle
    from uasnav.sim.commander import OffboardSetpoint
    from uasnav.sim.simulator import SimConfig, Simulator
    from uasnav.world import load_world

    world_dir = ensure_world(spec, progress=progress)
    world = load_world(world_dir)
    grid = world.grid
    start = grid.landmark(spec.start)
    grid.landmark(spec.goal)
    policy = build_policy(spec, world, progress=progress)
    sim_dir = out / "sim"
    config = SimConfig(
        world=str(world_dir),
        condition=spec.condition_name,
        speed_factor=math.inf,
        gps=spec.sim.gps,
        # Lockstep frames are rendered on demand and nobody watches them: the exact flat-ground
        # homography (the same frames as EGL within a pixel, tests/sim) costs ~2 ms instead of 19.
        renderer="warp" if spec.sim.renderer == "auto" else spec.sim.renderer,
        stream_port=None,
        mavlink=None,
        log_dir=str(sim_dir),
        seed=spec.seed,
        params=dict(spec.sim.params),
        start_position_enu_m=(start.center_east_m, start.center_north_m, 0.0),
        start_heading_deg=0.0,
    )
    outcome: NavigationOutcome | None = None
    video = VideoRecorder(out / "camera.mp4", every_n=max(1, round(spec.vision.frame_rate_hz)), fps=5.0)
    bar = _Progress(progress, _optimal_visits(spec, grid), f"{spec.name} lockstep")
    with Simulator(config, world=world) as sim:
        if sim.camera is None:
            raise SimError("the lockstep simulator has no camera; the world must have a mosaic")
        # Frames are rendered on demand by the navigator, not by the simulator's own camera clock.
        _render_only_on_demand(sim)
        vehicle = SimVehicle(sim, setpoint_type=OffboardSetpoint)

        def render() -> tuple[float, np.ndarray]:
            frame = sim.render_frame()
            return frame.timestamp_s, frame.image_bgr  # type: ignore[return-value]

        link_loss_at = spec.faults.link_loss_at_s

        def on_frame(frame: CameraFrame) -> None:
            if link_loss_at is not None and frames.mission_time_s() >= link_loss_at:
                vehicle.cut_link()
            bar.update(frames.navigator)

        frames = _MissionFrames(
            CallableFrameSource(render),
            clock=vehicle.now_s,
            blank_at_s=spec.faults.blank_camera_at_s,
            video=video,
            on_frame=on_frame,
        )
        navigator, _ = _assemble_navigator(spec, world, grid, policy, vehicle, frames)
        try:
            outcome = navigator.run()
            if vehicle.link_cut:
                # The agent is out of the loop: let the vehicle's own failsafe play out, noting
                # each mode it goes through (it ends in Hold once it has landed and disarmed).
                modes: list[str] = []

                def note_and_step(duration_s: float) -> None:
                    label = _mode_label(sim.commander.mode.name)
                    if not modes or modes[-1] != label:
                        modes.append(label)
                    sim.advance(duration_s)

                _settle(lambda: not sim.commander.armed, note_and_step, vehicle.now_s, 180.0)
                after = [m for m in modes if m != "offboard"]
                result.vehicle_failsafe = after[0] if after else _mode_label(sim.commander.mode.name)
                result.extra["vehicle_modes_after_link_loss"] = modes
                result.extra["vehicle_failsafe_reason"] = sim.commander.failsafe
        finally:
            bar.close()
            result.files["video"] = video.close() or ""
    truth = read_truth_csv(sim_dir / "ground_truth.csv") if (sim_dir / "ground_truth.csv").is_file() else []
    result.files["ground_truth"] = copy_if_exists(sim_dir / "ground_truth.csv", out, "ground_truth.csv") or ""
    _finish(out, result, spec, world, outcome, truth)


def _render_only_on_demand(sim: Any) -> None:
    # The simulator renders at its camera rate inside step(); lockstep renders when asked, so the
    # camera's own clock is pushed out of reach (a rate of one frame per ~11 days).
    camera = sim.camera
    camera.config = camera.config.replaced(rate_hz=1e-6)


def _optimal_visits(spec: MissionSpec, grid: Any) -> int | None:
    """Landmarks an optimal flight visits (the start included): the progress bar's total."""
    from uasnav.agent.shortest_path import shortest_path

    path = shortest_path(grid, spec.start, spec.goal)
    return None if path is None else path.steps + 1


def _mode_label(name: str) -> str:
    return {"AUTO_LAND": "land", "AUTO_RTL": "return", "AUTO_LOITER": "hold", "OFFBOARD": "offboard"}.get(
        name, name.lower()
    )


def _settle(
    done: Callable[[], bool], step: Callable[[float], Any], now: Callable[[], float], timeout_s: float
) -> None:
    deadline = now() + timeout_s
    while not done() and now() < deadline:
        step(0.5)


def _finish(
    out: Path,
    result: MissionResult,
    spec: MissionSpec,
    world: Any,
    outcome: NavigationOutcome | None,
    truth: list[TruthSample],
) -> None:
    _evaluate(result, spec, world.grid, outcome, truth)
    if outcome is not None:
        write_navigation_log(out, outcome.log)
        result.files["navigation"] = "navigation.json"
    try:
        _write_plots(out, result, spec, world, outcome, truth)
    except Exception as error:  # a plotting problem must not lose the result
        _log.warning("trajectory plot failed: %s", error)
    result.files = {k: v for k, v in result.files.items() if v}


# --- sitl -------------------------------------------------------------------------------------------------


@dataclass
class _SimProcess:
    process: subprocess.Popen[str]
    urls: dict[str, str]
    log_path: Path


def _start_sim_process(config: dict[str, Any], out: Path, speed_factor: float) -> _SimProcess:
    config_path = out / "sim_config.json"
    config_path.write_text(json.dumps(config, indent=2) + "\n", encoding="utf-8")
    log_path = out / "sim.log"
    log_file = log_path.open("w", encoding="utf-8")
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    process = subprocess.Popen(
        [sys.executable, "-m", "uasnav.missions.sim_process", str(config_path)],
        stdout=subprocess.PIPE,
        stderr=log_file,
        text=True,
        env=env,
        start_new_session=True,  # Ctrl-C in the terminal reaches the runner, which stops the sim itself
    )
    log_file.close()
    from uasnav.missions.sim_process import READY_PREFIX

    lines: queue.Queue[str] = queue.Queue()

    def pump() -> None:
        # Reads stdout to EOF (a full pipe would block the simulator), handing lines over.
        assert process.stdout is not None
        for line in process.stdout:
            lines.put(line.rstrip("\n"))

    threading.Thread(target=pump, name="sim-stdout", daemon=True).start()
    deadline = time.monotonic() + SIM_READY_TIMEOUT_S
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=0.2)
        except queue.Empty:
            if process.poll() is not None:
                raise SimError(
                    f"the simulator process exited with code {process.returncode} before it was ready; see {log_path}"
                ) from None
            continue
        if line.startswith(READY_PREFIX):
            return _SimProcess(process, json.loads(line[len(READY_PREFIX) :]), log_path)
    _stop_process(process)
    raise SimError(f"the simulator was not ready within {SIM_READY_TIMEOUT_S:.0f} s; see {log_path}")


def _stop_process(process: subprocess.Popen[str]) -> int | None:
    """SIGINT, then SIGTERM, then SIGKILL, each with a bounded wait; returns the exit code."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if process.poll() is not None:
            break
        with contextlib.suppress(ProcessLookupError):
            process.send_signal(sig)
        try:
            process.wait(timeout=TEARDOWN_STEP_S)
        except subprocess.TimeoutExpired:
            _log.warning("simulator process ignored %s", signal.Signals(sig).name)
    if process.stdout is not None:
        process.stdout.close()
    return process.poll()


@contextlib.contextmanager
def sitl_simulator(
    spec: MissionSpec, world_dir: Path, out: Path, *, relay_port: int, stream_port: int = 0
) -> Iterator[_SimProcess]:
    """The simulator process for ``spec``, stopped on exit whatever happened."""
    from uasnav.missions.mavlink_relay import free_udp_port
    from uasnav.missions.sim_process import mission_sim_config

    config = mission_sim_config(
        spec,
        world_dir,
        api_local_port=free_udp_port(),
        api_remote_port=relay_port,
        stream_port=stream_port,
        log_dir=str(out / "sim"),
    )
    sim = _start_sim_process(config, out, spec.sim.speed_factor)
    try:
        yield sim
    finally:
        code = _stop_process(sim.process)
        _log.info("simulator process stopped (exit code %s)", code)


def _run_sitl(spec: MissionSpec, out: Path, result: MissionResult, progress: bool) -> None:
    from uasnav.agent.frame_source import open_frame_source
    from uasnav.agent.mavsdk_vehicle import MavsdkVehicle
    from uasnav.missions.mavlink_relay import MavlinkRelay
    from uasnav.world import load_world

    world_dir = ensure_world(spec, progress=progress)
    world = load_world(world_dir)
    grid = world.grid
    grid.landmark(spec.start)
    grid.landmark(spec.goal)
    policy = build_policy(spec, world, progress=progress)
    recogniser_holder: dict[str, Any] = {}
    outcome: NavigationOutcome | None = None
    video = VideoRecorder(out / "camera.mp4", every_n=max(1, round(spec.vision.frame_rate_hz)), fps=5.0)
    bar = _Progress(progress, _optimal_visits(spec, grid), f"{spec.name} sitl x{spec.sim.speed_factor:g}")
    relay = MavlinkRelay(tlog_path=out / "telemetry.tlog").start()
    try:
        with sitl_simulator(spec, world_dir, out, relay_port=relay.vehicle_port) as sim:
            result.extra["sim_urls"] = sim.urls
            camera_url = sim.urls.get("camera_stream")
            if camera_url is None:
                raise SimError(f"the simulator offers no camera stream (urls: {sim.urls})")
            vehicle = MavsdkVehicle(relay.agent_url)
            camera: FrameSource | None = None
            try:
                vehicle.connect(timeout_s=30.0)
                camera = open_frame_source(camera_url, open_timeout_s=30.0)
                link_loss_at = spec.faults.link_loss_at_s

                def on_frame(frame: CameraFrame) -> None:
                    if link_loss_at is not None and frames.mission_time_s() >= link_loss_at:
                        relay.cut()
                    bar.update(frames.navigator)

                frames = _MissionFrames(
                    camera,
                    clock=vehicle.now_s,
                    blank_at_s=spec.faults.blank_camera_at_s,
                    video=video,
                    on_frame=on_frame,
                )
                navigator, recogniser_holder["r"] = _assemble_navigator(
                    spec, world, grid, policy, vehicle, frames
                )
                outcome = navigator.run()
                if relay.is_cut:
                    # The agent lost the vehicle; watch (through the tap) what its failsafe does.
                    timeout_s = 180.0 / max(spec.sim.speed_factor, 1.0)
                    _settle(lambda: relay.vehicle_armed is False, time.sleep, time.monotonic, timeout_s)
                    after = [c for c in relay.stats.mode_changes if c.after_cut]
                    result.vehicle_failsafe = after[0].mode if after else relay.vehicle_mode
                    result.extra["vehicle_modes_after_link_loss"] = [c.mode for c in after]
            finally:
                bar.close()
                if camera is not None:
                    camera.close()
                vehicle.close()
                result.files["video"] = video.close() or ""
    finally:
        relay.close()
    result.files["tlog"] = "telemetry.tlog" if (out / "telemetry.tlog").is_file() else ""
    result.files["sim_tlog"] = "sim/flight.tlog" if (out / "sim" / "flight.tlog").is_file() else ""
    truth_path = out / "sim" / "ground_truth.csv"
    truth = read_truth_csv(truth_path) if truth_path.is_file() else []
    result.files["ground_truth"] = copy_if_exists(truth_path, out, "ground_truth.csv") or ""
    if not truth:
        raise MissionError(f"the simulator wrote no ground truth ({truth_path}); see {out / 'sim.log'}")
    _finish(out, result, spec, world, outcome, truth)


__all__ = ["run_mission", "run_sweep_job", "sitl_simulator"]


def _assemble_navigator(
    spec: MissionSpec, world: Any, grid: Any, policy: Any, vehicle: Any, frames: Any
) -> tuple[Navigator, Any]:
    """The one navigator both modes fly, with the recogniser fed by the vehicle's telemetry."""
    recogniser = mission_recogniser(spec, world, vehicle)
    navigator = mission_navigator(spec, grid, policy, vehicle=vehicle, frames=frames, recogniser=recogniser)
    frames.navigator = navigator
    frames.mission_start_s = vehicle.now_s()
    return navigator, recogniser
