"""The results folder of one mission run, written whether the mission succeeded or not.

Layout (``out_dir``)::

    result.json        versioned, machine-readable summary (schema below, RESULT_SCHEMA_VERSION)
    trajectory.png     true path, estimated path and recognitions over the mosaic, with the landmark grid
    camera.mp4         downsampled camera video, as the navigator saw it (when frames were kept)
    camera.srt         its subtitles: each frame's state and match, and its time on the vehicle's clock
    ground_truth.csv   time_s, east_m, north_m, up_m, velocities, yaw (the simulator's truth)
    telemetry.tlog     the MAVLink log of the run (sitl mode; copied from the simulator)
    navigation.json    every transition, command and recognition of the navigator

``result.json`` keys (schema version 1): ``schema_version, mission, mode, condition, seed,
success, status, signal, reason, reached_goal, failsafe_engaged, vehicle_failsafe, landmarks_visited, steps,
optimal_steps, steps_ratio, path_length_m, optimal_path_length_m, path_ratio, final_error_m,
success_radius_m, mission_time_s, wall_time_s, frames_processed, latency_s {p50, p90, p99,
max}, started_utc, files``. Missing numbers are ``null`` (JSON has no NaN).

``status`` says how the run ended (:data:`RUN_STATUSES`): ``success``; ``failed`` (it flew, and
did not succeed: a mission outcome); ``error`` (a uasnav error stopped it: it could not start or
could not go on, ``reason`` says why); ``interrupted`` (SIGINT or SIGTERM, named in ``signal``:
what was gathered until then is kept); ``crashed`` (an unexpected exception, or its process
died). A sweep resumes every run that was interrupted, and only those. (Results written before
``status`` existed read as :func:`result_status` says.)
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import MissionError

_log = logging.getLogger(__name__)

RESULT_SCHEMA_VERSION = 1

RunStatus = Literal["success", "failed", "error", "interrupted", "crashed"]
RUN_STATUSES: tuple[str, ...] = get_args(RunStatus)

TRUTH_COLUMNS = (
    "time_s",
    "east_m",
    "north_m",
    "up_m",
    "v_east_m_s",
    "v_north_m_s",
    "v_up_m_s",
    "yaw_ned_rad",
)


@dataclass(frozen=True)
class TruthSample:
    time_s: float
    east_m: float
    north_m: float
    up_m: float
    v_east_m_s: float = math.nan
    v_north_m_s: float = math.nan
    v_up_m_s: float = math.nan
    yaw_ned_rad: float = math.nan


def horizontal_path_length_m(
    samples: Sequence[TruthSample], *, min_altitude_m: float = 1.0, min_step_m: float = 0.05
) -> float:
    """Horizontal distance flown while airborne (above ``min_altitude_m``).

    Steps shorter than ``min_step_m`` are accumulated until they exceed it, so that hover jitter
    at a high sampling rate is not counted as travel.
    """
    total = 0.0
    anchor: tuple[float, float] | None = None
    for sample in samples:
        if sample.up_m < min_altitude_m:
            anchor = None
            continue
        here = (sample.east_m, sample.north_m)
        if anchor is None:
            anchor = here
            continue
        step = math.hypot(here[0] - anchor[0], here[1] - anchor[1])
        if step >= min_step_m:
            total += step
            anchor = here
    return total


def write_truth_csv(path: Path, samples: Sequence[TruthSample]) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(TRUTH_COLUMNS)
        for s in samples:
            writer.writerow([f"{getattr(s, c):.4f}" for c in TRUTH_COLUMNS])


def read_truth_csv(path: Path) -> list[TruthSample]:
    """Read a ground-truth CSV with (at least) time_s, east_m, north_m, up_m columns."""
    samples: list[TruthSample] = []
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        missing = {"time_s", "east_m", "north_m", "up_m"} - set(reader.fieldnames or ())
        if missing:
            raise MissionError(f"{path}: ground-truth CSV lacks columns {sorted(missing)}")
        for row in reader:
            values = {c: float(row[c]) for c in TRUTH_COLUMNS if c in row and row[c] not in ("", None)}
            samples.append(TruthSample(**values))
    return samples


def latency_percentiles(latencies_s: Sequence[float]) -> dict[str, float | None]:
    if not latencies_s:
        return {"p50": None, "p90": None, "p99": None, "max": None}
    values = np.asarray(latencies_s, dtype=np.float64)
    p50, p90, p99 = np.percentile(values, [50, 90, 99])
    return {"p50": float(p50), "p90": float(p90), "p99": float(p99), "max": float(values.max())}


def _json_safe(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    return value


@dataclass
class MissionResult:
    """The summary written to ``result.json`` (see the module docstring for the keys)."""

    mission: str
    mode: str
    condition: str
    seed: int
    success: bool = False
    status: RunStatus = "failed"
    #: the stop signal of an interrupted run (``SIGINT``, ``SIGTERM``)
    signal: str | None = None
    reason: str = ""
    reached_goal: bool = False
    failsafe_engaged: str | None = None
    vehicle_failsafe: str | None = None
    landmarks_visited: list[str] = field(default_factory=list)
    steps: int = 0
    optimal_steps: int | None = None
    steps_ratio: float | None = None
    path_length_m: float | None = None
    optimal_path_length_m: float | None = None
    path_ratio: float | None = None
    final_error_m: float | None = None
    success_radius_m: float = 3.0
    mission_time_s: float | None = None
    wall_time_s: float | None = None
    frames_processed: int = 0
    latency_s: dict[str, float | None] = field(default_factory=dict)
    started_utc: str = ""
    files: dict[str, str] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data = {"schema_version": RESULT_SCHEMA_VERSION, **data}
        return _json_safe(data)  # type: ignore[no-any-return]


def write_result_json(out_dir: Path, result: MissionResult) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "result.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result.to_json(), indent=2, sort_keys=False) + "\n", encoding="utf-8")
    tmp.replace(path)  # atomic: a sweep never reads a half-written result
    return path


def result_status(data: dict[str, Any]) -> str:
    """The ``status`` of a result.json mapping (derived for results written before it existed)."""
    status = data.get("status")
    if status in RUN_STATUSES:
        return str(status)
    if data.get("success"):
        return "success"
    return "crashed" if str(data.get("reason", "")).startswith("crashed") else "failed"


def read_result_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as error:
        raise MissionError(f"{path}: cannot read result.json ({error})") from None
    if data.get("schema_version") != RESULT_SCHEMA_VERSION:
        raise MissionError(
            f"{path}: result schema_version {data.get('schema_version')!r}, this uasnav reads {RESULT_SCHEMA_VERSION}"
        )
    return data  # type: ignore[no-any-return]


def write_navigation_log(out_dir: Path, log: Any) -> Path:
    """The navigator's transitions, commands and recognitions as JSON lists of records."""
    path = out_dir / "navigation.json"
    data = {
        "transitions": [dataclasses.asdict(t) for t in log.transitions],
        "commands": [dataclasses.asdict(c) for c in log.commands],
        "recognitions": [dataclasses.asdict(r) for r in log.recognitions],
        "visited": list(log.visited),
        "actions": list(log.actions),
    }
    path.write_text(json.dumps(_json_safe(data), indent=1) + "\n", encoding="utf-8")
    return path


