"""Reading and writing mosaics: GeoTIFF, and PNG/JPEG/NPY images with a JSON sidecar.

**Sidecar format** (``<image stem>.json`` next to the image, e.g. ``area.jpg`` + ``area.json``)::

    {
      "gsd_m": 0.1,                     # required, metres per pixel (> 0), square pixels
      "origin_latitude_deg": 40.0,      # required, WGS84 latitude of the geodetic origin
      "origin_longitude_deg": -83.02,   # required, WGS84 longitude of the geodetic origin
      "origin_altitude_m": 0.0,         # optional, ellipsoidal altitude of the ground (default 0)
      "rotation_deg": 0.0,              # optional, compass heading of the image's up direction,
                                        #   clockwise from north (default 0 = north-up)
      "origin_pixel": [2600.0, 2100.0], # optional, continuous (col, row) of the origin, pixel-centre
                                        #   convention; default [-0.5, -0.5] = the image's outer
                                        #   top-left corner
      "attribution": "...",             # optional, imagery credit kept with the mosaic
      "schema_version": 1               # optional
    }

The ENU frame of the mosaic is the tangent plane at the origin; unknown keys are an error that
names the key (a misspelt ``gsd`` does not silently become a default).

**GeoTIFF**: any projected or geographic CRS (read with rasterio, the ``geo`` extra). Bands 1-3
are RGB (a 4th band, alpha or NIR as in NAIP, is dropped; one band is grey). The origin defaults
to the raster centre. A projected raster keeps its pixels and its exact CRS transform; a raster
whose pixels are not a similarity of ENU within 0.1 px (geographic CRS, strongly distorted
projections) is resampled onto a north-up ENU grid at its north-south pixel size.

A GeoTIFF's georeferencing is range-checked before the geodesy sees it (:func:`check_geotransform`,
as the sidecar's numbers are): the raw ModelPixelScale, ModelTiepoint and ModelTransformation tags
must hold finite numbers, and pixel sizes above 0 (a negative one is against the GeoTIFF
specification, and GDAL would silently read it as north-up); the geotransform must give pixels of
1 mm to 1 km that are not degenerate, corners on the globe (within +-1e8 m on a projection) and a
mosaic of at most 500 km; and the pixels must not be mirrored. Each is one line naming the file
and the numbers.
"""

from __future__ import annotations

import json
import logging
import math
import warnings
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator

from uasnav.config import FrozenModel, format_validation_error
from uasnav.errors import ConfigError, WorldError
from uasnav.frames import GeoReference
from uasnav.image_decode import check_pixels, read_image, tiff_double_tags
from uasnav.world.georef import (
    LOCAL_ENU_CRS,
    MosaicGeoref,
    apply_affine,
    crs_transform,
    fit_similarity,
    invert_affine,
)
from uasnav.world.mosaic import Mosaic
from uasnav.world.reproject import north_up_grid, resample_to_enu

logger = logging.getLogger(__name__)

SIDECAR_SCHEMA_VERSION = 1
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".npy", ".tif", ".tiff")
GEOTIFF_SUFFIXES = (".tif", ".tiff")
_FIT_TOLERANCE_PX = 0.1
#: the coarsest sidecar GSD (1 km/px) and the farthest origin pixel: beyond them is a typo
MAX_SIDECAR_GSD_M = 1000.0
MAX_ORIGIN_PIXEL = 1e7
#: the widest a mosaic (with its origin) may span on its local tangent plane
MAX_MOSAIC_EXTENT_M = 500_000.0
#: the finest GeoTIFF pixel accepted (1 mm: finer is a typo in its pixel scale)
MIN_GEOTIFF_GSD_M = 1e-3
#: the farthest a projected corner may lie from the projection's origin (the Earth is 4e7 m round)
MAX_PROJECTED_COORDINATE_M = 1e8
#: metres per degree of latitude (the bound used on geographic pixel sizes)
_METRES_PER_DEGREE = 111_320.0
#: GeoTIFF's georeferencing tags (GeoTIFF 1.1, section 7)
_GEOTIFF_TAGS = {33550: "ModelPixelScaleTag", 33922: "ModelTiepointTag", 34264: "ModelTransformationTag"}


