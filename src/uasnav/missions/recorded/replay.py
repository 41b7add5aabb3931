"""``uasnav replay``: a recorded flight's video through the navigator's recognition and fusion.

Frame by frame: the frame's moment on the log's clock (:class:`FrameClock`), the camera's
attitude and height from the telemetry at that moment (the body's attitude and a mount pitch
for a fixed camera, a levelled gimbal, or the gimbal angles the log recorded), the rectified
recognition (:class:`~uasnav.vision.rectified.RectifyingRecognizer`) among the landmarks around
the fused belief when the belief is accepted, else over the whole map (relocalisation), then the
evidence fusion the navigator decides on (:class:`~uasnav.agent.vision_link.FrameFusion`),
stepped with the interval and the log's velocity. The log's position is the truth: each frame's
own position and the fused one are compared with it.

Written into the results folder: ``replay.csv`` (one row per processed frame),
``result.json`` (``kind: replay``, :data:`REPLAY_SCHEMA_VERSION`: the per-frame recognition
rate, the error percentiles, the clock and camera used, and, for one of the project's own
results folders, the flight's own recognition rate from its ``navigation.json``), and
``replay.png`` (recognition and position error over time).
"""

from __future__ import annotations

import csv
import json
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from uasnav.agent.vision_link import FrameFusion
from uasnav.errors import ConfigError
from uasnav.frames import (
    ned_from_body_camera,
    ned_from_level_frd,
    quat_wxyz_from_euler_rpy,
    rotation_from_gimbal_angles,
    rotation_matrix_from_quat_wxyz,
)
from uasnav.link.recorded.flight_log import FlightLog, FlightState
from uasnav.link.recorded.video import VideoFrames
from uasnav.missions.recorded.locate import build_recognizer
from uasnav.vision.rectified import CameraView, RectifyingRecognizer
from uasnav.vision.rectify import PinholeCamera
from uasnav.world.grid import ALL_DIRECTIONS

logger = logging.getLogger(__name__)

REPLAY_SCHEMA_VERSION = 1
Mount = Literal["body", "gimbal", "log"]
REPLAY_COLUMNS = (
    "frame",
    "video_time_s",
    "time_s",
    "height_m",
    "status",
    "landmark",
    "east_m",
    "north_m",
    "fused_landmark",
    "fused_accepted",
    "fused_east_m",
    "fused_north_m",
    "truth_east_m",
    "truth_north_m",
    "frame_error_m",
    "fused_error_m",
    "kind",
    "latency_s",
    "reason",
)
#: the fusion restarts after a gap between processed frames longer than this (the navigator's)
FUSION_MAX_GAP_S = 2.0


@dataclass(frozen=True)
class FrameClock:
    """Video time -> the log's clock: an offset, or the pairs of a ``camera.srt`` (interpolated)."""

    offset_s: float = 0.0
    pairs: tuple[tuple[float, float], ...] = ()
    description: str = ""

    def __call__(self, video_time_s: float) -> float:
        if not self.pairs:
            return video_time_s + self.offset_s
        video = np.array([p[0] for p in self.pairs])
        log = np.array([p[1] for p in self.pairs])
        if len(video) == 1 or video_time_s < video[0] - 1e-6 or video_time_s > video[-1] + 2.0:
            return math.nan if len(video) > 1 else log[0] + video_time_s - video[0]
        if video_time_s > video[-1]:
            return float(log[-1] + (video_time_s - video[-1]))
        return float(np.interp(video_time_s, video, log))


@dataclass(frozen=True)
class ReplayCamera:
    """The video's camera: horizontal field of view, mount pitch (gimbal convention, -90 down),
    and how its attitude is known (``body``: fixed on the airframe; ``gimbal``: levelled, at the
    body's heading; ``log``: the gimbal angles the telemetry recorded)."""

    hfov_rad: float
    pitch_rad: float = -math.pi / 2
    mount: Mount = "body"


@dataclass(frozen=True)
class ReplayOptions:
    preset: str = "dense"
    every: int = 1
    min_height_m: float = 10.0
    height_m: float | None = None
    fusion: bool = True
    max_frames: int | None = None


