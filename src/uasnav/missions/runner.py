"""Fly one mission on a backend and write its results folder, whatever happens: the one mission flow.

:func:`fly_mission` is the flow every mode shares::

    plan = resolve_plan(spec)                         # world, start, goal, optimum: once
    policy = build_policy(plan)
    with backend as link:                             # lockstep | sitl | real (missions/backend.py)
        recognizer = mission_recognizer(plan, link.vehicle)
        backend.preflight(recognizer)                 # a real vehicle's checks; refuse to arm on failure
        navigator = mission_navigator(plan, policy, vehicle=link.vehicle,
                                      frames=MissionFrames(link.frames), observer=FlightRecorder(...))
        outcome = navigator.run()
        if the link was cut: vehicle_failsafe = link.watch_failsafe()
    finally: evaluate against ground truth (or telemetry), write navigation.json, trajectory.png, result.json

Everything the run gathers lives in one :class:`Flight` record, and the results are written in
one ``finally``: a mission that fails, or is interrupted, still leaves a folder that says why
and holds what was gathered up to then.

**Signals** (SIGINT and SIGTERM alike, :func:`uasnav.signals.stop_on_signals`): the whole flow
runs in one stop scope. While the run is starting (world build, policy training, simulator
start, connection, take-off) a signal unwinds at once: every backend resource is closed on the
way out (the SITL simulator gets its bounded teardown), the folder is written with status
``interrupted``, and :class:`~uasnav.signals.SignalInterrupt` goes on up (the CLI exits with
128 + the signal number). From the navigator's first tick on a signal only sets the stop event
the navigator polls: on a simulator it stops at once (``on_stop="abort"``), on a real vehicle
it holds, then lands (``"failsafe"``; there start-up ends before arming); the run then ends
``interrupted`` with everything gathered: landmarks visited, steps, frames, navigation log,
trajectory, ground truth and a finalised video.

:func:`run_mission` picks the simulator backends (``lockstep``, ``sitl``); ``uasnav fly``
(:mod:`uasnav.missions.fly`) passes a :class:`~uasnav.missions.real.RealBackend`.

Faults (``faults:`` in the mission) are injected at mission time (seconds since take-off
began): a blank camera (every frame black from then on) and link loss (the backend's link stops
carrying anything in either direction).
"""

from __future__ import annotations

import datetime as dt
import errno
import logging
import math
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from uasnav.agent.navigation_log import NavigationLog, NavigationOutcome
from uasnav.agent.navigator import Navigator
from uasnav.errors import ConfigError, MissionError, SimError, UasnavError
from uasnav.link.vehicle import Telemetry
from uasnav.missions.agent_setup import (
    agent_report,
    agent_threads,
    build_policy,
    mission_camera_pitch_deg,
    mission_navigator,
    mission_recognizer,
)
from uasnav.missions.backend import BackendMode, MissionBackend, MissionLink
from uasnav.missions.instruments import FlightRecorder, MissionFrames, Progress, TrackSample
from uasnav.missions.plan import MissionPlan, resolve_plan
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
from uasnav.signals import StopEvent, stop_on_signals

_log = logging.getLogger(__name__)

#: makes the backend that flies a plan, writing into the results folder
BackendFactory = Callable[[MissionPlan, Path], MissionBackend]
#: the modes ``uasnav mission run`` offers (a real vehicle is ``uasnav fly``)
SIM_MODES = ("sitl", "lockstep")


@dataclass
class Flight:
    """Everything one run gathered so far; the results are written from it in every case."""

    plan: MissionPlan | None = None
    navigator: Navigator | None = None
    recorder: FlightRecorder | None = None
    outcome: NavigationOutcome | None = None
    #: the vehicle's telemetry when the navigator had finished (a real vehicle: whether it landed)
    final_telemetry: Telemetry | None = None
    #: the simulator's ground truth, complete once the backend is left (None: a real vehicle)
    truth_path: Path | None = None
    truth: list[TruthSample] = field(default_factory=list)
    #: whether ground truth exists for this backend (every simulator does; a real vehicle not)
    has_truth_source: bool = True
    #: the stop signal that ended the run (``SIGINT``, ``SIGTERM``), None when none did
    interrupted_by: str | None = None
    #: the products that could not be written, each with why (a full disk): the run is an ``error``
    unwritten: list[str] = field(default_factory=list)

    @property
    def log(self) -> NavigationLog | None:
        """The navigation log: the outcome's, or what the navigator had logged when it was stopped."""
        if self.outcome is not None:
            return self.outcome.log
        return self.navigator.log if self.navigator is not None else None


