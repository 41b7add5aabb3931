"""``uasnav fly``: the navigator on a real (or any MAVLink) vehicle and a live camera.

1. **Pre-flight checks** (:func:`preflight`), each passed or failed with the reason: heartbeat,
   mode (reported, disarmed, on the ground), battery, camera frames at the expected rate and
   size and not blank, and the start landmark recognised in the live frame (``required`` only
   when the camera can already see the start area: in a dry run, or with
   ``start_check="ground"``; otherwise the navigator confirms it at altitude right after
   take-off and lands if it cannot). Any required failure refuses to arm.
2. **Flight**: the same :class:`~uasnav.agent.navigator.Navigator` as in simulation, with the
   failsafe forced to ``land`` (without GPS the vehicle cannot return home), the agent's geofence
   and caps, and Ctrl-C -> hold, then land.
3. **Dry run** (``dry_run=True``): connect and check, then for ``dry_run_duration_s`` recognise
   every frame and log what the navigator would command. No command of any kind is sent: no
   arming, no mode change, no setpoint (a test checks the tlog).

Writes ``fly.json`` (checks, decisions, outcome) into the log folder.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from uasnav.agent.frame_source import CameraFrame, VideoCaptureSource
from uasnav.agent.navigator import centring_velocity, is_blank
from uasnav.agent.vehicle import FlightMode, LandedState, Vehicle
from uasnav.errors import LinkError, MissionError
from uasnav.missions.agent_setup import (
    build_policy,
    ensure_world,
    mission_navigator,
    mission_recogniser,
)
from uasnav.missions.spec import MissionSpec

_log = logging.getLogger(__name__)

DEFAULT_FRAME_SIZE_PX = (640, 480)


@dataclass(frozen=True)
class FlyOptions:
    connect_url: str
    camera_url: str
    dry_run: bool = False
    dry_run_duration_s: float = 60.0
    min_battery: float = 0.5
    out_dir: Path = Path("results/fly")
    expected_size_px: tuple[int, int] = DEFAULT_FRAME_SIZE_PX
    start_check: Literal["auto", "ground", "air"] = "auto"
    connect_timeout_s: float = 20.0
    camera_sample_s: float = 3.0


@dataclass(frozen=True)
class Check:
    name: str
    passed: bool
    detail: str
    required: bool = True


@dataclass
class FlyReport:
    ok: bool = False
    summary: str = ""
    checks: list[Check] = field(default_factory=list)
    decisions: list[dict[str, Any]] = field(default_factory=list)
    outcome: dict[str, Any] = field(default_factory=dict)


def _camera_check(
    camera: VideoCaptureSource, options: FlyOptions, rate_hz: float
) -> tuple[Check, CameraFrame | None]:
    deadline = time.monotonic() + options.camera_sample_s
    frames: list[CameraFrame] = []
    while time.monotonic() < deadline:
        frame = camera.read(timeout_s=max(0.1, deadline - time.monotonic()))
        if frame is not None:
            frames.append(frame)
    if len(frames) < 2:
        return Check(
            "camera",
            False,
            f"{len(frames)} frame(s) in {options.camera_sample_s:.1f} s from {options.camera_url}",
        ), None
    span = frames[-1].timestamp_s - frames[0].timestamp_s
    measured_hz = (len(frames) - 1) / span if span > 0 else math.inf
    height, width = frames[-1].image_bgr.shape[:2]
    problems = []
    if measured_hz < 0.8 * rate_hz:
        problems.append(f"{measured_hz:.1f} frames/s < 80% of the expected {rate_hz:.1f}")
    if (width, height) != options.expected_size_px:
        problems.append(
            f"size {width}x{height}, expected {options.expected_size_px[0]}x{options.expected_size_px[1]}"
        )
    if is_blank(frames[-1].image_bgr, 3.0):
        problems.append("frames are blank (lens cap? exposure?)")
    detail = "; ".join(problems) or f"{measured_hz:.1f} frames/s at {width}x{height}"
    return Check("camera", not problems, detail), frames[-1]


def preflight(
    vehicle: Vehicle,
    camera: VideoCaptureSource,
    recogniser: Any,
    spec: MissionSpec,
    grid: Any,
    options: FlyOptions,
) -> tuple[list[Check], CameraFrame | None]:
    """The checks of the module docstring (the vehicle is already connected)."""
    checks: list[Check] = []
    telemetry = vehicle.telemetry()
    checks.append(Check("heartbeat", telemetry.connected, f"autopilot on {options.connect_url}"))
    mode_ok = telemetry.flight_mode is not FlightMode.UNKNOWN and not telemetry.armed
    on_ground = telemetry.landed_state in (LandedState.ON_GROUND, LandedState.UNKNOWN)
    checks.append(
        Check(
            "mode",
            mode_ok and on_ground,
            f"mode {telemetry.flight_mode.value}, armed {telemetry.armed}, {telemetry.landed_state.value}",
        )
    )
    battery = telemetry.battery_remaining
    checks.append(
        Check(
            "battery",
            math.isfinite(battery) and battery >= options.min_battery,
            "no battery telemetry"
            if not math.isfinite(battery)
            else f"{100 * battery:.0f}% (minimum {100 * options.min_battery:.0f}%)",
        )
    )
    camera_check, frame = _camera_check(camera, options, spec.vision.frame_rate_hz)
    checks.append(camera_check)
    start = grid.landmark(spec.start)
    required = options.dry_run or options.start_check == "ground"
    if frame is None:
        checks.append(Check("start landmark", False, "no frame to recognise", required=required))
    else:
        candidates = [start, *grid.neighbours(start).values()]
        sighting = recogniser.recognise(frame.image_bgr, candidates)
        if sighting is not None and sighting.landmark_id == start.id:
            best = sighting.best
            detail = f"{start.id} recognised ({best.offset_east_m:+.1f} m east, {best.offset_north_m:+.1f} m north)"
            checks.append(Check("start landmark", True, detail, required=required))
        else:
            seen = "nothing" if sighting is None else sighting.landmark_id
            note = "" if required else "; will be confirmed at altitude after take-off"
            checks.append(
                Check(
                    "start landmark",
                    False,
                    f"{start.id} not recognised (saw {seen}){note}",
                    required=required,
                )
            )
    return checks, frame


def _dry_run(
    vehicle: Vehicle,
    camera: VideoCaptureSource,
    recogniser: Any,
    policy: Any,
    spec: MissionSpec,
    grid: Any,
    options: FlyOptions,
) -> list[dict[str, Any]]:
    """Recognise every frame and log what would be commanded; commands nothing."""
    start = grid.landmark(spec.start)
    goal = grid.landmark(spec.goal)
    decisions: list[dict[str, Any]] = []
    deadline = time.monotonic() + options.dry_run_duration_s
    while time.monotonic() < deadline:
        frame = camera.read(timeout_s=min(2.0, max(0.1, deadline - time.monotonic())))
        if frame is None:
            decisions.append({"time_s": time.monotonic(), "would": "hold, then land (camera lost)"})
            continue
        if is_blank(frame.image_bgr, 3.0):
            decisions.append({"time_s": frame.timestamp_s, "would": "stop (blank frame)"})
            continue
        sighting = recogniser.recognise(frame.image_bgr, [start, *grid.neighbours(start).values()])
        if sighting is None:
            decision = {"time_s": frame.timestamp_s, "recognised": None, "would": "stop (nothing recognised)"}
        else:
            best = sighting.best
            north, east = centring_velocity(
                best.offset_east_m,
                best.offset_north_m,
                gain_per_s=spec.centering_gain_per_s,
                max_speed_m_s=spec.cruise_speed_m_s,
            )
            landmark = grid.landmark(sighting.landmark_id)
            action = policy.act(landmark.index, goal.index).name if landmark.index != goal.index else "LAND"
            decision = {
                "time_s": frame.timestamp_s,
                "recognised": sighting.landmark_id,
                "offset_east_m": best.offset_east_m,
                "offset_north_m": best.offset_north_m,
                "would": f"centre with v_north {north:+.2f} m/s, v_east {east:+.2f} m/s, then {action}",
            }
        _log.info("dry run: %s", decision["would"])
        decisions.append(decision)
    telemetry = vehicle.telemetry()
    decisions.append(
        {"time_s": time.monotonic(), "vehicle_mode": telemetry.flight_mode.value, "armed": telemetry.armed}
    )
    return decisions


def fly(spec: MissionSpec, options: FlyOptions) -> FlyReport:
    """Check, then fly (or dry-run) ``spec`` on the vehicle at ``options.connect_url``."""
    from uasnav.agent.mavsdk_vehicle import MavsdkVehicle, validate_connection_url
    from uasnav.world import load_world

    validate_connection_url(options.connect_url)
    out = options.out_dir
    out.mkdir(parents=True, exist_ok=True)
    report = FlyReport()
    world = load_world(ensure_world(spec))
    grid = world.grid
    policy = build_policy(spec, world)
    vehicle = MavsdkVehicle(options.connect_url)
    camera: VideoCaptureSource | None = None
    try:
        vehicle.connect(timeout_s=options.connect_timeout_s)
        camera = VideoCaptureSource(options.camera_url, open_timeout_s=10.0)
        recogniser = mission_recogniser(spec, world, vehicle)
        checks, _ = preflight(vehicle, camera, recogniser, spec, grid, options)
        report.checks = checks
        failed = [c for c in checks if c.required and not c.passed]
        for check in checks:
            _log.info("pre-flight %-15s %s: %s", check.name, "ok" if check.passed else "FAIL", check.detail)
        if options.dry_run:
            report.decisions = _dry_run(vehicle, camera, recogniser, policy, spec, grid, options)
            verdict = (
                "would arm"
                if not failed
                else "would refuse to arm: " + "; ".join(f"{c.name}: {c.detail}" for c in failed)
            )
            report.ok = True
            report.summary = (
                f"dry run: {len(report.decisions)} decisions logged, nothing commanded; {verdict}"
            )
            return report
        if failed:
            report.summary = "refusing to arm: " + "; ".join(f"{c.name}: {c.detail}" for c in failed)
            return report
        report.outcome = _fly(vehicle, camera, recogniser, policy, spec, grid)
        report.ok = bool(report.outcome.get("reached_goal"))
        report.summary = f"flight ended: {report.outcome.get('reason')}"
        return report
    except LinkError as error:
        report.summary = f"link problem: {error}"
        return report
    finally:
        if camera is not None:
            camera.close()
        vehicle.close()
        (out / "fly.json").write_text(
            json.dumps(
                {
                    "ok": report.ok,
                    "summary": report.summary,
                    "dry_run": options.dry_run,
                    "checks": [dataclasses.asdict(c) for c in report.checks],
                    "decisions": report.decisions,
                    "outcome": report.outcome,
                },
                indent=2,
                default=str,
            )
            + "\n",
            encoding="utf-8",
        )


def _fly(
    vehicle: Vehicle, camera: VideoCaptureSource, recogniser: Any, policy: Any, spec: MissionSpec, grid: Any
) -> dict[str, Any]:
    stop = threading.Event()
    previous = None
    if threading.current_thread() is threading.main_thread():
        # Ctrl-C: the navigator holds, then lands (its failsafe is forced to land here).
        previous = signal.signal(signal.SIGINT, lambda signum, frame: stop.set())
    try:
        navigator = mission_navigator(
            spec,
            grid,
            policy,
            vehicle=vehicle,
            frames=camera,
            recogniser=recogniser,
            failsafe="land",
            stop_requested=stop,
        )
        outcome = navigator.run()
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    if outcome.final_state.value == "aborted" and "link" not in outcome.reason:
        raise MissionError(f"flight aborted: {outcome.reason}")
    return {
        "reached_goal": outcome.reached_goal,
        "reason": outcome.reason,
        "failsafe": outcome.failsafe_engaged,
        "visited": outcome.log.visited,
        "mission_time_s": outcome.mission_time_s,
    }


__all__ = ["Check", "FlyOptions", "FlyReport", "fly", "preflight"]