def copy_if_exists(source: Path | None, out_dir: Path, name: str) -> str | None:
    if source is None or not source.is_file():
        return None
    target = out_dir / name
    if source.resolve() != target.resolve():
        shutil.copyfile(source, target)
    return name


@dataclass(frozen=True)
class MosaicBackground:
    """An RGB image ``[H, W, 3]`` whose top-left pixel corner is at ENU (east0, north0)."""

    image_rgb: NDArray[np.uint8]
    east0_m: float
    north0_m: float
    gsd_m: float


def plot_trajectory(
    path: Path,
    *,
    truth: Sequence[TruthSample],
    landmarks_enu_m: Sequence[tuple[str, float, float]],
    recognitions_enu_m: Sequence[tuple[float, float]] = (),
    estimated_enu_m: Sequence[tuple[float, float]] = (),
    reported_enu_m: Sequence[tuple[float, float]] = (),
    start_id: str,
    goal_id: str,
    background: MosaicBackground | None = None,
    title: str = "",
) -> Path:
    """``trajectory.png``: the paths, recognition fixes, the grid, start and goal.

    Paths (east, north metres): ``truth`` (the simulator's), ``estimated_enu_m`` (the
    navigator's belief, from vision and dead reckoning) and ``reported_enu_m`` (the vehicle's own
    position reports, e.g. a real drone's GPS in the tlog; the navigator never sees them).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8, 6.5), dpi=110)
    axes = figure.add_subplot(1, 1, 1)
    if background is not None:
        h, w = background.image_rgb.shape[:2]
        extent = (
            background.east0_m,
            background.east0_m + w * background.gsd_m,
            background.north0_m - h * background.gsd_m,
            background.north0_m,
        )
        # Downsample big mosaics: a 4000 px image in a 900 px figure only costs time.
        step = max(1, max(h, w) // 1600)
        axes.imshow(
            background.image_rgb[::step, ::step], extent=extent, origin="upper", interpolation="bilinear"
        )
    ids = {lid: (e, n) for lid, e, n in landmarks_enu_m}
    if landmarks_enu_m:
        east = [e for _, e, _ in landmarks_enu_m]
        north = [n for _, _, n in landmarks_enu_m]
        axes.scatter(
            east, north, s=14, c="white", edgecolors="black", linewidths=0.6, zorder=3, label="landmarks"
        )
    if truth:
        axes.plot(
            [s.east_m for s in truth],
            [s.north_m for s in truth],
            "-",
            color="red",
            lw=1.4,
            zorder=5,
            label="true path",
        )
    for points, style, colour, label in (
        (estimated_enu_m, "--", "orange", "estimated path"),
        (reported_enu_m, ":", "magenta", "reported path (telemetry)"),
    ):
        if points:
            axes.plot(
                [p[0] for p in points],
                [p[1] for p in points],
                style,
                color=colour,
                lw=1.1,
                zorder=5,
                label=label,
            )
    if recognitions_enu_m:
        axes.scatter(
            [p[0] for p in recognitions_enu_m],
            [p[1] for p in recognitions_enu_m],
            s=4,
            c="cyan",
            alpha=0.6,
            zorder=4,
            label="recognition fixes",
        )
    for lid, marker, colour in ((start_id, "s", "lime"), (goal_id, "*", "yellow")):
        if lid in ids:
            axes.scatter(*ids[lid], s=160, marker=marker, c=colour, edgecolors="black", zorder=6, label=lid)
    axes.set_xlabel("east (m)")
    axes.set_ylabel("north (m)")
    axes.set_aspect("equal")
    axes.set_title(title)
    axes.legend(loc="upper left", fontsize=7, framealpha=0.8)
    figure.tight_layout()
    figure.savefig(path)
    return path


class VideoRecorder:
    """Keeps every ``every_n``-th frame, downscaled, as it was seen; writes ``camera.mp4`` and
    ``camera.srt`` beside it.

    The frames are left clean (the navigator's view, which ``uasnav replay`` can recognise
    again); what the overlay used to burn in goes into ``camera.srt``, subtitles every player
    shows beside a video of the same name. Each subtitle also says the frame's time on the
    vehicle's clock (``[time_s: ..]``, the clock of ``telemetry.tlog`` and ``ground_truth.csv``)
    and, on the first frame, the camera (``[hfov_deg: ..] [pitch_deg: ..]``), which is what
    ``uasnav replay`` needs to align and rectify the video. ``fps`` is the video's frame rate:
    the rate frames are kept at, so that video time runs with flight time.
    """

    def __init__(
        self,
        path: Path,
        *,
        every_n: int = 5,
        width_px: int = 320,
        fps: float = 5.0,
        camera_hfov_deg: float | None = None,
        camera_pitch_deg: float | None = None,
    ) -> None:
        self.path = path
        self.subtitles_path = path.with_suffix(".srt")
        self.every_n = max(1, every_n)
        self.width_px = width_px
        self.fps = fps
        self.camera_hfov_deg = camera_hfov_deg
        self.camera_pitch_deg = camera_pitch_deg
        self._count = 0
        self._writer: Any = None
        self._subtitles: list[str] = []
        self.frames_written = 0
        #: why the video is not what was recorded (not written, or unreadable: a full disk), or None
        self.problem: str | None = None

    def add(self, image_bgr: NDArray[np.uint8], lines: Sequence[str], *, time_s: float | None = None) -> None:
        """Keep the frame (every ``every_n``-th call); ``lines`` and ``time_s`` (vehicle clock) go to the SRT."""
        import cv2

        self._count += 1
        if (self._count - 1) % self.every_n:
            return
        h, w = image_bgr.shape[:2]
        height_px = max(2, round(h * self.width_px / w) // 2 * 2)
        small = cv2.resize(image_bgr, (self.width_px, height_px), interpolation=cv2.INTER_AREA)
        if self._writer is None:
            self._writer = cv2.VideoWriter(
                str(self.path), cv2.VideoWriter.fourcc(*"mp4v"), self.fps, (self.width_px, height_px)
            )
            if not self._writer.isOpened():
                _log.warning("cannot open a video writer for %s; no video", self.path)
                self._writer = False
        if self._writer:
            self._writer.write(small)
            self._subtitle(self.frames_written, lines, time_s)
            self.frames_written += 1

    def _subtitle(self, index: int, lines: Sequence[str], time_s: float | None) -> None:
        def stamp(seconds: float) -> str:
            ms = round(seconds * 1000.0)
            return f"{ms // 3_600_000:02d}:{ms // 60_000 % 60:02d}:{ms // 1000 % 60:02d},{ms % 1000:03d}"

        head = f"uasnav frame {index}"
        if time_s is not None and math.isfinite(time_s):
            head += f" [time_s: {time_s:.3f}]"
        if index == 0:
            if self.camera_hfov_deg is not None:
                head += f" [hfov_deg: {self.camera_hfov_deg:.4f}]"
            if self.camera_pitch_deg is not None:
                head += f" [pitch_deg: {self.camera_pitch_deg:.3f}]"
        text = "\n".join([head, *(line for line in lines if line.strip())])
        self._subtitles.append(
            f"{index + 1}\n{stamp(index / self.fps)} --> {stamp((index + 1) / self.fps)}\n{text}\n"
        )

    def close(self) -> str | None:
        """Finalise the file; its name, or None without frames or when it cannot be read back (``problem``)."""
        if self._writer:
            self._writer.release()
        self._writer = None
        if not self.frames_written:
            return None
        if self._subtitles:
            try:
                self.subtitles_path.write_text("\n".join(self._subtitles), encoding="utf-8")
            except OSError as error:
                self.problem = f"its subtitles {self.subtitles_path.name}: {error.strerror or error}"
                return None
        problem = _mp4_problem(self.path)
        if problem is not None:  # OpenCV's writer says nothing of a failed write
            self.problem = problem
            return None
        return self.path.name


def _mp4_problem(path: Path) -> str | None:
    """Why an MP4 file is not whole (absent, a top-level box cut short, no ``moov`` index), or None."""
    try:
        size = path.stat().st_size
        boxes = set()
        with path.open("rb") as handle:
            offset = 0
            while offset < size:
                handle.seek(offset)
                head = handle.read(16)
                if len(head) < 8:
                    return "cut short"
                length, kind = int.from_bytes(head[:4], "big"), head[4:8]
                if length == 1 and len(head) == 16:  # a 64-bit size
                    length = int.from_bytes(head[8:16], "big")
                if length < 8 or offset + length > size:
                    return "cut short"
                boxes.add(kind)
                offset += length
    except OSError as error:
        return error.strerror or str(error)
    return None if b"moov" in boxes else "no index (moov): not finalised"


__all__ = [
    "RESULT_SCHEMA_VERSION",
    "RUN_STATUSES",
    "TRUTH_COLUMNS",
    "MissionResult",
    "MosaicBackground",
    "RunStatus",
    "TruthSample",
    "VideoRecorder",
    "copy_if_exists",
    "horizontal_path_length_m",
    "latency_percentiles",
    "plot_trajectory",
    "read_result_json",
    "read_truth_csv",
    "result_status",
    "write_navigation_log",
    "write_result_json",
    "write_truth_csv",
]