class _PolledStop:
    """The stop event as the navigator's :class:`~uasnav.agent.navigator.StopRequest`.

    The navigator polls it from its first tick on: that first poll ends the start-up (a signal
    stops unwinding and only sets the event, which the navigator acts on at its next tick).
    """

    def __init__(self, stop: StopEvent) -> None:
        self._stop = stop

    def is_set(self) -> bool:
        self._stop.started()
        return self._stop.is_set()


# --- the public entry points ----------------------------------------------------------------------------


def run_mission(
    spec: MissionSpec, out_dir: str | Path, *, mode: str = "sitl", progress: bool = True
) -> MissionResult:
    """Fly ``spec`` in the simulator (``sitl`` | ``lockstep``); the results folder is written in every case."""
    if mode not in SIM_MODES:
        raise ConfigError(f"mission mode {mode!r} must be 'sitl' or 'lockstep'")

    def make_backend(plan: MissionPlan, out: Path) -> MissionBackend:
        # Imported here, inside fly_mission's signal handling: the backends pull in the simulator
        # and MAVSDK (seconds on a loaded machine), and a SIGTERM while the results folder's lock
        # is held and no handler is installed killed the run without its result.json.
        if mode == "lockstep":
            from uasnav.missions.lockstep import LockstepBackend

            return LockstepBackend(plan, out, progress=progress)
        from uasnav.missions.sitl import SitlBackend

        return SitlBackend(plan, out, progress=progress)

    return fly_mission(
        spec,
        out_dir,
        make_backend,
        mode="lockstep" if mode == "lockstep" else "sitl",
        progress=progress,
    )


def _new_result(spec: MissionSpec, mode: str) -> MissionResult:
    """The result record of a run of ``spec`` starting now (filled in as it flies)."""
    return MissionResult(
        mission=spec.name,
        mode=mode,
        condition=spec.condition_name,
        seed=spec.seed,
        success_radius_m=spec.success_radius_m,
        started_utc=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        extra={"start": spec.start, "goal": spec.goal},
    )


def write_interrupted_result(out_dir: str | Path, spec: MissionSpec, *, mode: str, signal_name: str) -> None:
    """``result.json`` of a run a signal ended before its flight began (see :func:`fly_mission`):
    the caller held the results folder, the flow had not yet installed its own handling."""
    result = _new_result(spec, mode)
    result.status = "interrupted"
    result.signal = signal_name
    result.reason = f"interrupted by {signal_name} before the flight started"
    write_result_json(Path(out_dir), result)


def fly_mission(
    spec: MissionSpec,
    out_dir: str | Path,
    backend: BackendFactory,
    *,
    mode: BackendMode,
    progress: bool = True,
) -> MissionResult:
    """Fly ``spec`` on the backend ``backend(plan, out)`` makes; the results folder is written in every case.

    SIGINT and SIGTERM end the run as ``interrupted`` (see the module docstring): during start-up
    they unwind at once (:class:`~uasnav.signals.SignalInterrupt` is re-raised once the folder is
    written); in flight the navigator sees the stop and the run returns its result.
    """
    if not isinstance(spec.condition, str):
        raise ConfigError(f"mission {spec.name!r}: the simulator needs a named condition, got an inline spec")
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "mission.yaml").write_text(
            yaml.safe_dump(spec.model_dump(mode="json"), sort_keys=False), encoding="utf-8"
        )
    except OSError as error:
        raise MissionError(f"cannot write the results folder {out}: {_why(error)}") from None
    result = _new_result(spec, mode)
    started = time.monotonic()
    flight = Flight()
    with stop_on_signals(interrupt_while_starting=True) as stop:
        try:
            flight.plan = resolve_plan(spec, progress=progress)
            _fly(flight.plan, backend(flight.plan, out), out, result, flight, stop, progress=progress)
        except KeyboardInterrupt as interrupt:  # a signal while starting (SignalInterrupt), or Ctrl-C
            signum = getattr(interrupt, "signum", None) or stop.signum or signal.SIGINT
            flight.interrupted_by = signal.Signals(signum).name
            raise
        except UasnavError as error:
            result.status = "error"
            result.reason = f"{type(error).__name__}: {error}"
            _log.error("mission %s failed: %s", spec.name, error)
        except OSError as error:
            if error.errno not in _DISK_ERRNOS:
                result.status = "crashed"
                result.reason = f"crashed: {type(error).__name__}: {error}"
                raise
            # The disk, not a bug: a full or read-only file system stops the run as an error.
            result.status = "error"
            result.reason = f"could not write the results: {_why(error)}"
            _log.error("mission %s stopped: %s", spec.name, result.reason)
        except BaseException as error:
            result.status = "crashed"
            result.reason = f"crashed: {type(error).__name__}: {error}"
            raise
        finally:
            stop.started()  # writing the results is never cut short by a signal
            _finish(out, result, flight, started)
    return result