@dataclass
class ReplayFrame:
    """One processed frame (a ``replay.csv`` row)."""

    frame: int
    video_time_s: float
    time_s: float
    height_m: float
    status: str
    landmark: str = ""
    east_m: float = math.nan
    north_m: float = math.nan
    fused_landmark: str = ""
    fused_accepted: bool = False
    fused_east_m: float = math.nan
    fused_north_m: float = math.nan
    truth_east_m: float = math.nan
    truth_north_m: float = math.nan
    frame_error_m: float = math.nan
    fused_error_m: float = math.nan
    kind: str = ""
    latency_s: float = math.nan
    reason: str = ""

    @property
    def recognised(self) -> bool:
        return self.status == "recognised"


@dataclass
class ReplayReport:
    frames: list[ReplayFrame] = field(default_factory=list)
    skipped: int = 0
    video_frames: int = 0
    wall_time_s: float = 0.0
    velocity_source: str = ""
    notes: list[str] = field(default_factory=list)
    #: the stop signal that ended the replay early (``SIGINT``, ``SIGTERM``), or None
    interrupted_by: str | None = None

    @property
    def processed(self) -> list[ReplayFrame]:
        return [f for f in self.frames if f.status != "skipped"]

    @property
    def recognition_rate(self) -> float:
        processed = self.processed
        return sum(f.recognised for f in processed) / len(processed) if processed else math.nan

    def summary(self) -> dict[str, Any]:
        def percentiles(values: Sequence[float]) -> dict[str, float | None]:
            finite = [v for v in values if math.isfinite(v)]
            if not finite:
                return {"p50": None, "p90": None, "p95": None, "max": None}
            p50, p90, p95 = np.percentile(finite, [50, 90, 95])
            return {"p50": float(p50), "p90": float(p90), "p95": float(p95), "max": float(max(finite))}

        processed = self.processed
        accepted = [f for f in processed if f.fused_accepted]
        return {
            "video_frames_read": self.video_frames,
            "frames_processed": len(processed),
            "frames_skipped": self.skipped,
            "recognised": sum(f.recognised for f in processed),
            "recognition_rate": self.recognition_rate,
            "fused_accepted_fraction": len(accepted) / len(processed) if processed else None,
            "frame_error_m": percentiles([f.frame_error_m for f in processed]),
            "fused_error_m": percentiles([f.fused_error_m for f in accepted]),
            "latency_s": percentiles([f.latency_s for f in processed]),
            "velocity_source": self.velocity_source,
        }


def truth_en_m(state: FlightState, world: Any) -> tuple[float, float]:
    """The truth (world ENU) of a log state: its local position, or its geodetic one converted."""
    if state.has_local:
        return state.east_m, state.north_m
    if state.has_geodetic:
        east, north, _ = (
            float(v) for v in world.georef.enu_from_geodetic(state.latitude_deg, state.longitude_deg)
        )
        return east, north
    return math.nan, math.nan


def camera_view(
    image_shape: tuple[int, ...], state: FlightState, camera: ReplayCamera, height_m: float
) -> CameraView:
    """The frame's camera (see :class:`ReplayCamera`); unknown roll/pitch count as level."""
    height_px, width_px = int(image_shape[0]), int(image_shape[1])
    intrinsics = PinholeCamera.from_hfov(width_px, height_px, camera.hfov_rad)
    yaw = state.yaw_ned_rad
    if camera.mount == "log":
        gimbal_yaw = state.gimbal_yaw_rad if math.isfinite(state.gimbal_yaw_rad) else yaw
        heading_known = math.isfinite(gimbal_yaw)
        roll = state.gimbal_roll_rad if math.isfinite(state.gimbal_roll_rad) else 0.0
        pitch = state.gimbal_pitch_rad if math.isfinite(state.gimbal_pitch_rad) else camera.pitch_rad
        rotation = rotation_from_gimbal_angles(roll, pitch, gimbal_yaw if heading_known else 0.0)
        return CameraView(intrinsics, rotation, height_m, heading_known)
    heading_known = math.isfinite(yaw)
    yaw = yaw if heading_known else 0.0
    if camera.mount == "gimbal":
        ned_from_frd = ned_from_level_frd(yaw)
    else:
        roll = state.roll_rad if math.isfinite(state.roll_rad) else 0.0
        pitch = state.pitch_rad if math.isfinite(state.pitch_rad) else 0.0
        ned_from_frd = rotation_matrix_from_quat_wxyz(quat_wxyz_from_euler_rpy(roll, pitch, yaw))
    mount = rotation_from_gimbal_angles(0.0, camera.pitch_rad, 0.0)
    return CameraView(intrinsics, ned_from_body_camera(ned_from_frd, mount), height_m, heading_known)


