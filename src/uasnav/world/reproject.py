"""Resample a raster in some other geodetic grid onto a north-up local ENU grid.

Used for GeoTIFFs in a geographic CRS (degree pixels are not square on the ground) and for
Web Mercator tiles. The source pixel of every output pixel is computed exactly on a coarse
lattice (ENU -> lat/lon -> source pixel) and bilinearly interpolated in between: the mapping is
smooth, so the interpolation error is far below a pixel for any lattice step used here.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np
from numpy.typing import NDArray

from uasnav.errors import WorldError
from uasnav.frames import GeoReference
from uasnav.world.georef import LOCAL_ENU_CRS, FloatArray, MosaicGeoref

#: (latitude_deg, longitude_deg) arrays -> (col, row) source pixel-centre coordinates.
PixelFromLatLon = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]

_LATTICE_STEP_PX = 16


def resample_to_enu(
    source_rgb: NDArray[np.uint8],
    source_pixel_from_latlon: PixelFromLatLon,
    georef: MosaicGeoref,
    size_px: tuple[int, int],
    *,
    source_gsd_m: float,
) -> NDArray[np.uint8]:
    """Resample ``source_rgb`` (``uint8 [h, w, 3]``) onto the north-up grid of ``georef``.

    ``size_px`` is the output (W, H). When the output is coarser than ``source_gsd_m`` the source
    is area-averaged first so that the resampling does not alias. Returns ``uint8 [H, W, 3]``;
    output pixels whose source lies off the raster are black.
    """
    if georef.crs != LOCAL_ENU_CRS or not georef.is_north_up:
        raise WorldError("resample_to_enu needs a north-up local-ENU target georeference")
    width_px, height_px = int(size_px[0]), int(size_px[1])
    step = _LATTICE_STEP_PX
    lattice_cols = np.arange(0, width_px - 1 + step, step, dtype=np.float64)
    lattice_rows = np.arange(0, height_px - 1 + step, step, dtype=np.float64)
    cc, rr = np.meshgrid(lattice_cols, lattice_rows)
    east, north = georef.enu_from_pixel(cc, rr)
    lat, lon = georef.latlon_from_enu(east, north)
    src_col, src_row = source_pixel_from_latlon(lat, lon)

    source = source_rgb
    factor = georef.gsd_m / source_gsd_m
    if factor > 1.001:
        h, w = source_rgb.shape[:2]
        small_w, small_h = max(1, round(w / factor)), max(1, round(h / factor))
        source = np.asarray(
            cv2.resize(source_rgb, (small_w, small_h), interpolation=cv2.INTER_AREA), np.uint8
        )
        kx, ky = w / small_w, h / small_h
        src_col = (src_col + 0.5) / kx - 0.5
        src_row = (src_row + 0.5) / ky - 0.5

    # Bilinear interpolation of the lattice at every output pixel: remap the lattice itself.
    gx, gy = np.meshgrid(
        np.arange(width_px, dtype=np.float32) / step, np.arange(height_px, dtype=np.float32) / step
    )
    map_x = cv2.remap(src_col.astype(np.float32), gx, gy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    map_y = cv2.remap(src_row.astype(np.float32), gx, gy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    out = cv2.remap(
        source, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0)
    )
    return np.ascontiguousarray(out, dtype=np.uint8)


def north_up_grid(
    origin: GeoReference, bounds_enu_m: tuple[float, float, float, float], gsd_m: float
) -> tuple[MosaicGeoref, tuple[int, int]]:
    """A north-up local-ENU georeference covering ``(east_min, north_min, east_max, north_max)``.

    The grid's top-left corner is at ``(east_min, north_max)``; the size is rounded down to whole
    pixels so that the grid stays inside the bounds.
    """
    east_min, north_min, east_max, north_max = bounds_enu_m
    width_px = math.floor((east_max - east_min) / gsd_m + 1e-9)
    height_px = math.floor((north_max - north_min) / gsd_m + 1e-9)
    if width_px < 2 or height_px < 2:
        raise WorldError(
            f"area east {east_min:.1f}..{east_max:.1f} m, north {north_min:.1f}..{north_max:.1f} m is under "
            f"2 x 2 pixels at {gsd_m:g} m/px; use a larger area or a finer GSD"
        )
    georef = MosaicGeoref(gsd_m=gsd_m, top_left_east_m=east_min, top_left_north_m=north_max, origin=origin)
    return georef, (width_px, height_px)


__all__ = ["PixelFromLatLon", "north_up_grid", "resample_to_enu"]