def run_sweep_job(job: Any, run_dir: Path) -> None:
    """The sweep's run function: the job's mission with its overrides, in its mode."""
    from uasnav.missions.spec import resolve_mission

    spec = resolve_mission(job.mission, job.mission_overrides())
    run_mission(spec, run_dir, mode=job.mode, progress=False)


# --- the flow ------------------------------------------------------------------------------------------


def _fly(
    plan: MissionPlan,
    backend: MissionBackend,
    out: Path,
    result: MissionResult,
    flight: Flight,
    stop: StopEvent,
    *,
    progress: bool,
) -> None:
    spec = plan.spec
    policy = build_policy(plan, progress=progress)
    # Every frame the navigator handled, at its rate: the video is the flight's whole visual
    # record, in flight time, which ``uasnav replay`` recognises again frame for frame.
    video = VideoRecorder(
        out / "camera.mp4",
        every_n=1,
        fps=spec.vision.frame_rate_hz,
        camera_hfov_deg=spec.vision.camera_hfov_deg,
        camera_pitch_deg=mission_camera_pitch_deg(spec, simulated=backend.mode != "real"),
    )
    bar = Progress(progress, plan.optimal_visits, f"{spec.name} {backend.label}")
    try:
        with backend as link:
            result.extra.update(backend.report.extra)
            flight.truth_path = link.ground_truth_path
            flight.has_truth_source = link.ground_truth_path is not None
            try:
                result.extra["threads"] = agent_threads()
                recognizer = mission_recognizer(plan, link.vehicle, simulated=backend.mode != "real")
                backend.preflight(recognizer)
                if backend.on_stop == "failsafe":
                    # A real vehicle is about to arm: from now on a signal lands it (no unwinding).
                    stop.started()
                frames = MissionFrames(
                    link.frames,
                    clock=link.vehicle.now_s,
                    start_s=link.vehicle.now_s(),  # mission time: take-off begins now
                    blank_at_s=spec.faults.blank_camera_at_s,
                    link_loss_at_s=spec.faults.link_loss_at_s,
                    cut_link=link.cut_link,
                )
                flight.recorder = FlightRecorder(
                    mission_time_s=frames.mission_time_s, video=video, progress=bar
                )
                flight.navigator = mission_navigator(
                    plan,
                    policy,
                    vehicle=link.vehicle,
                    frames=frames,
                    recognizer=recognizer,
                    failsafe=backend.failsafe,
                    stop_requested=_PolledStop(stop),
                    on_stop=backend.on_stop,
                    observer=flight.recorder,
                )
                try:
                    flight.outcome = flight.navigator.run()
                except UasnavError:  # the link failed: because the simulator died?
                    _raise_if_vehicle_process_ended(link)
                    raise
                _raise_if_vehicle_process_ended(link)
                if stop.is_set() and not flight.outcome.reached_goal:
                    flight.interrupted_by = stop.signal_name or "SIGINT"
                flight.final_telemetry = link.vehicle.telemetry()
                if frames.link_cut:
                    failsafe = link.watch_failsafe()
                    result.vehicle_failsafe = failsafe.mode
                    result.extra["vehicle_modes_after_link_loss"] = list(failsafe.modes)
                    result.extra["vehicle_failsafe_reason"] = failsafe.reason
            finally:
                bar.close()
                result.files["video"] = video.close() or ""
                if video.problem is not None:
                    flight.unwritten.append(f"camera.mp4 ({video.problem})")
                if result.files["video"] and video.subtitles_path.is_file():
                    result.files["video_subtitles"] = video.subtitles_path.name
    finally:
        result.extra.update(backend.report.extra)
        result.files.update(backend.report.files)
    truth_path = flight.truth_path
    if truth_path is not None:
        flight.truth = read_truth_csv(truth_path) if truth_path.is_file() else []
        if not flight.truth:
            raise MissionError(f"the simulator wrote no ground truth ({truth_path}); see {out / 'sim.log'}")


