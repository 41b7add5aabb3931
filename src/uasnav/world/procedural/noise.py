"""Seeded value-noise fields, built by upsampling small random grids (vectorised, cv2).

A field of feature size ``scale_px`` is a ``(H / scale_px) x (W / scale_px)`` grid of uniform
random values, smoothly upsampled (bicubic) and normalised to zero mean, unit std. Sums of
such octaves give the multi-scale texture of grass, asphalt, roofs and canopies.
"""

from __future__ import annotations

import cv2
import numpy as np


def value_noise(shape: tuple[int, int], scale_px: float, rng: np.random.Generator) -> np.ndarray:
    """float32 [H, W] noise with feature size ``scale_px``, zero mean and unit std."""
    rows, cols = shape
    if scale_px <= 1.0:
        return rng.standard_normal((rows, cols), dtype=np.float32)
    small = (max(2, int(rows / scale_px) + 2), max(2, int(cols / scale_px) + 2))
    grid = rng.standard_normal(small, dtype=np.float32)
    field: np.ndarray = cv2.resize(grid, (cols, rows), interpolation=cv2.INTER_CUBIC)
    sample = field[::7, ::7]  # statistics of a subsample are plenty for normalising
    std = float(sample.std()) or 1.0
    field -= float(sample.mean())
    field *= 1.0 / std
    return field


def fractal_noise(
    shape: tuple[int, int], scales_px: tuple[float, ...], weights: tuple[float, ...], rng: np.random.Generator
) -> np.ndarray:
    """float32 [H, W] weighted sum of octaves, renormalised to unit std."""
    total = np.zeros(shape, dtype=np.float32)
    for scale, weight in zip(scales_px, weights, strict=True):
        total += np.float32(weight) * value_noise(shape, scale, rng)
    std = float(total[::7, ::7].std()) or 1.0
    total *= 1.0 / std
    return total


def to_int8(field: np.ndarray, full_scale: float = 3.0) -> np.ndarray:
    """Quantise a unit-std field to int8 (``full_scale`` std maps to 127)."""
    out = np.clip(field * (127.0 / full_scale), -127, 127)
    return out.astype(np.int8)


__all__ = ["fractal_noise", "to_int8", "value_noise"]
