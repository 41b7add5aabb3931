"""``uasnav fly``: the navigator on a real (or any MAVLink) vehicle and a live camera.

1. **Flight**: the one mission flow (:func:`~uasnav.missions.runner.fly_mission`) on a
   :class:`~uasnav.missions.real.RealBackend`: pre-flight checks (refuse to arm on a required
   failure), the same navigator as in simulation with the failsafe forced to ``land``, Ctrl-C
   -> hold, then land. It writes the same results folder as ``uasnav mission run``:
   ``result.json`` (with the checks), ``navigation.json`` (every decision), ``camera.mp4`` (what
   the agent saw), ``telemetry.tlog`` (through the MAVLink relay, for ``udpin://`` links) and
   ``trajectory.png`` (the navigator's estimate); only ground truth is missing.
2. **Dry run** (``dry_run=True``): connect and check, then for ``dry_run_duration_s`` recognise
   every frame and log what the navigator would command, into ``fly.json``. No command of any
   kind is sent: no arming, no mode change, no setpoint (a test checks the tlog).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from uasnav.agent.navigator import StopRequest, centring_velocity, is_blank
from uasnav.agent.sighting import DirectionPolicy, SightingRecognizer
from uasnav.errors import LinkError
from uasnav.link.frame_source import FrameSource, open_frame_source
from uasnav.link.vehicle import Vehicle
from uasnav.missions.plan import MissionPlan, resolve_plan
from uasnav.missions.real import (
    BLANK_STD_THRESHOLD,
    DEFAULT_FRAME_SIZE_PX,
    Check,
    RealBackend,
    RealLinkOptions,
    preflight,
    refused,
)
from uasnav.missions.spec import MissionSpec
from uasnav.signals import stop_on_signals

_log = logging.getLogger(__name__)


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
    progress: bool = False

    def link_options(self) -> RealLinkOptions:
        return RealLinkOptions(
            connect_url=self.connect_url,
            camera_url=self.camera_url,
            min_battery=self.min_battery,
            expected_size_px=self.expected_size_px,
            start_check=self.start_check,
            connect_timeout_s=self.connect_timeout_s,
            camera_sample_s=self.camera_sample_s,
            # In a dry run the vehicle is on the ground, under the start area: it must be seen.
            require_start_landmark=self.dry_run,
        )


@dataclass
class FlyReport:
    ok: bool = False
    summary: str = ""
    #: the signal (SIGINT, SIGTERM) that ended the flight or the dry run early, if one did
    interrupted_by: str | None = None
    checks: list[Check] = field(default_factory=list)
    decisions: list[dict[str, Any]] = field(default_factory=list)
    outcome: dict[str, Any] = field(default_factory=dict)


def _dry_run(
    vehicle: Vehicle,
    camera: FrameSource,
    recognizer: SightingRecognizer,
    policy: DirectionPolicy,
    plan: MissionPlan,
    duration_s: float,
    stop: StopRequest,
) -> list[dict[str, Any]]:
    """Recognise every frame and log what would be commanded, until ``duration_s`` or ``stop``; commands nothing."""
    spec, grid, start, goal = plan.spec, plan.grid, plan.start, plan.goal
    decisions: list[dict[str, Any]] = []
    deadline = time.monotonic() + duration_s
    while time.monotonic() < deadline and not stop.is_set():
        frame = camera.read(timeout_s=min(2.0, max(0.1, deadline - time.monotonic())))
        if frame is None:
            decisions.append({"time_s": time.monotonic(), "would": "hold, then land (camera lost)"})
            continue
        if is_blank(frame.image_bgr, BLANK_STD_THRESHOLD):
            decisions.append({"time_s": frame.timestamp_s, "would": "stop (blank frame)"})
            continue
        sighting = recognizer.recognise(frame.image_bgr, [start, *grid.neighbours(start).values()])
        if sighting is None:
            decision = {"time_s": frame.timestamp_s, "recognised": None, "would": "stop (nothing recognised)"}
        else:
            best = sighting.best
            east, north = centring_velocity(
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
                "would": f"centre with v_east {east:+.2f} m/s, v_north {north:+.2f} m/s, then {action}",
            }
        _log.info("dry run: %s", decision["would"])
        decisions.append(decision)
    telemetry = vehicle.telemetry()
    decisions.append(
        {"time_s": time.monotonic(), "vehicle_mode": telemetry.flight_mode.value, "armed": telemetry.armed}
    )
    return decisions


def dry_run(spec: MissionSpec, options: FlyOptions) -> FlyReport:
    """Connect, check and watch; command nothing. Writes ``fly.json`` into ``options.out_dir``."""
    from uasnav.link.mavsdk_vehicle import MavsdkVehicle, validate_connection_url
    from uasnav.missions.agent_setup import agent_threads, build_policy, mission_recognizer

    agent_threads()  # the dry run recognises every frame, as the flight would
    link = options.link_options()
    validate_connection_url(options.connect_url)
    out = options.out_dir
    out.mkdir(parents=True, exist_ok=True)
    report = FlyReport()
    plan = resolve_plan(spec)
    policy = build_policy(plan)
    vehicle = MavsdkVehicle(options.connect_url)
    camera: FrameSource | None = None
    # SIGINT/SIGTERM: while connecting and checking, unwind at once; while watching, end the
    # watch early. fly.json is written either way.
    with stop_on_signals(interrupt_while_starting=True) as stop:
        try:
            vehicle.connect(timeout_s=options.connect_timeout_s)
            camera = open_frame_source(options.camera_url, open_timeout_s=link.camera_open_timeout_s)
            recognizer = mission_recognizer(plan, vehicle, simulated=False)
            report.checks, _ = preflight(vehicle, camera, recognizer, plan, link)
            stop.started()
            report.decisions = _dry_run(
                vehicle, camera, recognizer, policy, plan, options.dry_run_duration_s, stop
            )
            reason = refused(report.checks)
            verdict = "would arm" if reason is None else f"would refuse to arm: {reason}"
            report.ok = True
            report.summary = (
                f"dry run: {len(report.decisions)} decisions logged, nothing commanded; {verdict}"
            )
            return report
        except LinkError as error:
            report.summary = f"link problem: {error}"
            return report
        finally:
            stop.started()
            report.interrupted_by = stop.signal_name
            if stop.signal_name is not None:
                report.summary += f" (interrupted by {stop.signal_name})"
            if camera is not None:
                camera.close()
            vehicle.close()
            _write_fly_json(out, report)


def write_interrupted_dry_run(out: Path, signal_name: str) -> None:
    """``fly.json`` of a dry run a signal ended before its own handling began (the plan, policy
    and world set-up): the caller held the results folder."""
    _write_fly_json(
        out,
        FlyReport(
            summary=f"dry run interrupted by {signal_name} before it started", interrupted_by=signal_name
        ),
    )


def _write_fly_json(out: Path, report: FlyReport) -> None:
    (out / "fly.json").write_text(
        json.dumps(
            {
                "ok": report.ok,
                "summary": report.summary,
                "interrupted_by": report.interrupted_by,
                "dry_run": True,
                "checks": [dataclasses.asdict(c) for c in report.checks],
                "decisions": report.decisions,
            },
            indent=2,
            default=str,
        )
        + "\n",
        encoding="utf-8",
    )


def fly(spec: MissionSpec, options: FlyOptions) -> FlyReport:
    """Check, then fly (or dry-run) ``spec`` on the vehicle at ``options.connect_url``."""
    from uasnav.link.mavsdk_vehicle import validate_connection_url
    from uasnav.missions.runner import fly_mission

    if options.dry_run:
        return dry_run(spec, options)
    validate_connection_url(options.connect_url)
    backends: list[RealBackend] = []

    def make_backend(plan: MissionPlan, out: Path) -> RealBackend:
        backends.append(RealBackend(plan, out, options.link_options(), progress=options.progress))
        return backends[-1]

    result = fly_mission(spec, options.out_dir, make_backend, mode="real", progress=options.progress)
    return FlyReport(
        ok=result.success,
        summary=f"flight ended: {result.reason}",
        interrupted_by=result.signal if result.status == "interrupted" else None,
        checks=backends[0].checks if backends else [],
        outcome={
            "reached_goal": result.reached_goal,
            "reason": result.reason,
            "failsafe": result.failsafe_engaged,
            "visited": result.landmarks_visited,
            "mission_time_s": result.mission_time_s,
        },
    )


__all__ = ["FlyOptions", "FlyReport", "dry_run", "fly", "write_interrupted_dry_run"]
