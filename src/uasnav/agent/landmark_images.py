"""Landmark observations for the grid environment: ``[N, H, W, 3]`` uint8 RGB, one per landmark.

Two sources:

* :func:`from_world` — the world's matching tiles (``world.landmark_tile(lm, kind="match")``,
  640x480, 96 m x 72 m) downsampled to the environment's resolution.
* :func:`synthetic_landmarks` — a seeded synthetic aerial-like mosaic (smooth colour field,
  roads, rectangular roofs) cut into overlapping tiles with the same footprint as the world's
  tiles. Used by tests and until a world folder exists; like real tiles, neighbours overlap
  (a 96 m wide tile every 40 m), so the network must tell landmarks apart from shared content.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from uasnav.errors import ConfigError, WorldError
from uasnav.world.grid import LandmarkGrid

#: Default footprint of a landmark tile (metres east-west, north-south): the world's matching tile.
DEFAULT_FOOTPRINT_M: tuple[float, float] = (96.0, 72.0)
#: Default observation resolution (width, height) in pixels: 4:3 like the matching tile.
DEFAULT_SIZE_PX: tuple[int, int] = (64, 48)


@dataclass(frozen=True)
class LandmarkImages:
    """Observations ``images_rgb [N, H, W, 3]`` uint8 and, when known, the mosaic they came from.

    ``mosaic_rgb [Hm, Wm, 3]`` with ``mosaic_gsd_m`` and the ENU of its top-left corner
    (``mosaic_origin_enu_m``) lets plots draw the policy over the ground.
    """

    images_rgb: npt.NDArray[np.uint8]
    mosaic_rgb: npt.NDArray[np.uint8] | None = None
    mosaic_gsd_m: float | None = None
    mosaic_origin_enu_m: tuple[float, float] | None = None
    source: str = "unknown"


def validate_images(grid: LandmarkGrid, images_rgb: Any) -> npt.NDArray[np.uint8]:
    """Check ``images_rgb`` is ``[grid.size, H, W, 3]`` uint8 and return it (read-only copy)."""
    array = np.asarray(images_rgb)
    if array.dtype != np.uint8 or array.ndim != 4 or array.shape[-1] != 3:
        raise ConfigError(
            f"landmark observations must be uint8 [N, H, W, 3], got {array.dtype} {list(array.shape)}"
        )
    if array.shape[0] != grid.size:
        raise ConfigError(
            f"got {array.shape[0]} landmark observations for a {grid.rows} x {grid.cols} grid "
            f"({grid.size} landmarks): pass one image per landmark in index order"
        )
    out = np.ascontiguousarray(array).copy()
    out.setflags(write=False)
    return out


def resize_rgb(image_rgb: npt.NDArray[np.uint8], size_px: tuple[int, int]) -> npt.NDArray[np.uint8]:
    """Area-average downsample (or linear upsample) to ``size_px = (width, height)``."""
    width, height = size_px
    shrinking = width < image_rgb.shape[1] and height < image_rgb.shape[0]
    interpolation = cv2.INTER_AREA if shrinking else cv2.INTER_LINEAR
    return np.asarray(cv2.resize(image_rgb, (width, height), interpolation=interpolation), dtype=np.uint8)


def from_world(
    world: Any, size_px: tuple[int, int] = DEFAULT_SIZE_PX, *, condition: Any = None
) -> LandmarkImages:
    """The world's matching tiles at ``size_px``; ``world`` is a ``uasnav.world.World``."""
    grid: LandmarkGrid = world.grid
    images = []
    for landmark in grid.landmarks:
        try:
            tile = world.landmark_tile(landmark, condition=condition, kind="match")
        except TypeError:  # a World without condition support
            tile = world.landmark_tile(landmark, kind="match")
        tile = np.asarray(tile)
        if tile.dtype != np.uint8 or tile.ndim != 3 or tile.shape[2] != 3:
            raise WorldError(
                f"landmark tile {landmark.id} is {tile.dtype} {list(tile.shape)}, expected uint8 RGB"
            )
        images.append(resize_rgb(tile, size_px))
    mosaic_rgb = None
    gsd_m = None
    origin = None
    try:
        mosaic = world.mosaic(condition) if condition is not None else world.mosaic(world.reference_condition)
        mosaic_rgb = np.asarray(mosaic.image_rgb)
        gsd_m = float(mosaic.georef.gsd_m)
        east0, north0 = mosaic.enu_from_pixel(-0.5, -0.5)
        origin = (float(east0), float(north0))
    except Exception:  # the mosaic only decorates plots; a world without one still trains
        mosaic_rgb, gsd_m, origin = None, None, None
    return LandmarkImages(
        images_rgb=validate_images(grid, np.stack(images)),
        mosaic_rgb=mosaic_rgb,
        mosaic_gsd_m=gsd_m,
        mosaic_origin_enu_m=origin,
        source=f"world:{getattr(world, 'root', '?')}",
    )


def _smooth_noise(
    rng: np.random.Generator, shape: tuple[int, int], scale_px: float
) -> npt.NDArray[np.float32]:
    """Band-limited noise in [0, 1]: white noise blurred with a Gaussian of ``scale_px``."""
    noise = rng.standard_normal(shape).astype(np.float32)
    blurred = cv2.GaussianBlur(noise, (0, 0), sigmaX=scale_px, sigmaY=scale_px)
    blurred -= blurred.min()
    peak = float(blurred.max())
    return np.asarray(blurred / peak if peak > 0 else blurred, dtype=np.float32)


