"""Robust similarity (rotation, uniform scale, translation) between a live frame and a tile.

Image axes: x to the right (columns), y down (rows). A similarity ``tile_from_live`` is the 2x3
matrix ``[[s cos a, -s sin a, tx], [s sin a, s cos a, ty]]``. For a nadir camera whose image top
points along the vehicle's heading and a north-up tile, ``a`` is the vehicle heading from north,
clockwise (``yaw_ned_rad``), and ``s`` is tile pixels per live pixel (the altitude ratio when
both have the same pixel count and field of view).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from uasnav.config import FrozenModel
from uasnav.errors import VisionError
from uasnav.frames import wrap_angle_rad


class GeometryConfig(FrozenModel):
    """RANSAC for a 4-dof similarity (OpenCV 5 offers no USAC variant for this model)."""

    reprojection_threshold_px: float = Field(default=4.0, gt=0.0, le=50.0)
    reprojection_threshold_fraction: float | None = Field(
        default=None,
        gt=0.0,
        le=0.1,
        description="the RANSAC threshold as a fraction of the live frame's width; overrides the pixels",
    )
    max_iterations: int = Field(default=2000, ge=10, le=100000)
    confidence: float = Field(default=0.995, gt=0.5, lt=1.0)
    refine_iterations: int = Field(default=10, ge=0, le=100)
    min_scale: float = Field(default=0.5, gt=0.0, description="reject fits below this tile/live scale")
    max_scale: float = Field(default=2.0, gt=0.0, description="reject fits above this tile/live scale")


#: Frozen, so one shared default instance is safe.
DEFAULT_GEOMETRY = GeometryConfig()


@dataclass(frozen=True)
class SimilarityFit:
    """A verified similarity: ``tile_from_live`` float64 ``[2, 3]``, ``inlier_mask`` bool ``[M]``."""

    tile_from_live: NDArray[np.float64]
    inlier_mask: NDArray[np.bool_]

    @property
    def num_inliers(self) -> int:
        return int(self.inlier_mask.sum())

    @property
    def scale(self) -> float:
        return float(math.hypot(self.tile_from_live[0, 0], self.tile_from_live[1, 0]))

    @property
    def rotation_rad(self) -> float:
        """Rotation of the live image into the tile (the vehicle's heading for a north-up tile)."""
        return wrap_angle_rad(math.atan2(self.tile_from_live[1, 0], self.tile_from_live[0, 0]))


def similarity_matrix(scale: float, rotation_rad: float, translation_xy: ArrayLike) -> NDArray[np.float64]:
    """``[2, 3]`` similarity with the conventions of this module."""
    t = np.asarray(translation_xy, dtype=np.float64).reshape(2)
    c, s = math.cos(rotation_rad) * scale, math.sin(rotation_rad) * scale
    return np.array([[c, -s, t[0]], [s, c, t[1]]])


def apply_affine(matrix: NDArray[np.float64], points_xy: ArrayLike) -> NDArray[np.float64]:
    """Apply a ``[2, 3]`` affine to points ``[N, 2]`` (or one point ``[2]``)."""
    p = np.asarray(points_xy, dtype=np.float64)
    return p @ matrix[:, :2].T + matrix[:, 2]


def compose_affine(a_from_b: NDArray[np.float64], b_from_c: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a_from_c`` of two ``[2, 3]`` affines."""
    full_ab = np.vstack([a_from_b, [0.0, 0.0, 1.0]])
    full_bc = np.vstack([b_from_c, [0.0, 0.0, 1.0]])
    return (full_ab @ full_bc)[:2]


def estimate_similarity(
    live_xy: ArrayLike, tile_xy: ArrayLike, config: GeometryConfig = DEFAULT_GEOMETRY
) -> SimilarityFit | None:
    """Robustly fit ``tile_from_live`` to correspondences ``[M, 2]`` -> ``[M, 2]``.

    Returns None with fewer than 3 correspondences, when RANSAC finds no model, or when the
    scale lies outside ``[min_scale, max_scale]`` (a degenerate fit, e.g. all points collapsed).
    Deterministic: OpenCV seeds its RANSAC sampler identically on every call.
    """
    src = np.asarray(live_xy, dtype=np.float32).reshape(-1, 2)
    dst = np.asarray(tile_xy, dtype=np.float32).reshape(-1, 2)
    if src.shape != dst.shape:
        raise VisionError(f"correspondences must pair up, got {src.shape} live and {dst.shape} tile points")
    if src.shape[0] < 3:
        return None
    matrix, inliers = cv2.estimateAffinePartial2D(
        src,
        dst,
        method=cv2.RANSAC,
        ransacReprojThreshold=config.reprojection_threshold_px,
        maxIters=config.max_iterations,
        confidence=config.confidence,
        refineIters=config.refine_iterations,
    )
    if matrix is None or inliers is None:
        return None
    fit = SimilarityFit(np.asarray(matrix, dtype=np.float64), inliers.reshape(-1).astype(bool))
    if not (config.min_scale <= fit.scale <= config.max_scale) or fit.num_inliers < 3:
        return None
    return fit


__all__ = [
    "GeometryConfig",
    "SimilarityFit",
    "apply_affine",
    "compose_affine",
    "estimate_similarity",
    "similarity_matrix",
]