class MosaicSidecar(FrozenModel):
    """The JSON sidecar of an image mosaic (see the module docstring)."""

    schema_version: int = Field(default=SIDECAR_SCHEMA_VERSION, ge=1, le=SIDECAR_SCHEMA_VERSION)
    # Every number is range-checked here, before the geodesy library sees it (issue 18: 1e300
    # went through, and pymap3d printed a page of RuntimeWarnings before the one-line error).
    gsd_m: float = Field(gt=0.0, le=MAX_SIDECAR_GSD_M, allow_inf_nan=False, description="metres per pixel")
    origin_latitude_deg: float = Field(ge=-90.0, le=90.0)
    origin_longitude_deg: float = Field(ge=-180.0, le=180.0)
    origin_altitude_m: float = Field(default=0.0, ge=-12_000.0, le=100_000.0)
    rotation_deg: float = Field(default=0.0, ge=-360.0, le=360.0)
    origin_pixel: tuple[float, float] | None = None
    attribution: str | None = None

    @field_validator("origin_pixel")
    @classmethod
    def _origin_pixel_in_range(cls, value: tuple[float, float] | None) -> tuple[float, float] | None:
        if value is not None and not all(math.isfinite(v) and abs(v) <= MAX_ORIGIN_PIXEL for v in value):
            raise ValueError(
                f"must be two finite pixel coordinates within +-{MAX_ORIGIN_PIXEL:g} (col, row), got {list(value)}"
            )
        return value

    def check_extent(self, size_px: tuple[int, int], source: str) -> None:
        """ConfigError when the image (and its origin) span more than :data:`MAX_MOSAIC_EXTENT_M`:
        a local tangent plane that large is no map, and the geodesy would overflow."""
        col0, row0 = self.origin_pixel if self.origin_pixel is not None else (-0.5, -0.5)
        span_px = max(size_px[0] + abs(col0), size_px[1] + abs(row0))
        if span_px * self.gsd_m > MAX_MOSAIC_EXTENT_M:
            raise ConfigError(
                f"{source}: gsd_m={self.gsd_m:g} over {size_px[0]} x {size_px[1]} px with origin_pixel "
                f"{[col0, row0]} spans {span_px * self.gsd_m / 1000:.0f} km, more than the "
                f"{MAX_MOSAIC_EXTENT_M / 1000:g} km a mosaic may cover; check gsd_m and origin_pixel"
            )

    def georef(self) -> MosaicGeoref:
        origin = GeoReference(self.origin_latitude_deg, self.origin_longitude_deg, self.origin_altitude_m)
        col0, row0 = self.origin_pixel if self.origin_pixel is not None else (-0.5, -0.5)
        # Place the top-left corner so that the origin pixel maps to ENU (0, 0).
        probe = MosaicGeoref(
            gsd_m=self.gsd_m,
            top_left_east_m=0.0,
            top_left_north_m=0.0,
            origin=origin,
            rotation_rad=math.radians(self.rotation_deg),
        )
        east, north = probe.enu_from_pixel(col0, row0)
        return MosaicGeoref(
            gsd_m=self.gsd_m,
            top_left_east_m=-float(east),
            top_left_north_m=-float(north),
            origin=origin,
            rotation_rad=math.radians(self.rotation_deg),
        )

    @classmethod
    def from_georef(cls, georef: MosaicGeoref, *, attribution: str | None = None) -> MosaicSidecar:
        col, row = georef.pixel_from_enu(0.0, 0.0)
        return cls(
            gsd_m=georef.gsd_m,
            origin_latitude_deg=georef.origin.latitude_deg,
            origin_longitude_deg=georef.origin.longitude_deg,
            origin_altitude_m=georef.origin.altitude_m,
            rotation_deg=math.degrees(georef.rotation_rad),
            origin_pixel=(float(col), float(row)),
            attribution=attribution,
        )


def sidecar_path(image_path: str | Path) -> Path:
    """``area.jpg`` -> ``area.json``."""
    return Path(image_path).with_suffix(".json")