def synthetic_mosaic(
    grid: LandmarkGrid,
    *,
    seed: int = 0,
    gsd_m: float = 0.5,
    margin_m: tuple[float, float] = (48.0, 36.0),
) -> tuple[npt.NDArray[np.uint8], tuple[float, float]]:
    """A seeded aerial-like RGB mosaic covering the grid plus ``margin_m`` on each side.

    Returns ``(mosaic_rgb [Hm, Wm, 3], top-left corner ENU (east_m, north_m))``.
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    extent_east_m, extent_north_m = grid.extent_m
    width_m = extent_east_m + 2 * margin_m[0]
    height_m = extent_north_m + 2 * margin_m[1]
    width_px, height_px = round(width_m / gsd_m), round(height_m / gsd_m)
    # Ground: grass/soil colour field varying over ~20 m.
    field = np.stack([_smooth_noise(rng, (height_px, width_px), 20.0 / gsd_m) for _ in range(3)], axis=-1)
    base = np.array([70.0, 110.0, 60.0], dtype=np.float32)
    span = np.array([80.0, 60.0, 50.0], dtype=np.float32)
    image = base + span * (field - 0.5) * 2.0
    image += 25.0 * (_smooth_noise(rng, (height_px, width_px), 1.5 / gsd_m)[..., None] - 0.5)
    # Roads: a few long straight grey lines at random positions and angles.
    for _ in range(max(3, (grid.rows + grid.cols) // 2)):
        p0 = (int(rng.integers(0, width_px)), int(rng.integers(0, height_px)))
        angle = rng.uniform(0, np.pi)
        length = 2 * max(width_px, height_px)
        p1 = (int(p0[0] + length * np.cos(angle)), int(p0[1] + length * np.sin(angle)))
        p2 = (int(p0[0] - length * np.cos(angle)), int(p0[1] - length * np.sin(angle)))
        grey = float(rng.uniform(90, 140))
        cv2.line(image, p1, p2, (grey, grey, grey), thickness=max(1, round(7.0 / gsd_m)))
    # Roofs: rectangles of random size, colour and orientation.
    houses = int(width_m * height_m / 600.0)
    for _ in range(houses):
        centre = (float(rng.uniform(0, width_px)), float(rng.uniform(0, height_px)))
        size = (float(rng.uniform(8, 20) / gsd_m), float(rng.uniform(8, 16) / gsd_m))
        box = cv2.boxPoints((centre, size, float(rng.uniform(0, 180))))
        colour = tuple(float(v) for v in rng.uniform(40, 230, size=3))
        cv2.fillPoly(image, [np.round(box).astype(np.int32)], colour)
    mosaic = np.clip(image, 0, 255).astype(np.uint8)
    origin_east_m = grid.center_east_m - width_m / 2.0
    origin_north_m = grid.center_north_m + height_m / 2.0
    return mosaic, (origin_east_m, origin_north_m)


def crop_tiles(
    grid: LandmarkGrid,
    mosaic_rgb: npt.NDArray[np.uint8],
    origin_enu_m: tuple[float, float],
    gsd_m: float,
    *,
    footprint_m: tuple[float, float] = DEFAULT_FOOTPRINT_M,
    size_px: tuple[int, int] = DEFAULT_SIZE_PX,
) -> npt.NDArray[np.uint8]:
    """North-up tiles of ``footprint_m`` centred on each landmark, resized: ``[N, H, W, 3]``."""
    half_w_px = footprint_m[0] / gsd_m / 2.0
    half_h_px = footprint_m[1] / gsd_m / 2.0
    tiles = []
    for landmark in grid.landmarks:
        # Pixel convention: pixel (c, r) is centred at east0 + (c + 0.5) * gsd.
        col_c = (landmark.center_east_m - origin_enu_m[0]) / gsd_m - 0.5
        row_c = (origin_enu_m[1] - landmark.center_north_m) / gsd_m - 0.5
        c0, c1 = round(col_c - half_w_px + 0.5), round(col_c + half_w_px + 0.5)
        r0, r1 = round(row_c - half_h_px + 0.5), round(row_c + half_h_px + 0.5)
        if c0 < 0 or r0 < 0 or c1 > mosaic_rgb.shape[1] or r1 > mosaic_rgb.shape[0]:
            raise WorldError(
                f"landmark {landmark.id} tile (cols {c0}..{c1}, rows {r0}..{r1}) leaves the "
                f"{mosaic_rgb.shape[1]}x{mosaic_rgb.shape[0]} mosaic: widen its margin"
            )
        tiles.append(resize_rgb(np.ascontiguousarray(mosaic_rgb[r0:r1, c0:c1]), size_px))
    return np.stack(tiles)


def synthetic_landmarks(
    grid: LandmarkGrid,
    *,
    size_px: tuple[int, int] = DEFAULT_SIZE_PX,
    seed: int = 0,
    footprint_m: tuple[float, float] = DEFAULT_FOOTPRINT_M,
    gsd_m: float = 0.5,
) -> LandmarkImages:
    """Seeded synthetic landmark observations (see module docstring)."""
    margin_m = (footprint_m[0] / 2.0 + gsd_m, footprint_m[1] / 2.0 + gsd_m)
    mosaic, origin = synthetic_mosaic(grid, seed=seed, gsd_m=gsd_m, margin_m=margin_m)
    images = crop_tiles(grid, mosaic, origin, gsd_m, footprint_m=footprint_m, size_px=size_px)
    return LandmarkImages(
        images_rgb=validate_images(grid, images),
        mosaic_rgb=mosaic,
        mosaic_gsd_m=gsd_m,
        mosaic_origin_enu_m=origin,
        source=f"synthetic:seed={seed}",
    )


__all__ = [
    "DEFAULT_FOOTPRINT_M",
    "DEFAULT_SIZE_PX",
    "LandmarkImages",
    "crop_tiles",
    "from_world",
    "resize_rgb",
    "synthetic_landmarks",
    "synthetic_mosaic",
    "validate_images",
]
