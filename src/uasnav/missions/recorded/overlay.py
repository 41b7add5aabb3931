"""Pictures of located photos and replayed flights over the world's map.

* :func:`write_photo_overlay`: one photo's usable ground footprint (yellow) and the rectified
  view that was matched (cyan) on the reference mosaic, placed at the located camera (green
  cross) or, when refused, at the true camera (red circle) if known; the true camera too.
* :func:`plot_replay`: the per-frame recognition over time and the fused position error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

MAX_SIDE_PX = 900
_MARGIN_M = 15.0


def _map_crop(world: Any, points_en_m: NDArray[np.float64]) -> tuple[NDArray[np.uint8], Any]:
    """A BGR crop of the reference mosaic around ENU points, and ENU -> crop pixel."""
    mosaic = world.mosaic()
    image = mosaic.image_rgb
    height, width = image.shape[:2]
    cols, rows = mosaic.pixel_from_enu(points_en_m[:, 0], points_en_m[:, 1])
    gsd = float(mosaic.georef.gsd_m)
    margin = _MARGIN_M / gsd
    c0 = int(max(0, math.floor(np.min(cols) - margin)))
    c1 = int(min(width, math.ceil(np.max(cols) + margin)))
    r0 = int(max(0, math.floor(np.min(rows) - margin)))
    r1 = int(min(height, math.ceil(np.max(rows) + margin)))
    if c1 - c0 < 8 or r1 - r0 < 8:  # everything is off the map: show the whole map
        c0, c1, r0, r1 = 0, width, 0, height
    crop = np.ascontiguousarray(image[r0:r1, c0:c1, ::-1])
    scale = min(1.0, MAX_SIDE_PX / max(crop.shape[:2]))
    if scale < 1.0:
        crop = cv2.resize(
            crop,
            (max(1, round(crop.shape[1] * scale)), max(1, round(crop.shape[0] * scale))),
            interpolation=cv2.INTER_AREA,
        )

    def to_px(en: NDArray[np.float64]) -> NDArray[np.int32]:
        c, r = mosaic.pixel_from_enu(en[:, 0], en[:, 1])
        cols_px = (np.asarray(c, np.float64) - c0 + 0.5) * scale - 0.5
        rows_px = (np.asarray(r, np.float64) - r0 + 0.5) * scale - 0.5
        return np.asarray(np.round(np.c_[cols_px, rows_px]), dtype=np.int32)

    return crop, to_px


def _text(image: NDArray[np.uint8], lines: Sequence[str]) -> None:
    for i, line in enumerate(lines):
        y = 18 + 18 * i
        cv2.putText(image, line, (6, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(image, line, (6, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)


def write_photo_overlay(path: Path, world: Any, result: Any, outcome: Any) -> Path:
    """``path`` (PNG): the photo's footprint on the map (module docstring)."""
    plan = outcome.plan
    truth = None
    if math.isfinite(result.truth_east_m):
        truth = np.array([result.truth_east_m, result.truth_north_m])
    camera = np.array([result.east_m, result.north_m]) if result.status == "located" else truth
    points = [p for p in (camera, truth) if p is not None]
    footprint = view = None
    if camera is not None and plan is not None:
        footprint = plan.footprint_en_m + camera
        view = plan.view_corners_en_m + camera
        points.extend([footprint, view])
    if not points:
        points = [np.array([[world.grid.center_east_m, world.grid.center_north_m]])]
    crop, to_px = _map_crop(world, np.vstack([np.atleast_2d(p) for p in points]))
    if footprint is not None and view is not None:
        cv2.polylines(crop, [to_px(footprint)], True, (0, 220, 255), 2, cv2.LINE_AA)
        cv2.polylines(crop, [to_px(view)], True, (255, 255, 0), 1, cv2.LINE_AA)
    if truth is not None:
        cv2.circle(crop, tuple(int(v) for v in to_px(truth[None])[0]), 7, (0, 0, 255), 2, cv2.LINE_AA)
    if result.status == "located":
        centre = tuple(int(v) for v in to_px(np.array([[result.east_m, result.north_m]]))[0])
        cv2.drawMarker(crop, centre, (0, 255, 0), cv2.MARKER_CROSS, 16, 2, cv2.LINE_AA)
    lines = [result.file, f"{result.status}" + (f" {result.landmark}" if result.landmark else "")]
    if math.isfinite(result.error_m):
        lines.append(f"error {result.error_m:.2f} m")
    if result.reason:
        lines.append(result.reason[:90])
    _text(crop, lines)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), crop)
    return path


def plot_replay(path: Path, frames: Sequence[Any], *, title: str = "") -> Path:
    """``path`` (PNG): recognised frames over time, and the fused and per-frame position errors."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8, 5.5), dpi=110)
    top, bottom = figure.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [1, 2.2]})
    t = np.array([f.time_s for f in frames])
    recognised = np.array([1.0 if f.recognised else 0.0 for f in frames])
    if len(t):
        window = max(1, min(len(t), 9))
        rate = np.convolve(recognised, np.ones(window) / window, mode="same")
        top.plot(t, recognised, "|", color="tab:blue", markersize=8, label="recognised frame")
        top.plot(t, rate, "-", color="tab:blue", lw=1.2, label=f"rate ({window}-frame mean)")
    top.set_ylim(-0.1, 1.1)
    top.set_ylabel("recognised")
    top.legend(loc="lower right", fontsize=7)
    fused = np.array([f.fused_error_m for f in frames])
    single = np.array([f.frame_error_m for f in frames])
    bottom.plot(t, fused, "-", color="tab:orange", lw=1.4, label="fused position error")
    bottom.plot(t, single, ".", color="tab:green", markersize=3, label="per-frame position error")
    bottom.set_xlabel("time (s, the log's clock)")
    bottom.set_ylabel("error (m)")
    finite = np.concatenate([fused[np.isfinite(fused)], single[np.isfinite(single)]])
    if finite.size:
        bottom.set_ylim(0, max(1.0, float(np.percentile(finite, 98)) * 1.2))
    bottom.legend(loc="upper right", fontsize=7)
    top.set_title(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    return path


__all__ = ["plot_replay", "write_photo_overlay"]
