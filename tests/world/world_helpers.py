"""Helpers of the world tests: the shared real imagery, synthetic textures and markers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

SHARED_DATA = Path(__file__).parents[2] / ".." / "shared" / "data"
NAIP_DIR = SHARED_DATA / "naip-two-dates"
NAIP_2016 = NAIP_DIR / "m_4709963_se_14_1_20160816.tif"
NAIP_2020 = NAIP_DIR / "m_4709963_se_14_1_20200831.tif"


def textured_image(width_px: int, height_px: int, seed: int = 0) -> np.ndarray:
    """A smooth random texture (values 20..90) so that markers (255) stand out; uint8 [H, W, 3]."""
    rng = np.random.default_rng(seed)
    import cv2

    coarse = rng.integers(20, 90, size=(max(2, height_px // 8), max(2, width_px // 8), 3), dtype=np.uint8)
    return np.ascontiguousarray(cv2.resize(coarse, (width_px, height_px), interpolation=cv2.INTER_LINEAR))


MARKER_BACKGROUND = 100


def draw_marker(image_rgb: np.ndarray, col: int, row: int, *, half_px: int = 1, pad_px: int = 12) -> None:
    """A bright (2*half+1)^2 square centred on pixel (col, row), on a flat grey pad (in place)."""
    r0, r1 = max(0, row - pad_px), row + pad_px + 1
    c0, c1 = max(0, col - pad_px), col + pad_px + 1
    image_rgb[r0:r1, c0:c1] = MARKER_BACKGROUND
    image_rgb[row - half_px : row + half_px + 1, col - half_px : col + half_px + 1] = 255


def marker_centroid(image_rgb: np.ndarray, threshold: float = MARKER_BACKGROUND + 4) -> tuple[float, float]:
    """(col, row) centroid of the marker, weighted by brightness above its pad."""
    gray = image_rgb.astype(np.float64).mean(axis=2)
    weight = np.where(gray > threshold, gray - MARKER_BACKGROUND, 0.0)
    if weight.sum() == 0:
        raise AssertionError("no marker pixels found")
    rows, cols = np.indices(gray.shape)
    return float((cols * weight).sum() / weight.sum()), float((rows * weight).sum() / weight.sum())