def _raise_if_vehicle_process_ended(link: MissionLink) -> None:
    """A simulator that died mid-flight ends the run as ``error`` naming it (not a lost link's ``failed``)."""
    ended = link.vehicle_process_ended()
    if ended is not None:
        raise SimError(ended)


def _finish(out: Path, result: MissionResult, flight: Flight, started_s: float) -> None:
    """Evaluate what was gathered, write navigation.json, trajectory.png and result.json.

    A product that cannot be written (a full disk) makes the run an ``error`` naming it; a
    ``result.json`` that cannot be written is a :class:`MissionError` (one line, non-zero exit).
    """

    def attempt(name: str, write: Callable[[], object]) -> None:
        try:
            write()
        except Exception as error:  # a problem with one product must not lose the others
            _log.warning("%s not written: %s", name, _why(error))
            flight.unwritten.append(f"{name} ({_why(error)})")
            if isinstance(error, OSError) and error.errno in _DISK_ERRNOS:
                # The run's own half-written file: gone, it leaves room for result.json.
                (out / name).unlink(missing_ok=True)

    try:
        truth_path = flight.truth_path
        if truth_path is not None:
            if not flight.truth and truth_path.is_file():  # the run stopped before reading it
                flight.truth = read_truth_csv(truth_path)

            def copy_truth() -> None:
                result.files["ground_truth"] = copy_if_exists(truth_path, out, "ground_truth.csv") or ""

            attempt("ground_truth.csv", copy_truth)
        if flight.plan is not None:
            _evaluate(result, flight.plan, flight)
            log = flight.log  # interrupted mid-flight: what was logged so far
            if log is not None:

                def navigation() -> None:
                    write_navigation_log(out, log)
                    result.files["navigation"] = "navigation.json"

                attempt("navigation.json", navigation)
            plan = flight.plan
            attempt("trajectory.png", lambda: _write_plots(out, result, plan, flight))
        result.files = {k: v for k, v in result.files.items() if v}
    finally:
        _label(result, flight)
        if flight.unwritten:
            result.success = False  # a run whose results are not all there is no success
            if result.status != "interrupted":
                result.status = "error"
            written = f"; {result.reason}" if result.reason else ""
            result.reason = f"results not written: {', '.join(flight.unwritten)}{written}"
        result.wall_time_s = time.monotonic() - started_s
        try:
            write_result_json(out, result)
        except OSError as error:
            raise MissionError(
                f"could not write {out / 'result.json'} ({_why(error)}); the run ended {result.status}: {result.reason}"
            ) from None


#: errno values that say the disk, not uasnav, failed a write
_DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO})


def _why(error: BaseException) -> str:
    """An error as a short clause: ``No space left on device`` for an OSError, else its text."""
    if isinstance(error, OSError) and error.strerror:
        return error.strerror
    return f"{type(error).__name__}: {error}"


def _label(result: MissionResult, flight: Flight) -> None:
    """The run's ``status`` (results.py), and the reason of an interrupted one."""
    if flight.interrupted_by is not None:
        result.status = "interrupted"
        result.signal = flight.interrupted_by
        result.success = False
        log = flight.log
        visited = len(log.visited) if log is not None else 0
        navigator = flight.navigator
        if navigator is None:
            where = "while starting"
        elif navigator.log.frames_processed == 0:
            where = "while taking off"
        else:
            where = f"in flight, {visited} landmarks visited"
        after = f"; {result.reason}" if result.reason else ""
        result.reason = f"interrupted by {flight.interrupted_by} {where}{after}"
    elif result.success and result.status != "error":
        result.status = "success"
    elif result.status not in ("error", "crashed"):
        result.status = "failed"


