"""Small geometry helpers in layout metres, and drawing them into pixel rasters.

Pixel convention: pixel ``(col, row)`` is centred at ``((col + 0.5) * gsd, (row + 0.5) * gsd)``
layout metres. cv2 draws with ``SHIFT`` fractional bits for sub-pixel vertex accuracy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from uasnav.world.procedural.objects import Point

SHIFT = 3
_SCALE = float(1 << SHIFT)


def to_px_fixed(points_m: np.ndarray | Sequence[Point], gsd_m: float) -> np.ndarray:
    """int32 [N, 2] cv2 fixed-point pixel coordinates of points in metres [N, 2]."""
    pts = np.asarray(points_m, dtype=np.float64)
    return np.round((pts / gsd_m - 0.5) * _SCALE).astype(np.int32)


def fill_polygon(
    raster: np.ndarray, points_m: np.ndarray | Sequence[Point], gsd_m: float, value: float
) -> None:
    """Fill a simple polygon (metres [N, 2]) with ``value`` in place."""
    cv2.fillPoly(raster, [to_px_fixed(points_m, gsd_m)], value, lineType=cv2.LINE_8, shift=SHIFT)


def draw_polyline(
    raster: np.ndarray, points_m: np.ndarray | Sequence[Point], gsd_m: float, value: float, width_m: float
) -> None:
    """Draw a thick open polyline (round joins and caps) with ``value``."""
    thickness = max(1, round(width_m / gsd_m))
    cv2.polylines(
        raster,
        [to_px_fixed(points_m, gsd_m)],
        False,
        value,
        thickness=thickness,
        lineType=cv2.LINE_8,
        shift=SHIFT,
    )


def fill_circle(raster: np.ndarray, center_m: Point, radius_m: float, gsd_m: float, value: float) -> None:
    c = to_px_fixed([center_m], gsd_m)[0]
    cv2.circle(raster, (int(c[0]), int(c[1])), round(radius_m / gsd_m * _SCALE), value, -1, cv2.LINE_8, SHIFT)


def rect_corners(center_m: Point, half_length_m: float, half_width_m: float, angle_rad: float) -> np.ndarray:
    """float64 [4, 2] corners of a rotated rectangle (length along ``angle_rad``)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    u = np.array([c, s]) * half_length_m
    v = np.array([-s, c]) * half_width_m
    p = np.asarray(center_m, dtype=np.float64)
    return np.array([p - u - v, p + u - v, p + u + v, p - u + v])


def local_to_world(origin_m: Point, angle_rad: float, u_m: float, v_m: float) -> Point:
    """Point at (u along ``angle_rad``, v to its right, i.e. +90 deg) from ``origin_m``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return (origin_m[0] + u_m * c - v_m * s, origin_m[1] + u_m * s + v_m * c)


def polyline_frames(points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(arc length [N], unit tangents [N, 2], unit right-normals [N, 2]) of a polyline [N, 2]."""
    pts = np.asarray(points_m, dtype=np.float64)
    seg = np.diff(pts, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    arc = np.concatenate([[0.0], np.cumsum(seg_len)])
    tangent = np.gradient(pts, axis=0)
    tangent /= np.maximum(np.hypot(tangent[:, 0], tangent[:, 1]), 1e-9)[:, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    return arc, tangent, normal


def sample_polyline(points_m: np.ndarray, arc_m: np.ndarray, s_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(point [2], unit tangent [2]) at arc length ``s_m`` along a polyline with arc lengths."""
    x = np.interp(s_m, arc_m, points_m[:, 0])
    y = np.interp(s_m, arc_m, points_m[:, 1])
    i = int(np.clip(np.searchsorted(arc_m, s_m), 1, len(arc_m) - 1))
    t = points_m[i] - points_m[i - 1]
    t = t / max(float(np.hypot(*t)), 1e-9)
    return np.array([x, y]), t


def segment_intersections(a: np.ndarray, b: np.ndarray) -> list[tuple[float, float, Point]]:
    """Crossings of two polylines: (arc length on a, arc length on b, point) for each."""
    arc_a, _, _ = polyline_frames(a)
    arc_b, _, _ = polyline_frames(b)
    p, r = a[:-1], np.diff(a, axis=0)
    q, s = b[:-1], np.diff(b, axis=0)
    # Solve p + t r = q + u s for every segment pair, vectorised.
    rxs = r[:, None, 0] * s[None, :, 1] - r[:, None, 1] * s[None, :, 0]
    qp = q[None, :, :] - p[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[None, :, 1] - qp[..., 1] * s[None, :, 0]) / rxs
        u = (qp[..., 0] * r[:, None, 1] - qp[..., 1] * r[:, None, 0]) / rxs
    hit = (np.abs(rxs) > 1e-12) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    result = []
    for i, j in zip(*np.nonzero(hit), strict=True):
        ti, uj = float(t[i, j]), float(u[i, j])
        seg_a = arc_a[i + 1] - arc_a[i]
        seg_b = arc_b[j + 1] - arc_b[j]
        point = p[i] + ti * r[i]
        result.append((arc_a[i] + ti * seg_a, arc_b[j] + uj * seg_b, (float(point[0]), float(point[1]))))
    return result


def pixel_grid(bbox: tuple[int, int, int, int], gsd_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Metre coordinates (x [1, w], y [h, 1]) of pixel centres in ``bbox`` = (r0, r1, c0, c1)."""
    r0, r1, c0, c1 = bbox
    x = ((np.arange(c0, c1, dtype=np.float32) + 0.5) * gsd_m)[None, :]
    y = ((np.arange(r0, r1, dtype=np.float32) + 0.5) * gsd_m)[:, None]
    return x, y


def bbox_px(
    points_m: np.ndarray, gsd_m: float, shape: tuple[int, int], pad_m: float = 0.0
) -> tuple[int, int, int, int] | None:
    """Clipped pixel bbox (r0, r1, c0, c1) of points [N, 2] padded by ``pad_m``; None if empty."""
    pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
    c0 = max(0, math.floor((pts[:, 0].min() - pad_m) / gsd_m))
    c1 = min(shape[1], math.ceil((pts[:, 0].max() + pad_m) / gsd_m) + 1)
    r0 = max(0, math.floor((pts[:, 1].min() - pad_m) / gsd_m))
    r1 = min(shape[0], math.ceil((pts[:, 1].max() + pad_m) / gsd_m) + 1)
    if r0 >= r1 or c0 >= c1:
        return None
    return (r0, r1, c0, c1)


__all__ = [
    "SHIFT",
    "bbox_px",
    "draw_polyline",
    "fill_circle",
    "fill_polygon",
    "local_to_world",
    "pixel_grid",
    "polyline_frames",
    "rect_corners",
    "sample_polyline",
    "segment_intersections",
    "to_px_fixed",
]