def _around(world: Any, east_m: float, north_m: float) -> list[str]:
    grid = world.grid
    centre = grid.nearest(east_m, north_m)
    return [centre.id, *(lm.id for lm in grid.neighbours(centre, ALL_DIRECTIONS).values())]


def _velocity(
    state: FlightState, truth: FlightLog, world: Any, time_s: float
) -> tuple[tuple[float, float], str]:
    if math.isfinite(state.velocity_east_m_s) and math.isfinite(state.velocity_north_m_s):
        return (state.velocity_east_m_s, state.velocity_north_m_s), "telemetry"
    before = truth_en_m(truth.at(time_s - 0.5), world)
    after = truth_en_m(truth.at(time_s + 0.5), world)
    if all(math.isfinite(v) for v in (*before, *after)):
        return (after[0] - before[0], after[1] - before[1]), "the truth's differences (optimistic)"
    return (0.0, 0.0), "none (held still)"


def replay_flight(
    video: VideoFrames,
    telemetry: FlightLog,
    truth: FlightLog,
    world: Any,
    camera: ReplayCamera,
    clock: FrameClock,
    options: ReplayOptions = ReplayOptions(),
    *,
    recognizer: RectifyingRecognizer | None = None,
    progress: Callable[[ReplayFrame], None] | None = None,
    stop: Any = None,
) -> ReplayReport:
    """Replay every ``options.every``-th frame (module docstring); ``stop`` (set by SIGINT or
    SIGTERM) ends it after the current frame, with the frames so far kept."""
    started = time.perf_counter()
    recognizer = recognizer if recognizer is not None else build_recognizer(world, options.preset)
    fusion = FrameFusion(world.grid) if options.fusion else None
    report = ReplayReport()
    last_time: float | None = None
    fused: Any = None
    sources: set[str] = set()
    if stop is not None:
        stop.started()
    for frame in video:
        if stop is not None and stop.is_set():
            report.interrupted_by = stop.signal_name or "SIGINT"
            break
        report.video_frames += 1
        if options.max_frames is not None and len(report.frames) >= options.max_frames:
            break
        t = clock(frame.time_s)
        state = telemetry.at(t)
        height = options.height_m if options.height_m is not None else state.height_m
        record = ReplayFrame(frame.index, frame.time_s, t, height, "skipped")
        truth_state = truth.at(t)
        record.truth_east_m, record.truth_north_m = truth_en_m(truth_state, world)
        if not (math.isfinite(t) and math.isfinite(height) and height >= options.min_height_m):
            record.reason = (
                "outside the log" if not math.isfinite(t) else f"height {height:.1f} m below --min-height-m"
            )
            report.skipped += 1
            report.frames.append(record)
            continue
        view = camera_view(frame.image_bgr.shape, state, camera, height)
        local = fused is not None and fused.accepted
        candidates = _around(world, *fused.position_en_m) if local else None
        outcome = (
            recognizer.recognise(frame.image_bgr, candidates, view)
            if candidates is not None
            else recognizer.relocalise(frame.image_bgr, view)
        )
        record.kind = "local" if candidates is not None else "global"
        record.latency_s = outcome.rectify_s + outcome.recognise_s
        record.reason = outcome.reason
        position = None
        recognition = outcome.recognition
        if recognition is not None:
            landmark = world.grid.landmark(recognition.landmark_id)
            position = (
                landmark.center_east_m + float(recognition.best.offset_east_m),
                landmark.center_north_m + float(recognition.best.offset_north_m),
            )
            record.status, record.landmark = "recognised", recognition.landmark_id
            record.east_m, record.north_m = position
            record.reason = ""
        else:
            record.status = "refused"
        if fusion is not None:
            dt = 0.0 if last_time is None else max(0.0, t - last_time)
            if last_time is not None and dt > FUSION_MAX_GAP_S:
                fusion.reset()
                dt = 0.0
            velocity, source = _velocity(state, truth, world, t)
            sources.add(source)
            fused = fusion.step(dt, velocity, position, record.landmark)
            record.fused_landmark = fused.landmark_id
            record.fused_accepted = bool(fused.accepted)
            if fused.accepted:
                record.fused_east_m, record.fused_north_m = fused.position_en_m
        elif position is not None:
            record.fused_accepted = True
            record.fused_landmark = record.landmark
            record.fused_east_m, record.fused_north_m = position
        last_time = t
        if math.isfinite(record.truth_east_m):
            if position is not None:
                record.frame_error_m = math.hypot(
                    position[0] - record.truth_east_m, position[1] - record.truth_north_m
                )
            if record.fused_accepted:
                record.fused_error_m = math.hypot(
                    record.fused_east_m - record.truth_east_m, record.fused_north_m - record.truth_north_m
                )
        report.frames.append(record)
        if progress is not None:
            progress(record)
    report.velocity_source = ", ".join(sorted(sources))
    report.wall_time_s = time.perf_counter() - started
    return report


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return f"{value:.3f}" if math.isfinite(value) else ""
    return str(value)


