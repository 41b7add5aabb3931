"""``uasnav locate``: where real photos were taken, from the map alone.

For each photo: its camera (:mod:`.photo_cameras`), decoded at the resolution the view needs,
rectified to the level view at the tiles' GSD and recognised (:class:`~uasnav.vision.rectified.
RectifyingRecognizer`) among ``near`` and its 8 neighbours, or among the whole map (retrieval,
then verification: relocalisation). The result is the **camera's** ground position (where the
drone was), not the centre of what it saw.

Written into the results folder:

* ``locate.csv``: ``file,status,landmark,east_m,north_m,lat,lon,confidence,error_m``: ``status``
  ``located`` or ``refused``; ``landmark`` the landmark whose tile the photo matched (the one its
  view shows: for a tilted camera a cell or two ahead of it); ``east_m, north_m`` the camera in the
  world's ENU and ``lat, lon`` in WGS84; ``error_m`` the distance to the truth when there is one;
  empty cells where there is nothing to say;
* ``result.json`` (``kind: locate``, :data:`LOCATE_SCHEMA_VERSION`): the settings, the counts,
  error percentiles, timing, and every photo's row with its reason and camera source;
* ``overlays/<photo>.png``: the photo's footprint and view on the map, the located and true camera.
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
from typing import Any

import numpy as np

from uasnav.errors import ConfigError
from uasnav.link.recorded.photo import decode_photo
from uasnav.missions.recorded.photo_cameras import PhotoCamera, decode_reduction
from uasnav.vision.rectified import CameraView, RectifiedRecognition, RectifyingRecognizer
from uasnav.world.grid import ALL_DIRECTIONS

logger = logging.getLogger(__name__)

LOCATE_SCHEMA_VERSION = 1
LOCATE_COLUMNS = ("file", "status", "landmark", "east_m", "north_m", "lat", "lon", "confidence", "error_m")
#: a located photo within this of its truth is "right" in ``uasnav bench photos``
RIGHT_RADIUS_M = 5.0


@dataclass
class PhotoResult:
    """One photo's outcome (a ``locate.csv`` row plus what result.json adds)."""

    file: str
    status: str
    landmark: str = ""
    east_m: float = math.nan
    north_m: float = math.nan
    lat: float = math.nan
    lon: float = math.nan
    confidence: float = math.nan
    error_m: float = math.nan
    reason: str = ""
    camera_source: str = ""
    truth_source: str = ""
    truth_east_m: float = math.nan
    truth_north_m: float = math.nan
    decode_reduction: int = 1
    view_px: tuple[int, int] | None = None
    time_s: float = math.nan


@dataclass
class LocateReport:
    """Every photo's result and the run's settings and timing."""

    world: str
    preset: str
    near: str | None
    photos: list[PhotoResult] = field(default_factory=list)
    wall_time_s: float = 0.0
    build_s: float = 0.0
    #: the stop signal that ended the run early (``SIGINT``, ``SIGTERM``), or None
    interrupted_by: str | None = None

    @property
    def located(self) -> list[PhotoResult]:
        return [p for p in self.photos if p.status == "located"]

    def summary(self, right_radius_m: float = RIGHT_RADIUS_M) -> dict[str, Any]:
        """Counts (located right / wrong, refused), error percentiles and time per photo."""
        errors = [p.error_m for p in self.located if math.isfinite(p.error_m)]
        with_truth = [p for p in self.photos if math.isfinite(p.truth_east_m)]
        right = [p for p in self.located if math.isfinite(p.error_m) and p.error_m <= right_radius_m]
        wrong = [p for p in self.located if math.isfinite(p.error_m) and p.error_m > right_radius_m]
        times = [p.time_s for p in self.photos if math.isfinite(p.time_s)]

        def percentiles(values: Sequence[float]) -> dict[str, float | None]:
            if not values:
                return {"p50": None, "p90": None, "p95": None, "max": None}
            p50, p90, p95 = np.percentile(values, [50, 90, 95])
            return {"p50": float(p50), "p90": float(p90), "p95": float(p95), "max": float(max(values))}

        return {
            "photos": len(self.photos),
            "located": len(self.located),
            "refused": len(self.photos) - len(self.located),
            "with_truth": len(with_truth),
            "right": len(right),
            "wrong": len(wrong),
            "right_radius_m": right_radius_m,
            "right_fraction": len(right) / len(with_truth) if with_truth else None,
            "error_m": percentiles(errors),
            "time_per_photo_s": percentiles(times),
        }


def build_recognizer(world: Any, preset_name: str) -> RectifyingRecognizer:
    """The world's recogniser with a named preset (or a cascade ``a>b``) behind the rectification."""
    from uasnav.vision.recognizer import CascadeRecognizer, LandmarkRecognizer, preset_chain

    stages = [LandmarkRecognizer.from_world(world, config) for config in preset_chain(preset_name)]
    return RectifyingRecognizer(stages[0] if len(stages) == 1 else CascadeRecognizer(stages))


def near_candidates(world: Any, near: str) -> list[str]:
    """``near`` and its (up to 8) neighbours."""
    grid = world.grid
    try:
        landmark = grid.landmark(near)
    except Exception:
        raise ConfigError(
            f"--near {near!r} is not a landmark of this world (ids like r0c0 .. {grid.landmarks[-1].id})"
        ) from None
    return [landmark.id, *(lm.id for lm in grid.neighbours(landmark, ALL_DIRECTIONS).values())]


