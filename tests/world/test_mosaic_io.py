"""Mosaic files: image + JSON sidecar, GeoTIFF (real NAIP imagery), writers, and every bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from world_helpers import draw_marker, marker_centroid, textured_image

from uasnav.errors import ConfigError, WorldError
from uasnav.frames import GeoReference
from uasnav.world.georef import LOCAL_ENU_CRS, MosaicGeoref
from uasnav.world.mosaic import Mosaic
from uasnav.world.mosaic_io import load_geotiff, load_mosaic, read_sidecar, save_mosaic, write_image_rgb

SIDECAR = {"gsd_m": 0.25, "origin_latitude_deg": 40.001, "origin_longitude_deg": -83.019}


def _write_pair(tmp_path: Path, sidecar: dict[str, object], name: str = "area.png", size=(320, 240)) -> Path:
    image = textured_image(*size)
    path = write_image_rgb(image, tmp_path / name)
    (tmp_path / (Path(name).stem + ".json")).write_text(json.dumps(sidecar))
    return path


def test_sidecar_default_origin_is_top_left_corner(tmp_path: Path) -> None:
    m = load_mosaic(_write_pair(tmp_path, SIDECAR))
    assert m.georef.crs == LOCAL_ENU_CRS and m.georef.is_north_up
    east, north = m.enu_from_pixel(-0.5, -0.5)  # the outer top-left corner
    assert (float(east), float(north)) == pytest.approx((0.0, 0.0), abs=1e-12)
    lat, lon = m.latlon_from_pixel(-0.5, -0.5)
    assert (float(lat), float(lon)) == pytest.approx((40.001, -83.019), abs=1e-12)


@pytest.mark.parametrize("rotation_deg", [0.0, 12.5])
def test_sidecar_round_trip_pixel_enu_latlon_pixel(tmp_path: Path, rotation_deg: float) -> None:
    sidecar = {
        **SIDECAR,
        "rotation_deg": rotation_deg,
        "origin_pixel": [160.0, 120.0],
        "origin_altitude_m": 250.0,
    }
    m = load_mosaic(_write_pair(tmp_path, sidecar))
    assert tuple(float(v) for v in m.pixel_from_enu(0.0, 0.0)) == pytest.approx((160.0, 120.0))
    rng = np.random.default_rng(3)
    cols, rows = rng.uniform(0, 319, 40), rng.uniform(0, 239, 40)
    east, north = m.enu_from_pixel(cols, rows)
    lat, lon = m.georef.latlon_from_enu(east, north)
    cols2, rows2 = m.pixel_from_latlon(lat, lon)
    assert np.max(np.hypot(cols2 - cols, rows2 - rows)) < 0.5
    assert np.max(np.hypot(cols2 - cols, rows2 - rows)) < 1e-4  # and in fact exact to float precision


@pytest.mark.parametrize("suffix", [".png", ".npy", ".jpg"])
def test_save_and_load_round_trip(tmp_path: Path, suffix: str) -> None:
    georef = MosaicGeoref(
        gsd_m=0.2,
        top_left_east_m=-31.0,
        top_left_north_m=22.0,
        origin=GeoReference(40.0, -83.02, 10.0),
        rotation_rad=0.1,
    )
    image = textured_image(300, 200)
    written = save_mosaic(Mosaic(image, georef, attribution="test imagery"), tmp_path / f"m{suffix}")
    loaded = load_mosaic(written)
    assert loaded.attribution == "test imagery"
    g = loaded.georef
    assert (g.gsd_m, g.top_left_east_m, g.top_left_north_m, g.rotation_rad) == pytest.approx(
        (0.2, -31.0, 22.0, 0.1)
    )
    assert g.origin == georef.origin
    diff = np.abs(loaded.image_rgb.astype(int) - image.astype(int))
    if suffix == ".jpg":
        assert diff.mean() < 1.5 and diff.max() <= 12  # JPEG q95, 4:4:4 chroma
    else:
        assert diff.max() == 0


def test_naip_geotiff_round_trip_and_exact_crs(naip_2016: Path) -> None:
    m = load_geotiff(naip_2016)
    assert m.shape_px == (934, 723)
    assert m.georef.crs == "EPSG:26914"
    assert m.gsd_m == pytest.approx(5.0, rel=1e-3)  # UTM scale factor near the central meridian
    assert abs(m.georef.rotation_rad) < math.radians(0.5)  # grid convergence, not zero
    assert m.georef.enu_fit_residual_m < 0.05
    rng = np.random.default_rng(0)
    cols, rows = rng.uniform(0, 933, 60), rng.uniform(0, 722, 60)
    # pixel -> ENU (similarity) -> lat/lon (tangent plane) -> pixel (exact UTM): within 0.5 px.
    east, north = m.enu_from_pixel(cols, rows)
    lat, lon = m.georef.latlon_from_enu(east, north)
    cols2, rows2 = m.pixel_from_latlon(lat, lon)
    assert np.max(np.hypot(cols2 - cols, rows2 - rows)) < 0.05
    # The raster's upper-left corner is where its GeoTIFF transform says (485900.6 E, 5209246.2 N, UTM 14N).
    from uasnav.world.georef import crs_transform

    lon0, lat0 = crs_transform("EPSG:26914", "EPSG:4326", 485900.6, 5209246.2)
    col0, row0 = m.pixel_from_latlon(lat0, lon0)
    assert (float(col0), float(row0)) == pytest.approx((-0.5, -0.5), abs=1e-6)


def test_naip_keeps_rgb_of_four_bands(naip_2016: Path) -> None:
    import rasterio

    with rasterio.open(naip_2016) as dataset:
        assert dataset.count == 4
        rgb = np.transpose(dataset.read([1, 2, 3]), (1, 2, 0))
    assert np.array_equal(load_geotiff(naip_2016).image_rgb, rgb)


def test_geographic_geotiff_is_resampled_to_enu(tmp_path: Path) -> None:
    """A GeoTIFF in EPSG:4326 (degree pixels) lands on a north-up ENU grid; a marker keeps its lat/lon."""
    import rasterio
    from affine import Affine

    width, height = 400, 300
    image = textured_image(width, height)
    draw_marker(image, 250, 100)
    d_lon, d_lat = 2e-5, 1.5e-5  # ~1.7 m x 1.67 m at 40 N
    west, north = -83.03, 40.005
    path = tmp_path / "geo.tif"
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=width,
        height=height,
        count=3,
        dtype="uint8",
        crs="EPSG:4326",
        transform=Affine(d_lon, 0.0, west, 0.0, -d_lat, north),
    ) as dst:
        dst.write(np.transpose(image, (2, 0, 1)))
    m = load_mosaic(path)
    assert m.georef.crs == LOCAL_ENU_CRS and m.georef.is_north_up
    assert m.gsd_m == pytest.approx(d_lat * 111_034.0, rel=3e-3)
    lat = north - (100 + 0.5) * d_lat
    lon = west + (250 + 0.5) * d_lon
    expected = m.pixel_from_latlon(lat, lon)
    found = marker_centroid(m.image_rgb)
    assert math.hypot(found[0] - float(expected[0]), found[1] - float(expected[1])) < 0.3


# --- bad inputs ---------------------------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(WorldError, match=r"does not exist"):
        load_mosaic(tmp_path / "nope.png")


def test_missing_sidecar(tmp_path: Path) -> None:
    path = write_image_rgb(textured_image(50, 40), tmp_path / "lonely.png")
    with pytest.raises(WorldError, match=r"sidecar .*lonely\.json.* does not exist"):
        load_mosaic(path)


@pytest.mark.parametrize("gsd", [-0.1, 0.0])
def test_non_positive_gsd(tmp_path: Path, gsd: float) -> None:
    with pytest.raises(ConfigError, match=r"gsd_m.*greater than 0.*got " + str(gsd)):
        load_mosaic(_write_pair(tmp_path, {**SIDECAR, "gsd_m": gsd}))


def test_misspelt_sidecar_key(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"unknown key 'gsd' \(misspelt\?\)"):
        load_mosaic(
            _write_pair(
                tmp_path, {"gsd": 0.1, "gsd_m": 0.1, "origin_latitude_deg": 1.0, "origin_longitude_deg": 2.0}
            )
        )


def test_missing_sidecar_key(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"missing required key 'origin_latitude_deg'"):
        load_mosaic(_write_pair(tmp_path, {"gsd_m": 0.1, "origin_longitude_deg": 2.0}))


def test_sidecar_not_json(tmp_path: Path) -> None:
    (tmp_path / "bad.json").write_text("{gsd_m: 0.1")
    with pytest.raises(WorldError, match="not valid JSON"):
        read_sidecar(tmp_path / "bad.json")


def test_unreadable_image(tmp_path: Path) -> None:
    (tmp_path / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n this is not a png")
    (tmp_path / "broken.json").write_text(json.dumps(SIDECAR))
    with pytest.raises(WorldError, match=r"cannot read image .*broken\.png"):
        load_mosaic(tmp_path / "broken.png")


def test_unsupported_suffix(tmp_path: Path) -> None:
    (tmp_path / "area.bmpx").write_bytes(b"x")
    with pytest.raises(WorldError, match="unsupported type"):
        load_mosaic(tmp_path / "area.bmpx")


def test_tif_without_crs_asks_for_a_sidecar(tmp_path: Path) -> None:
    import tifffile

    tifffile.imwrite(tmp_path / "plain.tif", textured_image(40, 30))
    with pytest.raises(WorldError, match="no CRS"):
        load_mosaic(tmp_path / "plain.tif")


def test_corrupt_geotiff(tmp_path: Path) -> None:
    (tmp_path / "broken.tif").write_bytes(b"II*\x00 definitely not a tiff")
    with pytest.raises(WorldError, match=r"cannot read GeoTIFF .*broken\.tif"):
        load_mosaic(tmp_path / "broken.tif")


def _write_geotiff(path: Path, crs: str, transform: object) -> None:
    import rasterio

    image = textured_image(80, 60)
    with rasterio.open(
        path, "w", driver="GTiff", width=80, height=60, count=3, dtype="uint8", crs=crs, transform=transform
    ) as dst:
        dst.write(np.transpose(image, (2, 0, 1)))


def test_engineering_crs_geotiff_is_one_clear_error(tmp_path: Path) -> None:
    from affine import Affine

    wkt = 'LOCAL_CS["Site grid",UNIT["metre",1],AXIS["X",EAST],AXIS["Y",NORTH]]'
    _write_geotiff(tmp_path / "site.tif", wkt, Affine(0.5, 0.0, 1000.0, 0.0, -0.5, 2000.0))
    with pytest.raises(WorldError) as error:
        load_mosaic(tmp_path / "site.tif")
    message = str(error.value)
    assert "site.tif" in message and "'Site grid'" in message and "engineering" in message
    assert "sidecar 'site.json'" in message and "\n" not in message


def test_truncated_geotiff_says_which_file_and_what_is_wrong(tmp_path: Path) -> None:
    from affine import Affine

    good = tmp_path / "good.tif"
    _write_geotiff(good, "EPSG:32617", Affine(0.5, 0.0, 330000.0, 0.0, -0.5, 4430000.0))
    data = good.read_bytes()
    (tmp_path / "cut.tif").write_bytes(data[: len(data) // 2])
    with pytest.raises(WorldError) as error:
        load_mosaic(tmp_path / "cut.tif")
    message = str(error.value)
    assert "cut.tif" in message and "See previous exception" not in message
    assert "Read error" in message and "truncated or corrupt" in message


# --- a GeoTIFF's georeferencing is range-checked before the geodesy (issue 18: sidecars were) ----------

#: GeoKeyDirectoryTag (34735): version 1.1.0, 3 keys: projected model, pixel-is-area, EPSG:32614 (UTM 14N)
_UTM_14N_KEYS = (1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, 32614)
#: ... geographic model, EPSG:4326
_WGS84_KEYS = (1, 1, 0, 3, 1024, 0, 1, 2, 1025, 0, 1, 1, 2048, 0, 1, 4326)
_NAN, _INF = float("nan"), float("inf")


def _raw_geotiff(
    path: Path,
    *,
    scale: tuple[float, ...] | None = (1.0, 1.0, 0.0),
    tie: tuple[float, ...] = (0.0, 0.0, 0.0, 500_000.0, 5_200_000.0, 0.0),
    matrix: tuple[float, ...] | None = None,
    keys: tuple[int, ...] = _UTM_14N_KEYS,
    size_px: int = 256,
) -> Path:
    """A ``size_px`` square GeoTIFF whose georeferencing tags hold exactly the numbers given (written by
    tifffile, which checks none of them: ModelPixelScale 33550, ModelTiepoint 33922,
    ModelTransformation 34264, GeoKeyDirectory 34735)."""
    import tifffile

    tags: list[tuple[int, int, int, tuple[float, ...] | tuple[int, ...], bool]] = [
        (34735, 3, len(keys), keys, False)
    ]
    if matrix is not None:
        tags.append((34264, 12, 16, matrix, False))
    else:
        tags.append((33922, 12, len(tie), tie, False))
        if scale is not None:
            tags.append((33550, 12, len(scale), scale, False))
    tifffile.imwrite(path, textured_image(size_px, size_px), photometric="rgb", extratags=tags)
    return path


_ABSURD_GEOTIFFS = {
    "scale-1e300": ({"scale": (1e300, 1e300, 0.0)}, "gives pixels of 1e+300 m"),
    "scale-nan": (
        {"scale": (_NAN, 1.0, 0.0)},
        "ModelPixelScaleTag (33550) holds a number that is not finite",
    ),
    "scale-inf": (
        {"scale": (1.0, _INF, 0.0)},
        "ModelPixelScaleTag (33550) holds a number that is not finite",
    ),
    "scale-zero": ({"scale": (0.0, 0.0, 0.0)}, "ModelPixelScaleTag (33550) holds [0, 0, 0]"),
    "scale-negative-x": ({"scale": (-1.0, 1.0, 0.0)}, "holds [-1, 1, 0]; pixel sizes must be above 0"),
    "scale-negative-y": ({"scale": (1.0, -1.0, 0.0)}, "a negative one is against the GeoTIFF specification"),
    "scale-1e-300": ({"scale": (1e-300, 1e-300, 0.0)}, "gives pixels of 1e-300 m"),
    "scale-10-km": ({"scale": (1e4, 1e4, 0.0)}, "from 0.001 m to 1000 m are accepted"),
    "tie-1e300": ({"tie": (0.0, 0.0, 0.0, 1e300, 5.2e6, 0.0)}, "corners reach 1e+300 m"),
    "tie-nan": ({"tie": (0.0, 0.0, 0.0, _NAN, 5.2e6, 0.0)}, "ModelTiepointTag (33922) holds a number that"),
    "latitude-4000": (
        {"keys": _WGS84_KEYS, "scale": (1e-5, 1e-5, 0.0), "tie": (0.0, 0.0, 0.0, -83.0, 4000.0, 0.0)},
        "latitudes 4000..4000",
    ),
    "geographic-1e300": (
        {"keys": _WGS84_KEYS, "scale": (1e300, 1e300, 0.0), "tie": (0.0, 0.0, 0.0, -83.0, 40.0, 0.0)},
        "off the globe",
    ),
    "matrix-nan": (
        {"matrix": (1.0, 0, 0, 5e5, 0, -1.0, 0, _NAN, 0, 0, 0, 0, 0, 0, 0, 1)},
        "ModelTransformationTag (34264) holds a number that is not finite",
    ),
    "matrix-degenerate": (
        {"matrix": (1.0, 1.0, 0, 5e5, 1.0, 1.0, 0, 5.2e6, 0, 0, 0, 0, 0, 0, 0, 1)},
        "is degenerate",
    ),
    "extent-600-km": (
        {"scale": (1000.0, 1000.0, 0.0), "size_px": 600},
        "more than the 500 km a mosaic may cover",
    ),
}


@pytest.mark.parametrize("case", sorted(_ABSURD_GEOTIFFS))
def test_absurd_geotiff_georeferencing_is_refused_before_the_geodesy(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """1e300, NaN, 0 or a negative pixel scale or tie point: one ConfigError naming the file and the
    numbers, before any coordinate reaches the geodesy, with no warning (GDAL's nor numpy's)."""
    import warnings

    import uasnav.world.mosaic_io as mosaic_io

    def geodesy(*args: object, **kwargs: object) -> object:
        raise AssertionError(f"the geodesy saw {case}")

    monkeypatch.setattr(mosaic_io, "crs_transform", geodesy)
    tags, expected = _ABSURD_GEOTIFFS[case]
    path = _raw_geotiff(tmp_path / f"{case}.tif", **tags)  # type: ignore[arg-type]
    with warnings.catch_warnings(record=True) as caught, pytest.raises(ConfigError) as refused:
        warnings.simplefilter("always")
        load_mosaic(path)
    message = str(refused.value)
    assert f"GeoTIFF {str(path)!r}" in message and expected in message, message
    assert "\n" not in message
    assert [str(w.message) for w in caught] == []
    assert [r.getMessage() for r in caplog.records if r.levelno >= 30] == []


def test_sound_geotiffs_written_the_same_way_still_load(tmp_path: Path) -> None:
    """The checks refuse the numbers above, not these files: north-up UTM, a rotated transform, WGS84."""
    north_up = load_mosaic(_raw_geotiff(tmp_path / "utm.tif"))
    assert north_up.georef.gsd_m == pytest.approx(1.0, rel=1e-3)  # UTM's scale factor: 1.0004
    assert north_up.georef.rotation_rad == pytest.approx(0.0, abs=1e-3)  # grid convergence
    c, s = math.cos(0.5), math.sin(0.5)
    rotated = load_mosaic(
        _raw_geotiff(
            tmp_path / "rotated.tif", matrix=(c, -s, 0, 5e5, -s, -c, 0, 5.2e6, 0, 0, 0, 0, 0, 0, 0, 1)
        )
    )
    assert rotated.georef.gsd_m == pytest.approx(1.0, rel=1e-3)
    assert abs(rotated.georef.rotation_rad) == pytest.approx(0.5, abs=1e-3)
    geographic = load_mosaic(
        _raw_geotiff(
            tmp_path / "wgs84.tif", keys=_WGS84_KEYS, scale=(1e-5, 1e-5, 0.0), tie=(0, 0, 0, -83.0, 40.0, 0)
        )
    )
    assert geographic.georef.gsd_m == pytest.approx(1.11, rel=0.01)


def test_a_mirrored_geotiff_is_refused_after_the_geodesy_says_so(tmp_path: Path) -> None:
    """Columns running west in a north-up image: refused (it was a confusing "east 127.6..-127.6 m")."""
    path = _raw_geotiff(
        tmp_path / "mirror.tif", matrix=(-1.0, 0, 0, 5e5, 0, -1.0, 0, 5.2e6, 0, 0, 0, 0, 0, 0, 0, 1)
    )
    with pytest.raises(ConfigError, match=r"mirror\.tif.*is mirrored"):
        load_mosaic(path)