def _evaluate(result: MissionResult, plan: MissionPlan, flight: Flight) -> None:
    spec, outcome, truth = plan.spec, flight.outcome, flight.truth
    optimum = plan.optimum
    if optimum is not None:
        result.optimal_steps = optimum.steps
        result.optimal_path_length_m = optimum.length_m
    goal = plan.goal
    if truth:
        result.path_length_m = horizontal_path_length_m(truth)
        last = truth[-1]
        result.final_error_m = math.hypot(
            last.east_m - goal.center_east_m, last.north_m - goal.center_north_m
        )
        if result.optimal_path_length_m:
            result.path_ratio = result.path_length_m / result.optimal_path_length_m
    log = flight.log
    if log is None:
        return
    result.landmarks_visited = list(log.visited)
    result.steps = len(log.actions)
    if result.optimal_steps:
        result.steps_ratio = result.steps / result.optimal_steps
    result.frames_processed = log.frames_processed
    if flight.navigator is not None:
        result.extra.update(agent_report(flight.navigator))
    result.latency_s = latency_percentiles([r.latency_s for r in log.recognitions])
    if log.transitions:
        result.mission_time_s = log.transitions[-1].time_s - log.transitions[0].time_s
    if outcome is None:
        return
    result.reached_goal = outcome.reached_goal
    result.failsafe_engaged = outcome.failsafe_engaged
    result.mission_time_s = outcome.mission_time_s
    if not flight.has_truth_source:
        _evaluate_without_truth(result, spec, outcome, flight.final_telemetry)
        return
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


def _evaluate_without_truth(
    result: MissionResult, spec: MissionSpec, outcome: NavigationOutcome, telemetry: Telemetry | None
) -> None:
    """A real flight: no ground truth, so success is the agent's arrival and the vehicle's landing."""
    landed = telemetry is not None and not telemetry.armed and not telemetry.in_air
    result.success = outcome.reached_goal and landed
    if result.reason:
        return
    if result.success:
        result.reason = f"reached {spec.goal} and landed (no ground truth: the final error is not known)"
    elif outcome.reached_goal:
        result.reason = "agent reached the goal but the vehicle did not report landing"
    else:
        result.reason = outcome.reason or outcome.final_state.value


def _write_plots(out: Path, result: MissionResult, plan: MissionPlan, flight: Flight) -> None:
    spec, world = plan.spec, plan.world
    background = None
    try:
        mosaic = world.mosaic(spec.reference_condition)
        east_min, _, _, north_max = mosaic.bounds_enu_m()
        background = MosaicBackground(mosaic.image_rgb, east_min, north_max, mosaic.gsd_m)
    except Exception as error:  # the plot is still useful without the ground
        _log.warning("no mosaic background for the trajectory plot: %s", error)
    fixes: list[tuple[float, float]] = []
    if flight.log is not None:
        for record in flight.log.recognitions:
            if record.landmark_id is not None and math.isfinite(record.estimate_east_m):
                fixes.append((record.estimate_east_m, record.estimate_north_m))
    track: list[TrackSample] = flight.recorder.track if flight.recorder is not None else []
    reported = _reported_track(out, plan) if not flight.has_truth_source else []
    status = "success" if result.success else "failed"
    plot_trajectory(
        out / "trajectory.png",
        truth=flight.truth,
        landmarks_enu_m=[(lm.id, lm.center_east_m, lm.center_north_m) for lm in plan.grid.landmarks],
        recognitions_enu_m=fixes,
        estimated_enu_m=[(s.east_m, s.north_m) for s in track],
        reported_enu_m=reported,
        start_id=spec.start,
        goal_id=spec.goal,
        background=background,
        title=f"{spec.name} [{result.mode}, {spec.condition_name}]: {status}",
    )
    result.files["trajectory"] = "trajectory.png"


def _reported_track(out: Path, plan: MissionPlan) -> list[tuple[float, float]]:
    """The vehicle's own position reports in the tlog (a drone with GPS), ENU; empty without."""
    tlog = out / "telemetry.tlog"
    if not tlog.is_file():
        return []
    from uasnav.missions.mavlink_relay import read_tlog

    georef = plan.world.georef
    track = []
    for message in read_tlog(tlog):
        if message.type == "GLOBAL_POSITION_INT" and message.source_component == 1:
            fields: Any = message.message
            enu = georef.enu_from_geodetic(fields.lat * 1e-7, fields.lon * 1e-7, georef.altitude_m)
            track.append((float(enu[0]), float(enu[1])))
    return track


__all__ = [
    "SIM_MODES",
    "BackendFactory",
    "Flight",
    "fly_mission",
    "run_mission",
    "run_sweep_job",
    "write_interrupted_result",
]