def locate_one(
    photo: PhotoCamera,
    recognizer: RectifyingRecognizer,
    world: Any,
    candidates: Sequence[str] | None,
) -> tuple[PhotoResult, RectifiedRecognition]:
    """Decode, rectify, recognise one photo: its result row and the recognition."""
    started = time.perf_counter()
    reduce = decode_reduction(photo.view, recognizer.tile_gsd_m)
    image = decode_photo(photo.path, reduce=reduce)
    camera = photo.view.camera
    if (image.shape[1], image.shape[0]) != (camera.width_px, camera.height_px):
        camera = camera.resized(image.shape[1], image.shape[0])
    view = CameraView(camera, photo.view.ned_from_camera, photo.view.height_m, photo.view.heading_known)
    if candidates is None:
        outcome = recognizer.relocalise(image, view)
    else:
        outcome = recognizer.recognise(image, candidates, view)
    result = PhotoResult(
        file=photo.path.name,
        status="refused",
        reason=outcome.reason,
        camera_source=photo.source,
        truth_source=photo.truth_source,
        truth_east_m=photo.truth_east_m,
        truth_north_m=photo.truth_north_m,
        decode_reduction=reduce,
        view_px=None if outcome.plan is None else outcome.plan.size_px,
    )
    recognition = outcome.recognition
    if recognition is not None:
        landmark = world.grid.landmark(recognition.landmark_id)
        east = landmark.center_east_m + float(recognition.best.offset_east_m)
        north = landmark.center_north_m + float(recognition.best.offset_north_m)
        lat, lon, _ = world.georef.geodetic_from_enu_point(east, north, 0.0)
        result.status = "located"
        result.landmark = recognition.landmark_id
        result.east_m, result.north_m, result.lat, result.lon = east, north, lat, lon
        result.confidence = float(recognition.confidence)
        result.reason = ""
        if photo.has_truth:
            result.error_m = math.hypot(east - photo.truth_east_m, north - photo.truth_north_m)
    result.time_s = time.perf_counter() - started
    return result, outcome


def locate_photos(
    photos: Sequence[PhotoCamera],
    world: Any,
    out: Path | None,
    *,
    preset: str = "dense",
    near: str | None = None,
    overlays: bool = True,
    progress: Callable[[PhotoResult], None] | None = None,
    stop: Any = None,
) -> LocateReport:
    """Locate every photo (module docstring); write the results into ``out`` when given.

    ``stop`` (a :class:`uasnav.signals.StopEvent`): set by SIGINT/SIGTERM, the photos located so
    far are written and the run ends (``status: interrupted``)."""
    started = time.perf_counter()
    candidates = near_candidates(world, near) if near is not None else None
    recognizer = build_recognizer(world, preset)
    report = LocateReport(world=str(world.root), preset=preset, near=near)
    report.build_s = time.perf_counter() - started
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    if stop is not None:
        stop.started()  # from here a signal ends the loop, and what was located is written
    for photo in photos:
        if stop is not None and stop.is_set():
            report.interrupted_by = stop.signal_name or "SIGINT"
            break
        result, outcome = locate_one(photo, recognizer, world, candidates)
        report.photos.append(result)
        if out is not None and overlays:
            from uasnav.missions.recorded.overlay import write_photo_overlay

            try:
                write_photo_overlay(out / "overlays" / f"{photo.path.stem}.png", world, result, outcome)
            except Exception as error:  # a picture must not lose the result
                logger.warning("overlay of %s failed: %s", photo.path.name, error)
        if progress is not None:
            progress(result)
    report.wall_time_s = time.perf_counter() - started
    if out is not None:
        write_locate_results(out, report)
    return report


def write_locate_results(out: Path, report: LocateReport) -> None:
    """``locate.csv`` and ``result.json`` of ``report`` into ``out``."""
    write_locate_csv(out / "locate.csv", report.photos)
    write_locate_json(out / "result.json", report)


def _cell(value: float, digits: int) -> str:
    return f"{value:.{digits}f}" if math.isfinite(value) else ""


def write_locate_csv(path: Path, rows: Sequence[PhotoResult]) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(LOCATE_COLUMNS)
        for r in rows:
            writer.writerow(
                [
                    r.file,
                    r.status,
                    r.landmark,
                    _cell(r.east_m, 2),
                    _cell(r.north_m, 2),
                    _cell(r.lat, 8),
                    _cell(r.lon, 8),
                    _cell(r.confidence, 3),
                    _cell(r.error_m, 2),
                ]
            )


def _json_safe(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def write_locate_json(path: Path, report: LocateReport) -> None:
    data = {
        "schema_version": LOCATE_SCHEMA_VERSION,
        "kind": "locate",
        "status": "interrupted" if report.interrupted_by else "complete",
        "signal": report.interrupted_by,
        "world": report.world,
        "preset": report.preset,
        "near": report.near,
        "summary": report.summary(),
        "build_s": report.build_s,
        "wall_time_s": report.wall_time_s,
        "files": {"table": "locate.csv", "overlays": "overlays/"},
        "photos": [asdict(p) for p in report.photos],
    }
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(_json_safe(data), indent=1) + "\n", encoding="utf-8")
    tmp.replace(path)


__all__ = [
    "LOCATE_COLUMNS",
    "LOCATE_SCHEMA_VERSION",
    "RIGHT_RADIUS_M",
    "LocateReport",
    "PhotoResult",
    "build_recognizer",
    "locate_one",
    "locate_photos",
    "near_candidates",
    "write_locate_csv",
    "write_locate_json",
    "write_locate_results",
]
