"""A mosaic: an RGB raster with its georeference, ENU crops and exact nadir camera views.

Everything here is one affine warp of the raster (``cv2.warpAffine`` with ``WARP_INVERSE_MAP``,
whose integer coordinates are pixel centres like ours). When the output is coarser than the mosaic
the raster is first shrunk with ``INTER_AREA`` (area averaging, no aliasing) and the warp maps into
the shrunk raster; otherwise the warp interpolates bilinearly. Sub-pixel positions are preserved:
a ground point lands at the same continuous pixel position whichever path is taken.
"""

from __future__ import annotations

import logging
import math
from collections import OrderedDict

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uasnav.errors import ConfigError, WorldError
from uasnav.frames import GeoReference
from uasnav.world.georef import (
    LOCAL_ENU_CRS,
    FloatArray,
    MosaicGeoref,
    apply_affine,
    compose_affine,
    fit_similarity,
)

logger = logging.getLogger(__name__)

#: Output coarser than the mosaic by more than this factor is area-averaged first.
_SHRINK_THRESHOLD = 1.001
_SHRINK_CACHE_SIZE = 3


class Mosaic:
    """An RGB ``uint8 [H, W, 3]`` raster with its :class:`MosaicGeoref` (read-only pixels)."""

    def __init__(
        self, image_rgb: NDArray[np.uint8], georef: MosaicGeoref, *, attribution: str | None = None
    ) -> None:
        image = np.asarray(image_rgb)
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            raise WorldError(f"a mosaic needs an RGB uint8 [H, W, 3] image, got {image.dtype} {image.shape}")
        if image.shape[0] < 2 or image.shape[1] < 2:
            raise WorldError(f"a mosaic needs at least 2 x 2 pixels, got {image.shape[1]} x {image.shape[0]}")
        image = np.ascontiguousarray(image)
        image.flags.writeable = False
        self.image_rgb: NDArray[np.uint8] = image
        self.georef = georef
        self.attribution = attribution
        self._shrunk: OrderedDict[tuple[int, int], NDArray[np.uint8]] = OrderedDict()

    def __repr__(self) -> str:
        h, w = self.shape_px[1], self.shape_px[0]
        return f"Mosaic({w}x{h} px, gsd {self.georef.gsd_m:g} m/px, crs {self.georef.crs})"

    # --- geometry ---------------------------------------------------------------------------

    @property
    def shape_px(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return (int(self.image_rgb.shape[1]), int(self.image_rgb.shape[0]))

    @property
    def gsd_m(self) -> float:
        return self.georef.gsd_m

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) on the ground in metres."""
        return (self.shape_px[0] * self.gsd_m, self.shape_px[1] * self.gsd_m)

    def bounds_enu_m(self) -> tuple[float, float, float, float]:
        """ENU bounding box of the raster's outer corners: (east_min, north_min, east_max, north_max)."""
        w, h = self.shape_px
        cols = np.array([-0.5, w - 0.5, w - 0.5, -0.5])
        rows = np.array([-0.5, -0.5, h - 0.5, h - 0.5])
        east, north = self.georef.enu_from_pixel(cols, rows)
        return (float(east.min()), float(north.min()), float(east.max()), float(north.max()))

    def pixel_from_enu(self, east_m: ArrayLike, north_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
        return self.georef.pixel_from_enu(east_m, north_m)

    def enu_from_pixel(self, col: ArrayLike, row: ArrayLike) -> tuple[FloatArray, FloatArray]:
        return self.georef.enu_from_pixel(col, row)

    def latlon_from_pixel(self, col: ArrayLike, row: ArrayLike) -> tuple[FloatArray, FloatArray]:
        return self.georef.latlon_from_pixel(col, row)

    def pixel_from_latlon(
        self, latitude_deg: ArrayLike, longitude_deg: ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        return self.georef.pixel_from_latlon(latitude_deg, longitude_deg)

    def contains_enu(
        self, east_m: ArrayLike, north_m: ArrayLike, *, tolerance_px: float = 1e-3
    ) -> NDArray[np.bool_]:
        """Whether ENU points fall on the raster (inside its outer pixel edges, give or take ``tolerance_px``)."""
        col, row = self.pixel_from_enu(east_m, north_m)
        w, h = self.shape_px
        lo, hi_w, hi_h = -0.5 - tolerance_px, w - 0.5 + tolerance_px, h - 0.5 + tolerance_px
        return (col >= lo) & (col <= hi_w) & (row >= lo) & (row <= hi_h)

    def rebased(self, origin: GeoReference) -> Mosaic:
        """The same pixels with their georeference re-expressed in the ENU frame of another origin.

        Pixels keep their latitude/longitude (exactly, through the native CRS when there is one);
        the new ENU similarity is a least-squares fit whose worst residual is recorded.
        """
        if origin == self.georef.origin:
            return self
        w, h = self.shape_px
        cols, rows = np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 9))
        lat, lon = self.georef.latlon_from_pixel(cols, rows)
        probe = MosaicGeoref(gsd_m=1.0, top_left_east_m=0.0, top_left_north_m=0.0, origin=origin)
        east, north = probe.enu_from_latlon(lat, lon)
        fit = fit_similarity(cols, rows, east, north)
        georef = MosaicGeoref(
            gsd_m=fit.gsd_m,
            top_left_east_m=fit.top_left_east_m,
            top_left_north_m=fit.top_left_north_m,
            origin=origin,
            rotation_rad=fit.rotation_rad,
            crs=self.georef.crs,
            native_from_pixel=self.georef.native_from_pixel,
            enu_fit_residual_m=max(fit.max_residual_m, self.georef.enu_fit_residual_m),
        )
        rebased = Mosaic(self.image_rgb, georef, attribution=self.attribution)
        return rebased

    def center_latlon(self) -> tuple[float, float]:
        """(latitude_deg, longitude_deg) of the raster's centre."""
        w, h = self.shape_px
        lat, lon = self.latlon_from_pixel((w - 1) / 2.0, (h - 1) / 2.0)
        return float(lat), float(lon)

    # --- resampling -------------------------------------------------------------------------

    def _shrunk_raster(self, factor: float) -> tuple[NDArray[np.uint8], FloatArray]:
        """The raster area-averaged by ``factor`` (> 1), and the ``[2, 3]`` affine small <- full pixel."""
        w, h = self.shape_px
        small_w, small_h = max(1, round(w / factor)), max(1, round(h / factor))
        key = (small_w, small_h)
        small = self._shrunk.get(key)
        if small is None:
            small = np.asarray(
                cv2.resize(self.image_rgb, (small_w, small_h), interpolation=cv2.INTER_AREA), np.uint8
            )
            small.flags.writeable = False
            self._shrunk[key] = small
            while len(self._shrunk) > _SHRINK_CACHE_SIZE:
                self._shrunk.popitem(last=False)
        else:
            self._shrunk.move_to_end(key)
        # cv2.resize aligns pixel centres: full = (small + 0.5) * k - 0.5, so small = (full + 0.5) / k - 0.5.
        kx, ky = w / small_w, h / small_h
        small_from_full = np.array([[1.0 / kx, 0.0, 0.5 / kx - 0.5], [0.0, 1.0 / ky, 0.5 / ky - 0.5]])
        return small, small_from_full

    def warp(
        self, mosaic_px_from_out_px: FloatArray, size_px: tuple[int, int], out_gsd_m: float
    ) -> NDArray[np.uint8]:
        """Resample into an output raster given the ``[2, 3]`` affine mosaic pixel <- output pixel.

        ``out_gsd_m`` (the output's metres per pixel) decides area-averaging versus bilinear.
        Pixels off the mosaic are black. Returns ``uint8 [size_px[1], size_px[0], 3]``.
        """
        factor = out_gsd_m / self.gsd_m
        source: NDArray[np.uint8] = self.image_rgb
        matrix = mosaic_px_from_out_px
        if factor > _SHRINK_THRESHOLD:
            source, small_from_full = self._shrunk_raster(factor)
            matrix = compose_affine(small_from_full, matrix)
        out = cv2.warpAffine(
            source,
            matrix.astype(np.float64),
            (int(size_px[0]), int(size_px[1])),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(0, 0, 0),
        )
        return np.ascontiguousarray(out, dtype=np.uint8)

    # --- crops and views --------------------------------------------------------------------

    def crop(
        self,
        east_min_m: float,
        north_min_m: float,
        east_max_m: float,
        north_max_m: float,
        *,
        gsd_m: float | None = None,
        allow_outside: bool = False,
    ) -> Mosaic:
        """A north-up local-ENU mosaic of the ENU rectangle, at ``gsd_m`` (default: this mosaic's).

        The output's top-left corner is exactly ``(east_min_m, north_max_m)``; its size is the
        rectangle divided by the GSD, rounded to whole pixels (the east/south edge moves by under
        half a pixel). Raises :class:`WorldError` when the rectangle leaves the raster, unless
        ``allow_outside`` (then the outside is black).
        """
        gsd = self.gsd_m if gsd_m is None else float(gsd_m)
        if not (math.isfinite(gsd) and gsd > 0):
            raise ConfigError(f"crop gsd_m must be positive, got {gsd_m!r}")
        if not (east_max_m > east_min_m and north_max_m > north_min_m):
            raise ConfigError(
                f"crop rectangle must have east_max > east_min and north_max > north_min, got "
                f"east {east_min_m}..{east_max_m}, north {north_min_m}..{north_max_m}"
            )
        if not allow_outside:
            inside = self.contains_enu(
                np.array([east_min_m, east_max_m, east_max_m, east_min_m]),
                np.array([north_max_m, north_max_m, north_min_m, north_min_m]),
            )
            if not bool(np.all(inside)):
                e0, n0, e1, n1 = self.bounds_enu_m()
                raise WorldError(
                    f"crop east {east_min_m:.2f}..{east_max_m:.2f} m, north {north_min_m:.2f}..{north_max_m:.2f} m "
                    f"leaves the mosaic (east {e0:.2f}..{e1:.2f}, north {n0:.2f}..{n1:.2f}); "
                    "crop a smaller rectangle or pass allow_outside=True"
                )
        width_px = max(1, round((east_max_m - east_min_m) / gsd))
        height_px = max(1, round((north_max_m - north_min_m) / gsd))
        out_georef = MosaicGeoref(
            gsd_m=gsd,
            top_left_east_m=float(east_min_m),
            top_left_north_m=float(north_max_m),
            origin=self.georef.origin,
            crs=LOCAL_ENU_CRS,
        )
        mosaic_from_out = compose_affine(
            self.georef.pixel_from_enu_matrix(), out_georef.enu_from_pixel_matrix()
        )
        image = self.warp(mosaic_from_out, (width_px, height_px), gsd)
        return Mosaic(image, out_georef, attribution=self.attribution)

    def view_matrix(
        self,
        center_east_m: float,
        center_north_m: float,
        *,
        heading_ned_rad: float = 0.0,
        footprint_m: tuple[float, float] = (96.0, 72.0),
        size_px: tuple[int, int] = (640, 480),
    ) -> FloatArray:
        """``[2, 3]`` affine ENU <- view pixel of :meth:`view` (pixel-centre coordinates)."""
        width_px, height_px = int(size_px[0]), int(size_px[1])
        fw, fh = float(footprint_m[0]), float(footprint_m[1])
        if width_px < 1 or height_px < 1:
            raise ConfigError(f"view size_px must be positive, got {size_px!r}")
        if not (fw > 0 and fh > 0 and math.isfinite(fw) and math.isfinite(fh)):
            raise ConfigError(f"view footprint_m must be positive metres, got {footprint_m!r}")
        sx, sy = fw / width_px, fh / height_px
        cos_h, sin_h = math.cos(heading_ned_rad), math.sin(heading_ned_rad)
        # Image right = heading + 90 deg = (cos h, -sin h) in (east, north); image down = (-sin h, -cos h).
        right = np.array([cos_h, -sin_h])
        down = np.array([-sin_h, -cos_h])
        centre = np.array([center_east_m, center_north_m], dtype=np.float64)
        offset = centre - right * sx * (width_px / 2.0 - 0.5) - down * sy * (height_px / 2.0 - 0.5)
        return np.column_stack([right * sx, down * sy, offset])

    def view(
        self,
        center_east_m: float,
        center_north_m: float,
        *,
        heading_ned_rad: float = 0.0,
        footprint_m: tuple[float, float] = (96.0, 72.0),
        size_px: tuple[int, int] = (640, 480),
    ) -> NDArray[np.uint8]:
        """The exact nadir image of a downward camera over flat ground, ``uint8 [H, W, 3]`` RGB.

        The camera is centred over ENU ``(center_east_m, center_north_m)``; ``footprint_m`` is the
        (width, height) of ground it sees and ``size_px`` its (W, H). Image up is the vehicle's
        forward direction, ``heading_ned_rad`` (compass, clockwise from north): at heading 0 the
        image is north-up; at heading +pi/2 (facing east) image up is east and north appears on
        the image's left, i.e. the ground turns counter-clockwise in the image as the vehicle
        turns clockwise. View pixel ``(x, y)`` sees ENU
        ``centre + (x + 0.5 - W/2) * fw/W * right + (y + 0.5 - H/2) * fh/H * down`` with
        ``right = (cos h, -sin h)`` and ``down = (-sin h, -cos h)``. Off-mosaic ground is black.
        """
        enu_from_view = self.view_matrix(
            center_east_m,
            center_north_m,
            heading_ned_rad=heading_ned_rad,
            footprint_m=footprint_m,
            size_px=size_px,
        )
        mosaic_from_view = compose_affine(self.georef.pixel_from_enu_matrix(), enu_from_view)
        out_gsd = min(footprint_m[0] / size_px[0], footprint_m[1] / size_px[1])
        return self.warp(mosaic_from_view, (int(size_px[0]), int(size_px[1])), out_gsd)

    def view_inside(
        self,
        center_east_m: float,
        center_north_m: float,
        *,
        heading_ned_rad: float = 0.0,
        footprint_m: tuple[float, float] = (96.0, 72.0),
    ) -> bool:
        """Whether the whole footprint of :meth:`view` lies on the mosaic."""
        fw, fh = footprint_m
        cos_h, sin_h = math.cos(heading_ned_rad), math.sin(heading_ned_rad)
        corners = [(-fw / 2, -fh / 2), (fw / 2, -fh / 2), (fw / 2, fh / 2), (-fw / 2, fh / 2)]
        east = [center_east_m + x * cos_h + y * sin_h for x, y in corners]  # x along right, y along up
        north = [center_north_m - x * sin_h + y * cos_h for x, y in corners]
        return bool(np.all(self.contains_enu(np.array(east), np.array(north))))

    def enu_of_view_pixel(
        self,
        col: ArrayLike,
        row: ArrayLike,
        center_east_m: float,
        center_north_m: float,
        *,
        heading_ned_rad: float = 0.0,
        footprint_m: tuple[float, float] = (96.0, 72.0),
        size_px: tuple[int, int] = (640, 480),
    ) -> tuple[FloatArray, FloatArray]:
        """ENU of view pixels (the geometry of :meth:`view`, for tests and arrival checks)."""
        matrix = self.view_matrix(
            center_east_m,
            center_north_m,
            heading_ned_rad=heading_ned_rad,
            footprint_m=footprint_m,
            size_px=size_px,
        )
        return apply_affine(matrix, col, row)


__all__ = ["Mosaic"]