def write_replay(out: Path, report: ReplayReport, info: dict[str, Any]) -> dict[str, Any]:
    """``replay.csv``, ``replay.png`` and ``result.json`` into ``out``; the result mapping."""
    from uasnav.missions.recorded.overlay import plot_replay

    out.mkdir(parents=True, exist_ok=True)
    with (out / "replay.csv").open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(REPLAY_COLUMNS)
        for frame in report.frames:
            row = asdict(frame)
            writer.writerow([_cell(row[c]) for c in REPLAY_COLUMNS])
    files = {"table": "replay.csv"}
    processed = report.processed
    try:
        rate = report.recognition_rate
        plot_replay(
            out / "replay.png",
            processed,
            title=f"replay: {100 * rate:.1f} % of {len(processed)} frames recognised"
            if processed
            else "replay",
        )
        files["plot"] = "replay.png"
    except Exception as error:  # a plot must not lose the result
        logger.warning("replay plot failed: %s", error)
    data = {
        "schema_version": REPLAY_SCHEMA_VERSION,
        "kind": "replay",
        "status": "interrupted" if report.interrupted_by else "complete",
        "signal": report.interrupted_by,
        **info,
        "summary": report.summary(),
        "notes": report.notes,
        "wall_time_s": report.wall_time_s,
        "files": files,
    }
    safe = _json_safe(data)
    tmp = out / "result.json.tmp"
    tmp.write_text(json.dumps(safe, indent=1) + "\n", encoding="utf-8")
    tmp.replace(out / "result.json")
    return safe  # type: ignore[no-any-return]


def _json_safe(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def flight_recognition_rate(navigation_json: Path) -> dict[str, Any] | None:
    """The recognition rate a project flight had (its ``navigation.json``), or None."""
    try:
        data = json.loads(navigation_json.read_text(encoding="utf-8"))
        recognitions = data["recognitions"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not recognitions:
        return None
    recognised = sum(1 for r in recognitions if r.get("landmark_id"))
    return {
        "frames": len(recognitions),
        "recognised": recognised,
        "recognition_rate": recognised / len(recognitions),
    }


def check_camera(hfov_deg: float | None, pitch_deg: float) -> None:
    if hfov_deg is None or not (1.0 < hfov_deg < 170.0):
        raise ConfigError(
            f"--hfov-deg must be the camera's horizontal field of view in (1, 170) deg, got {hfov_deg!r}"
        )
    if not -180.0 <= pitch_deg <= 90.0:
        raise ConfigError(f"--camera-pitch-deg must be in -180..90 (-90 = straight down), got {pitch_deg!r}")


__all__ = [
    "REPLAY_COLUMNS",
    "REPLAY_SCHEMA_VERSION",
    "FrameClock",
    "ReplayCamera",
    "ReplayFrame",
    "ReplayOptions",
    "ReplayReport",
    "camera_view",
    "check_camera",
    "flight_recognition_rate",
    "replay_flight",
    "truth_en_m",
    "write_replay",
]
