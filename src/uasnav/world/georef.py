"""Georeference of a raster mosaic: pixel <-> local ENU metres <-> WGS84 latitude/longitude.

Conventions (docs/architecture.md, written once):

* Integer pixel ``(col, row)`` addresses the *centre* of that pixel. Continuous pixel coordinates
  are used throughout, so ``(-0.5, -0.5)`` is the outer top-left corner of the image.
* The local ENU frame is the tangent plane at ``origin`` (a :class:`~uasnav.frames.GeoReference`);
  geodetic conversions go through ``uasnav.frames``.
* ``rotation_rad`` is the compass heading of the image's *up* direction (``-row``), clockwise from
  north. ``0`` is north-up. The image's ``+col`` direction then points at heading
  ``rotation_rad + pi/2``:

  ``enu(c, r) = top_left_enu + (c + 0.5) * gsd * (cos ψ, -sin ψ) + (r + 0.5) * gsd * (-sin ψ, -cos ψ)``

  which for ``ψ = 0`` is the architecture's ``(east0 + (c + 0.5) gsd, north0 - (r + 0.5) gsd)``.
* ``crs`` is :data:`LOCAL_ENU_CRS` for mosaics defined directly in the ENU frame (procedural
  worlds, image + sidecar files, resampled tiles). A GeoTIFF in a projected CRS keeps its pixels;
  its exact ``native_from_pixel`` affine and CRS are kept for exact latitude/longitude, and the ENU
  similarity above is a least-squares fit whose worst residual (metres, over the image) is stored
  in ``enu_fit_residual_m`` so callers can see how good it is (centimetres for a few km in UTM).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uasnav.errors import ConfigError, WorldError
from uasnav.frames import GeoReference

FloatArray = NDArray[np.float64]

#: The CRS string of mosaics whose pixels are laid out directly in the local ENU frame.
LOCAL_ENU_CRS = "local-enu"


@dataclass(frozen=True)
class MosaicGeoref:
    """Where each pixel of a mosaic is, in the world's ENU frame and on the globe.

    ``native_from_pixel`` (only for a GeoTIFF kept in its own projected CRS) is the 6-tuple
    ``(a, b, c, d, e, f)`` with ``x = a*col + b*row + c``, ``y = d*col + e*row + f`` in pixel-centre
    coordinates, in units of ``crs``.
    """

    gsd_m: float
    top_left_east_m: float
    top_left_north_m: float
    origin: GeoReference
    rotation_rad: float = 0.0
    crs: str = LOCAL_ENU_CRS
    native_from_pixel: tuple[float, float, float, float, float, float] | None = None
    enu_fit_residual_m: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.gsd_m, int | float) and math.isfinite(self.gsd_m) and self.gsd_m > 0):
            raise ConfigError(f"gsd_m must be a positive number of metres per pixel, got {self.gsd_m!r}")
        for name in ("top_left_east_m", "top_left_north_m", "rotation_rad"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"{name} must be finite, got {getattr(self, name)!r}")
        if self.crs != LOCAL_ENU_CRS and self.native_from_pixel is None:
            raise ConfigError(f"a mosaic in CRS {self.crs!r} needs native_from_pixel (its affine transform)")

    # --- affine maps ------------------------------------------------------------------------

    @property
    def is_north_up(self) -> bool:
        return self.rotation_rad == 0.0

    def enu_from_pixel_matrix(self) -> FloatArray:
        """``[2, 3]`` affine: ``[east, north] = M @ [col, row, 1]`` (pixel-centre coordinates)."""
        g, psi = self.gsd_m, self.rotation_rad
        cos_p, sin_p = math.cos(psi), math.sin(psi)
        col_dir = np.array([cos_p, -sin_p]) * g
        row_dir = np.array([-sin_p, -cos_p]) * g
        offset = np.array([self.top_left_east_m, self.top_left_north_m]) + 0.5 * (col_dir + row_dir)
        return np.column_stack([col_dir, row_dir, offset])

    def pixel_from_enu_matrix(self) -> FloatArray:
        """``[2, 3]`` affine: ``[col, row] = M @ [east, north, 1]`` (inverse of the above)."""
        return invert_affine(self.enu_from_pixel_matrix())

    # --- conversions ------------------------------------------------------------------------

    def enu_from_pixel(self, col: ArrayLike, row: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(east_m, north_m) of continuous pixel coordinates (any matching shapes)."""
        return apply_affine(self.enu_from_pixel_matrix(), col, row)

    def pixel_from_enu(self, east_m: ArrayLike, north_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(col, row) of ENU points (any matching shapes)."""
        return apply_affine(self.pixel_from_enu_matrix(), east_m, north_m)

    def latlon_from_enu(self, east_m: ArrayLike, north_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """WGS84 (latitude_deg, longitude_deg) of ENU points on the origin's tangent plane."""
        e, n = np.broadcast_arrays(np.asarray(east_m, np.float64), np.asarray(north_m, np.float64))
        lat, lon, _ = self.origin.geodetic_from_enu(np.stack([e, n, np.zeros_like(e)], axis=-1))
        return lat, lon

    def enu_from_latlon(
        self, latitude_deg: ArrayLike, longitude_deg: ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """ENU (east_m, north_m) of WGS84 points at the origin's altitude."""
        lat, lon = np.broadcast_arrays(
            np.asarray(latitude_deg, np.float64), np.asarray(longitude_deg, np.float64)
        )
        enu = self.origin.enu_from_geodetic(lat, lon, self.origin.altitude_m)
        return enu[..., 0], enu[..., 1]

    def latlon_from_pixel(self, col: ArrayLike, row: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """WGS84 (latitude_deg, longitude_deg) of pixels; exact through the native CRS when there is one."""
        if self.native_from_pixel is not None:
            x, y = apply_affine(_matrix6(self.native_from_pixel), col, row)
            lon, lat = crs_transform(self.crs, "EPSG:4326", x, y)
            return lat, lon
        return self.latlon_from_enu(*self.enu_from_pixel(col, row))

    def pixel_from_latlon(
        self, latitude_deg: ArrayLike, longitude_deg: ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """(col, row) of WGS84 points; exact through the native CRS when there is one."""
        if self.native_from_pixel is not None:
            x, y = crs_transform("EPSG:4326", self.crs, longitude_deg, latitude_deg)
            return apply_affine(invert_affine(_matrix6(self.native_from_pixel)), x, y)
        return self.pixel_from_enu(*self.enu_from_latlon(latitude_deg, longitude_deg))

    def to_json(self) -> dict[str, object]:
        return {
            "gsd_m": self.gsd_m,
            "top_left_east_m": self.top_left_east_m,
            "top_left_north_m": self.top_left_north_m,
            "rotation_rad": self.rotation_rad,
            "crs": self.crs,
            "origin": {
                "latitude_deg": self.origin.latitude_deg,
                "longitude_deg": self.origin.longitude_deg,
                "altitude_m": self.origin.altitude_m,
            },
            "native_from_pixel": None if self.native_from_pixel is None else list(self.native_from_pixel),
            "enu_fit_residual_m": self.enu_fit_residual_m,
        }

    @classmethod
    def from_json(cls, data: dict[str, object], *, source: str = "<georef>") -> MosaicGeoref:
        try:
            origin = data["origin"]
            if not isinstance(origin, dict):
                raise TypeError("origin must be a mapping")
            native = data.get("native_from_pixel")
            return cls(
                gsd_m=float(data["gsd_m"]),  # type: ignore[arg-type]
                top_left_east_m=float(data["top_left_east_m"]),  # type: ignore[arg-type]
                top_left_north_m=float(data["top_left_north_m"]),  # type: ignore[arg-type]
                rotation_rad=float(data.get("rotation_rad", 0.0)),  # type: ignore[arg-type]
                crs=str(data.get("crs", LOCAL_ENU_CRS)),
                origin=GeoReference(
                    float(origin["latitude_deg"]),
                    float(origin["longitude_deg"]),
                    float(origin.get("altitude_m", 0.0)),
                ),
                native_from_pixel=None if native is None else tuple(float(v) for v in native),  # type: ignore[arg-type, attr-defined]
                enu_fit_residual_m=float(data.get("enu_fit_residual_m", 0.0)),  # type: ignore[arg-type]
            )
        except (KeyError, TypeError, ValueError) as error:
            raise WorldError(f"{source}: malformed georeference ({error!r}); rebuild the world") from None


# --- helpers --------------------------------------------------------------------------------


def _matrix6(t: tuple[float, float, float, float, float, float]) -> FloatArray:
    return np.array([[t[0], t[1], t[2]], [t[3], t[4], t[5]]], dtype=np.float64)


def apply_affine(matrix: FloatArray, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """``[2, 3]`` affine applied to coordinates of any matching shape."""
    xa, ya = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
    return (
        matrix[0, 0] * xa + matrix[0, 1] * ya + matrix[0, 2],
        matrix[1, 0] * xa + matrix[1, 1] * ya + matrix[1, 2],
    )


def invert_affine(matrix: FloatArray) -> FloatArray:
    """Inverse of a ``[2, 3]`` affine."""
    full = np.vstack([matrix, [0.0, 0.0, 1.0]])
    return np.linalg.inv(full)[:2]


def compose_affine(outer: FloatArray, inner: FloatArray) -> FloatArray:
    """``outer ∘ inner`` of two ``[2, 3]`` affines."""
    return (np.vstack([outer, [0.0, 0.0, 1.0]]) @ np.vstack([inner, [0.0, 0.0, 1.0]]))[:2]


def crs_transform(src_crs: str, dst_crs: str, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Points between CRSs via rasterio (GDAL/PROJ); geographic CRSs in (lon, lat) order."""
    try:
        from rasterio.warp import transform
    except ImportError as error:  # pragma: no cover - the geo extra is installed in CI
        raise WorldError(
            f"converting coordinates in CRS {src_crs!r} -> {dst_crs!r} needs rasterio; "
            "install the geo extra: pip install 'uasnav[geo]'"
        ) from error
    xa, ya = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
    xs, ys = transform(src_crs, dst_crs, xa.ravel().tolist(), ya.ravel().tolist())
    return np.asarray(xs, np.float64).reshape(xa.shape), np.asarray(ys, np.float64).reshape(xa.shape)


@dataclass(frozen=True)
class SimilarityFit:
    """A least-squares ENU similarity of sample pixels (``enu ≈ s R(ψ) pixel + t``)."""

    gsd_m: float
    rotation_rad: float
    top_left_east_m: float
    top_left_north_m: float
    max_residual_m: float


def fit_similarity(
    cols: FloatArray, rows: FloatArray, east_m: FloatArray, north_m: FloatArray
) -> SimilarityFit:
    """Best (least-squares) similarity from pixel-centre coordinates to ENU, in this module's convention.

    Solved linearly: ``east = a*c - b*r + tx``, ``north = -b*c - a*r + ty`` where
    ``a = gsd cos ψ``, ``b = gsd sin ψ`` (the column/row directions of :class:`MosaicGeoref`).
    """
    c, r, e, n = (np.asarray(v, np.float64).ravel() for v in (cols, rows, east_m, north_m))
    ones, zeros = np.ones_like(c), np.zeros_like(c)
    design = np.vstack(
        [np.column_stack([c, -r, ones, zeros]), np.column_stack([-r, -c, zeros, ones])]
    )  # unknowns a, b, tx, ty
    target = np.concatenate([e, n])
    (a, b, tx, ty), *_ = np.linalg.lstsq(design, target, rcond=None)
    residual = design @ np.array([a, b, tx, ty]) - target
    k = len(c)
    max_residual = float(np.max(np.hypot(residual[:k], residual[k:]))) if k else 0.0
    gsd = math.hypot(a, b)
    psi = math.atan2(b, a)
    # (tx, ty) is the ENU of pixel centre (0, 0); the top-left corner is half a pixel further out.
    col_dir = np.array([a, -b])
    row_dir = np.array([-b, -a])
    top_left = np.array([tx, ty]) - 0.5 * (col_dir + row_dir)
    return SimilarityFit(gsd, psi, float(top_left[0]), float(top_left[1]), max_residual)


__all__ = [
    "LOCAL_ENU_CRS",
    "MosaicGeoref",
    "SimilarityFit",
    "apply_affine",
    "compose_affine",
    "crs_transform",
    "fit_similarity",
    "invert_affine",
]