# --- reading --------------------------------------------------------------------------------


def load_mosaic(path: str | Path, *, origin: GeoReference | None = None) -> Mosaic:
    """A mosaic from a GeoTIFF (georeference inside) or an image with a JSON sidecar.

    A ``.tif``/``.tiff`` with a JSON sidecar next to it is read as an image + sidecar; one without
    is read as a GeoTIFF. ``origin`` overrides a GeoTIFF's ENU origin (default: raster centre).
    """
    file_path = Path(path)
    if not file_path.is_file():
        raise WorldError(f"mosaic file {str(file_path)!r} does not exist")
    suffix = file_path.suffix.lower()
    if suffix not in IMAGE_SUFFIXES:
        raise WorldError(
            f"mosaic file {str(file_path)!r} has an unsupported type {suffix!r}; use one of {', '.join(IMAGE_SUFFIXES)}"
        )
    if suffix in GEOTIFF_SUFFIXES and not sidecar_path(file_path).is_file():
        return load_geotiff(file_path, origin=origin)
    return load_image_with_sidecar(file_path)


def read_sidecar(path: str | Path) -> MosaicSidecar:
    file_path = Path(path)
    if not file_path.is_file():
        raise WorldError(
            f"sidecar {str(file_path)!r} does not exist; an image mosaic needs a JSON sidecar with gsd_m, "
            "origin_latitude_deg and origin_longitude_deg (see docs/world.md)"
        )
    try:
        data = json.loads(file_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise WorldError(f"sidecar {str(file_path)!r} is not valid JSON: {error}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{file_path}: a sidecar must be a JSON object, got {type(data).__name__}")
    from pydantic import ValidationError

    try:
        return MosaicSidecar.model_validate(data)
    except ValidationError as error:
        raise ConfigError(format_validation_error(error, str(file_path))) from None


def read_image_rgb(path: str | Path) -> NDArray[np.uint8]:
    """An image file as RGB ``uint8 [H, W, 3]`` (``.npy`` holds the RGB array itself)."""
    file_path = Path(path)
    if not file_path.is_file():
        raise WorldError(f"image file {str(file_path)!r} does not exist")
    if file_path.suffix.lower() == ".npy":
        try:
            array = np.load(file_path, allow_pickle=False, mmap_mode="r")  # the header only, until copied
        except (OSError, ValueError) as error:
            raise WorldError(f"cannot read {str(file_path)!r} as a numpy array: {error}") from None
        if array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] != 3:
            raise WorldError(
                f"{str(file_path)!r} must hold an RGB uint8 [H, W, 3] array, got {array.dtype} {array.shape}"
            )
        check_pixels(int(array.shape[1]), int(array.shape[0]), what=f"image {str(file_path)!r}")
        return np.array(array)
    image = read_image(file_path)
    if image is None:
        raise WorldError(
            f"cannot read image {str(file_path)!r} (corrupt or not an image); re-export it as PNG or JPEG"
        )
    return _to_rgb8(image, str(file_path), bgr=True)


def _to_rgb8(image: NDArray[np.generic], source: str, *, bgr: bool) -> NDArray[np.uint8]:
    if image.dtype == np.uint16:
        image = (image.astype(np.uint32) // 257).astype(np.uint8)
    if image.dtype != np.uint8:
        raise WorldError(f"{source}: pixels must be 8- or 16-bit integers, got {image.dtype}")
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    if image.shape[2] == 1:
        image = np.repeat(image, 3, axis=2)
    if image.shape[2] not in (3, 4):
        raise WorldError(f"{source}: expected 1, 3 or 4 channels, got {image.shape[2]}")
    rgb = image[:, :, 2::-1] if bgr else image[:, :, :3]
    return np.ascontiguousarray(rgb, dtype=np.uint8)


def load_image_with_sidecar(path: str | Path) -> Mosaic:
    file_path = Path(path)
    sidecar = read_sidecar(sidecar_path(file_path))
    image = read_image_rgb(file_path)
    sidecar.check_extent((int(image.shape[1]), int(image.shape[0])), str(sidecar_path(file_path)))
    return Mosaic(image, sidecar.georef(), attribution=sidecar.attribution)


def load_geotiff(path: str | Path, *, origin: GeoReference | None = None) -> Mosaic:
    """A GeoTIFF (projected or geographic CRS) as a mosaic in a local ENU frame (module docstring)."""
    file_path = Path(path)
    if not file_path.is_file():
        raise WorldError(f"GeoTIFF {str(file_path)!r} does not exist")
    check_geotiff_tags(file_path)  # before GDAL reads them (it would warn, or drop a zero scale silently)
    try:
        import rasterio
        from rasterio._err import CPLE_BaseError
        from rasterio.errors import NotGeoreferencedWarning, RasterioError
    except ImportError as error:  # pragma: no cover - the geo extra is installed in CI
        raise WorldError(
            "reading GeoTIFFs needs rasterio; install the geo extra: pip install 'uasnav[geo]'"
        ) from error
    try:
        with warnings.catch_warnings():
            # A plain TIFF is reported below as "no CRS"; rasterio's own warning would only repeat it.
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            dataset = rasterio.open(file_path)
        with dataset:
            if dataset.crs is None:
                raise WorldError(
                    f"{str(file_path)!r} has no CRS (not a GeoTIFF); add a JSON sidecar {sidecar_path(file_path).name!r}"
                )
            if not (dataset.crs.is_geographic or dataset.crs.is_projected):
                # An engineering (local) CRS: no link to latitude/longitude, so no ENU origin.
                name = dataset.crs.to_wkt().split('"')[1] if '"' in dataset.crs.to_wkt() else "?"
                raise WorldError(
                    f"{str(file_path)!r}: its CRS {name!r} is a local (engineering) CRS, not tied to "
                    "latitude/longitude; reproject it to a geographic or projected CRS (gdalwarp -t_srs "
                    f"EPSG:...) or add a JSON sidecar {sidecar_path(file_path).name!r} with gsd_m and the origin"
                )
            bands = [1, 2, 3] if dataset.count >= 3 else [1]
            # Sized from the header before anything is read (an empty tiled file can declare 60 000 px).
            check_pixels(dataset.width, dataset.height, what=f"GeoTIFF {str(file_path)!r}")
            check_geotransform(file_path, dataset.transform, dataset.crs, dataset.width, dataset.height)
            data = dataset.read(bands)  # [bands, H, W]
            corner = dataset.transform
            crs = dataset.crs.to_string()
            is_geographic = bool(dataset.crs.is_geographic)
            tags = dataset.tags()
    except (RasterioError, CPLE_BaseError) as error:
        raise WorldError(
            f"cannot read GeoTIFF {str(file_path)!r}: {_gdal_reason(error)} (truncated or corrupt file?)"
        ) from None
    try:
        return _geotiff_mosaic(file_path, data, corner, crs, is_geographic, tags, origin)
    except (RasterioError, CPLE_BaseError) as error:
        raise WorldError(
            f"GeoTIFF {str(file_path)!r}: its CRS {crs!r} cannot be converted to latitude/longitude: "
            f"{_gdal_reason(error)}"
        ) from None


def _numbers(values: Any) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"


def check_geotiff_tags(file_path: Path) -> None:
    """ConfigError when a GeoTIFF's raw georeferencing tags hold numbers no raster has (module docstring)."""
    name = f"GeoTIFF {str(file_path)!r}"
    tags = tiff_double_tags(file_path, _GEOTIFF_TAGS)
    for code, values in tags.items():
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(
                f"{name}: its {_GEOTIFF_TAGS[code]} ({code}) holds a number that is not finite "
                f"{_numbers(values[:16])}; fix its georeferencing or give a JSON sidecar {sidecar_path(file_path).name!r}"
            )
    scale = tags.get(33550)
    if scale is not None and not (len(scale) >= 2 and scale[0] > 0.0 and scale[1] > 0.0):
        negative = len(scale) >= 2 and min(scale[:2]) < 0.0
        raise ConfigError(
            f"{name}: its ModelPixelScaleTag (33550) holds {_numbers(scale)}; pixel sizes must be above 0"
            + (
                " (a negative one is against the GeoTIFF specification, and GDAL reads the image as north-up "
                "whatever was meant: if it is, rewrite it with gdal_translate"
                if negative
                else " (check the software that wrote it"
            )
            + f"; or give a JSON sidecar {sidecar_path(file_path).name!r})"
        )


def check_geotransform(file_path: Path, transform: Any, crs: Any, width: int, height: int) -> None:
    """ConfigError when the geotransform (rasterio's affine of pixel corners, in the CRS's units)
    gives pixels, corners or an extent no mosaic has; checked before the geodesy (module docstring)."""
    name = f"GeoTIFF {str(file_path)!r}"
    a, b, c, d, e, f = (
        float(v) for v in (transform.a, transform.b, transform.c, transform.d, transform.e, transform.f)
    )
    fix = "check its pixel scale and tie point"
    if not all(math.isfinite(v) for v in (a, b, c, d, e, f)):
        raise ConfigError(
            f"{name}: its geotransform holds a number that is not finite {_numbers((a, b, c, d, e, f))}; {fix}"
        )
    corners = [(c + a * col + b * row, f + d * col + e * row) for col in (0, width) for row in (0, height)]
    xs, ys = [x for x, _ in corners], [y for _, y in corners]
    if crs.is_geographic:
        if max(abs(y) for y in ys) > 90.0 or max(abs(x) for x in xs) > 540.0:
            raise ConfigError(
                f"{name}: its corners span latitudes {min(ys):.6g}..{max(ys):.6g} and longitudes "
                f"{min(xs):.6g}..{max(xs):.6g} degrees, off the globe; {fix}"
            )
        east_m = _METRES_PER_DEGREE * max(math.cos(math.radians(sum(ys) / 4.0)), 1e-3)
        north_m = _METRES_PER_DEGREE
        unit = "degrees"
    else:
        try:
            unit, metres = crs.linear_units_factor
        except Exception:  # a CRS without linear units: taken as metres
            unit, metres = "metre", 1.0
        east_m = north_m = float(metres)
    column_m, row_m = math.hypot(a * east_m, d * north_m), math.hypot(b * east_m, e * north_m)
    for what, size_m in (("column", column_m), ("row", row_m)):
        if not MIN_GEOTIFF_GSD_M <= size_m <= MAX_SIDECAR_GSD_M:
            raise ConfigError(
                f"{name}: its geotransform {_numbers((a, b, c, d, e, f))} ({unit}) gives pixels of {size_m:.3g} m "
                f"along a {what}; from {MIN_GEOTIFF_GSD_M:g} m to {MAX_SIDECAR_GSD_M:g} m are accepted: {fix}"
            )
    if abs(a * e - b * d) * east_m * north_m < 1e-6 * column_m * row_m:
        raise ConfigError(
            f"{name}: its geotransform {_numbers((a, b, c, d, e, f))} is degenerate (rows along columns); {fix}"
        )
    if not crs.is_geographic:
        far_m = max(max(abs(x) for x in xs), max(abs(y) for y in ys)) * east_m
        if far_m > MAX_PROJECTED_COORDINATE_M:
            raise ConfigError(
                f"{name}: its corners reach {far_m:.3g} m from the origin of {crs.to_string()!r}, beyond the "
                f"{MAX_PROJECTED_COORDINATE_M:g} m of any projection of the Earth; check its tie point"
            )
    span_m = max(width * column_m, height * row_m)
    if span_m > MAX_MOSAIC_EXTENT_M:
        raise ConfigError(
            f"{name}: {width} x {height} px of {max(column_m, row_m):.3g} m span {span_m / 1000:.0f} km, more "
            f"than the {MAX_MOSAIC_EXTENT_M / 1000:g} km a mosaic may cover; {fix}"
        )


def _gdal_reason(error: BaseException) -> str:
    """The most specific message in a GDAL error chain (rasterio's outer one says "see previous")."""
    messages = []
    current: BaseException | None = error
    for _ in range(8):
        if current is None:
            break
        text = " ".join(str(current).split())
        if text and "see previous exception" not in text.lower():
            messages.append(text)
        current = current.__cause__ or current.__context__
    return messages[-1] if messages else type(error).__name__


def _geotiff_mosaic(
    file_path: Path,
    data: NDArray[np.generic],
    corner: Any,
    crs: str,
    is_geographic: bool,
    tags: dict[str, str],
    origin: GeoReference | None,
) -> Mosaic:
    image = _to_rgb8(np.transpose(data, (1, 2, 0)), str(file_path), bgr=False)
    height, width = image.shape[:2]
    # rasterio's affine addresses pixel corners; shift by half a pixel to our pixel-centre coordinates.
    native = (
        corner.a,
        corner.b,
        corner.a * 0.5 + corner.b * 0.5 + corner.c,
        corner.d,
        corner.e,
        corner.d * 0.5 + corner.e * 0.5 + corner.f,
    )
    native_m = np.array([native[:3], native[3:]])
    if origin is None:
        x_c, y_c = apply_affine(native_m, (width - 1) / 2.0, (height - 1) / 2.0)
        lon_c, lat_c = crs_transform(crs, "EPSG:4326", x_c, y_c)
        origin = GeoReference(float(lat_c), float(lon_c))
    attribution = tags.get("ATTRIBUTION") or tags.get("TIFFTAG_COPYRIGHT")

    cols, rows = np.meshgrid(np.linspace(0, width - 1, 9), np.linspace(0, height - 1, 9))
    x, y = apply_affine(native_m, cols, rows)
    lon, lat = crs_transform(crs, "EPSG:4326", x, y)
    if not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon))):
        raise WorldError(
            f"GeoTIFF {str(file_path)!r}: part of it lies outside the area its CRS {crs!r} covers"
        )
    probe = MosaicGeoref(gsd_m=1.0, top_left_east_m=0.0, top_left_north_m=0.0, origin=origin)
    east, north = probe.enu_from_latlon(lat, lon)
    # Down a column and along a row in ENU: a north-up raster turns clockwise (columns east, rows south).
    turn = (east[0, 1] - east[0, 0]) * (north[1, 0] - north[0, 0]) - (north[0, 1] - north[0, 0]) * (
        east[1, 0] - east[0, 0]
    )
    if turn > 0.0:
        raise ConfigError(
            f"GeoTIFF {str(file_path)!r}: its image is mirrored (turned north-up, its columns would run "
            "west or its rows north); flip it (gdalwarp writes it north-up) or give a JSON sidecar"
        )
    fit = fit_similarity(cols, rows, east, north)
    if not is_geographic and fit.max_residual_m < _FIT_TOLERANCE_PX * fit.gsd_m:
        georef = MosaicGeoref(
            gsd_m=fit.gsd_m,
            top_left_east_m=fit.top_left_east_m,
            top_left_north_m=fit.top_left_north_m,
            origin=origin,
            rotation_rad=fit.rotation_rad,
            crs=crs,
            native_from_pixel=native,
            enu_fit_residual_m=fit.max_residual_m,
        )
        logger.info("%s: %s, ENU similarity residual %.3f m", file_path.name, crs, fit.max_residual_m)
        return Mosaic(image, georef, attribution=attribution)

    # Not a similarity of ENU: resample onto a north-up ENU grid inside the raster's footprint, at
    # the raster's north-south pixel size (the sample lattice above spans (height - 1) / 8 rows a step).
    row_step = (height - 1) / 8.0
    gsd_m = float(np.mean(np.hypot(np.diff(east, axis=0), np.diff(north, axis=0)))) / max(row_step, 1e-9)
    if not (math.isfinite(gsd_m) and gsd_m > 0):
        raise WorldError(f"{str(file_path)!r}: cannot work out a ground sample distance from its transform")
    w_, h_ = width, height
    edge_cols = np.concatenate([np.arange(w_), np.full(h_, w_ - 1), np.arange(w_), np.zeros(h_)])
    edge_rows = np.concatenate([np.zeros(w_), np.arange(h_), np.full(w_, h_ - 1), np.arange(h_)])
    ex, ey = apply_affine(native_m, edge_cols, edge_rows)
    elon, elat = crs_transform(crs, "EPSG:4326", ex, ey)
    e_edge, n_edge = probe.enu_from_latlon(elat, elon)
    # Segments: north edge [0, w), east edge [w, w+h), south edge [w+h, 2w+h), west edge [2w+h, 2w+2h).
    bounds = (
        float(e_edge[2 * w_ + h_ :].max()),
        float(n_edge[w_ + h_ : 2 * w_ + h_].max()),
        float(e_edge[w_ : w_ + h_].min()),
        float(n_edge[:w_].min()),
    )
    target, size_px = north_up_grid(origin, bounds, gsd_m)
    inverse = invert_affine(native_m)

    def source_pixel_from_latlon(lat_deg: np.ndarray, lon_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sx, sy = crs_transform("EPSG:4326", crs, lon_deg, lat_deg)
        return apply_affine(inverse, sx, sy)

    resampled = resample_to_enu(image, source_pixel_from_latlon, target, size_px, source_gsd_m=gsd_m)
    logger.info("%s: %s resampled to a %dx%d ENU grid at %.3f m/px", file_path.name, crs, *size_px, gsd_m)
    return Mosaic(resampled, target, attribution=attribution)


# --- writing --------------------------------------------------------------------------------


def write_image_rgb(
    image_rgb: NDArray[np.uint8], path: str | Path, *, jpeg_quality: int = 95, png_level: int = 1
) -> Path:
    """Write an RGB ``uint8 [H, W, 3]`` image; the format follows the suffix (png, jpg/jpeg, npy)."""
    file_path = Path(path)
    suffix = file_path.suffix.lower()
    file_path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".npy":
        np.save(file_path, np.ascontiguousarray(image_rgb), allow_pickle=False)
        return file_path
    if suffix in (".jpg", ".jpeg"):
        # 4:4:4 chroma: aerial imagery has fine colour detail (roof edges, lane paint) that 4:2:0 smears.
        params = [
            cv2.IMWRITE_JPEG_QUALITY,
            int(jpeg_quality),
            cv2.IMWRITE_JPEG_SAMPLING_FACTOR,
            cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444,
        ]
    elif suffix == ".png":
        params = [cv2.IMWRITE_PNG_COMPRESSION, int(png_level)]
    else:
        raise ConfigError(
            f"cannot write images of type {suffix!r} ({str(file_path)!r}); use .png, .jpg or .npy"
        )
    ok = cv2.imwrite(str(file_path), cv2.cvtColor(np.ascontiguousarray(image_rgb), cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise WorldError(f"could not write image {str(file_path)!r}")
    return file_path


def save_mosaic(mosaic: Mosaic, path: str | Path, *, jpeg_quality: int = 95) -> Path:
    """Write the image and its JSON sidecar; returns the image path.

    A mosaic kept in a projected CRS is written with its ENU similarity (the sidecar format is
    local ENU); its ``enu_fit_residual_m`` says how far that is from the native CRS.
    """
    file_path = Path(path)
    if file_path.suffix.lower() in GEOTIFF_SUFFIXES:
        raise ConfigError(
            f"{str(file_path)!r}: write mosaics as .png, .jpg or .npy (with a sidecar), not GeoTIFF"
        )
    write_image_rgb(mosaic.image_rgb, file_path, jpeg_quality=jpeg_quality)
    sidecar = MosaicSidecar.from_georef(mosaic.georef, attribution=mosaic.attribution)
    sidecar_path(file_path).write_text(
        json.dumps(sidecar.model_dump(mode="json"), indent=2) + "\n", encoding="utf-8"
    )
    return file_path


__all__ = [
    "IMAGE_SUFFIXES",
    "LOCAL_ENU_CRS",
    "MosaicSidecar",
    "check_geotiff_tags",
    "check_geotransform",
    "load_geotiff",
    "load_image_with_sidecar",
    "load_mosaic",
    "read_image_rgb",
    "read_sidecar",
    "save_mosaic",
    "sidecar_path",
    "write_image_rgb",
]
