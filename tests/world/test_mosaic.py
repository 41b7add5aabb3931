"""Mosaic geometry: pixel <-> ENU <-> lat/lon, crops and nadir views land features where they should."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import map_coordinates
from world_helpers import draw_marker, marker_centroid, textured_image

from uasnav.errors import ConfigError, WorldError
from uasnav.frames import GeoReference
from uasnav.world.georef import MosaicGeoref, fit_similarity
from uasnav.world.mosaic import Mosaic

ORIGIN = GeoReference(40.0, -83.02, 220.0)


def _mosaic(
    width_px: int = 800, height_px: int = 600, gsd_m: float = 0.1, rotation_rad: float = 0.0
) -> Mosaic:
    georef = MosaicGeoref(
        gsd_m=gsd_m,
        top_left_east_m=-width_px * gsd_m / 2,
        top_left_north_m=height_px * gsd_m / 2,
        origin=ORIGIN,
        rotation_rad=rotation_rad,
    )
    return Mosaic(textured_image(width_px, height_px), georef)


def test_pixel_centre_convention() -> None:
    m = _mosaic()
    # Pixel (0, 0) is centred half a pixel in from the top-left corner (docs/architecture.md).
    east, north = m.enu_from_pixel(0, 0)
    assert (float(east), float(north)) == pytest.approx((-40.0 + 0.05, 30.0 - 0.05))
    col, row = m.pixel_from_enu(0.0, 0.0)
    assert (float(col), float(row)) == pytest.approx((399.5, 299.5))
    assert m.bounds_enu_m() == pytest.approx((-40.0, -30.0, 40.0, 30.0))


@pytest.mark.parametrize("rotation_deg", [0.0, 17.0, -90.0])
def test_round_trip_pixel_enu_latlon_pixel(rotation_deg: float) -> None:
    m = _mosaic(rotation_rad=math.radians(rotation_deg))
    rng = np.random.default_rng(1)
    cols, rows = rng.uniform(-0.5, 799.5, 50), rng.uniform(-0.5, 599.5, 50)
    lat, lon = m.latlon_from_pixel(cols, rows)
    cols2, rows2 = m.pixel_from_latlon(lat, lon)
    assert np.max(np.hypot(cols2 - cols, rows2 - rows)) < 1e-3  # far under the 0.5 px requirement


def test_rotation_is_compass_heading_of_image_up() -> None:
    # Image up pointing east (heading 90 deg): moving up one row moves one GSD east.
    m = _mosaic(rotation_rad=math.pi / 2)
    e0, n0 = m.enu_from_pixel(100, 100)
    e1, n1 = m.enu_from_pixel(100, 99)
    assert (float(e1 - e0), float(n1 - n0)) == pytest.approx((0.1, 0.0), abs=1e-12)
    # ... and moving right one column moves one GSD south.
    e2, n2 = m.enu_from_pixel(101, 100)
    assert (float(e2 - e0), float(n2 - n0)) == pytest.approx((0.0, -0.1), abs=1e-12)


def test_latlon_moves_by_metres() -> None:
    m = _mosaic()
    lat0, lon0 = m.latlon_from_pixel(399.5, 299.5)  # the origin
    assert (float(lat0), float(lon0)) == pytest.approx((40.0, -83.02), abs=1e-9)
    lat1, _ = m.latlon_from_pixel(399.5, 299.5 - 100)  # 10 m north
    # One degree of latitude is ~111.03 km at 40 N.
    assert float(lat1 - lat0) * 111_034.0 == pytest.approx(10.0, rel=2e-3)


def test_fit_similarity_recovers_georef() -> None:
    m = _mosaic(rotation_rad=0.3, gsd_m=0.37)
    cols, rows = np.meshgrid(np.linspace(0, 799, 5), np.linspace(0, 599, 5))
    east, north = m.enu_from_pixel(cols, rows)
    fit = fit_similarity(cols, rows, east, north)
    assert fit.gsd_m == pytest.approx(0.37)
    assert fit.rotation_rad == pytest.approx(0.3)
    assert (fit.top_left_east_m, fit.top_left_north_m) == pytest.approx(
        (m.georef.top_left_east_m, m.georef.top_left_north_m)
    )
    assert fit.max_residual_m < 1e-9


@pytest.mark.parametrize("crop_gsd_m", [None, 0.25, 0.04])
def test_feature_lands_on_expected_pixel_after_crop(crop_gsd_m: float | None) -> None:
    m = _mosaic()
    image = m.image_rgb.copy()
    draw_marker(image, 523, 211)
    m = Mosaic(image, m.georef)
    east, north = (float(v) for v in m.enu_from_pixel(523, 211))
    crop = m.crop(-3.3, -7.9, 31.7, 21.1, gsd_m=crop_gsd_m)
    gsd = crop_gsd_m or 0.1
    assert crop.shape_px == (round(35.0 / gsd), round(29.0 / gsd))
    assert (crop.georef.top_left_east_m, crop.georef.top_left_north_m) == (-3.3, 21.1)
    expected_col, expected_row = crop.pixel_from_enu(east, north)
    # Continuous pixel position of the feature in the crop: ((east - east_min) / gsd - 0.5, ...).
    assert float(expected_col) == pytest.approx((east + 3.3) / gsd - 0.5)
    found_col, found_row = marker_centroid(crop.image_rgb)
    assert math.hypot(found_col - float(expected_col), found_row - float(expected_row)) < 0.15


def test_crop_outside_is_an_error() -> None:
    m = _mosaic()
    with pytest.raises(WorldError, match="leaves the mosaic"):
        m.crop(-50.0, 0.0, 10.0, 10.0)
    with pytest.raises(ConfigError, match="east_max > east_min"):
        m.crop(10.0, 0.0, -10.0, 10.0)
    partial = m.crop(-50.0, 0.0, 10.0, 10.0, allow_outside=True)
    assert partial.image_rgb[:, :50].max() == 0  # the 10 m off the west edge are black


@pytest.mark.parametrize(
    ("heading_deg", "expected_offset_px"),
    [
        # Marker 6 m east and 3 m north of the view centre; the view has 0.05 m/px: 120 px and 60 px.
        (0.0, (120.0, -60.0)),  # facing north: east is right, north is up
        (90.0, (-60.0, -120.0)),  # facing east: east is up, north is left (right is south)
        (180.0, (-120.0, 60.0)),  # facing south: east is left, north is down
        (-90.0, (60.0, 120.0)),  # facing west: east is down, north is right
    ],
)
def test_view_puts_marker_where_the_heading_says(
    heading_deg: float, expected_offset_px: tuple[float, float]
) -> None:
    m = _mosaic()
    image = m.image_rgb.copy()
    col, row = (round(float(v)) for v in m.pixel_from_enu(6.05, 2.95))  # the pixel centred at (6.05, 2.95)
    draw_marker(image, col, row)
    m = Mosaic(image, m.georef)
    east, north = (float(v) for v in m.enu_from_pixel(col, row))
    view = m.view(
        east - 6.0,
        north - 3.0,
        heading_ned_rad=math.radians(heading_deg),
        footprint_m=(32.0, 24.0),
        size_px=(640, 480),
    )
    found = marker_centroid(view)
    centre = (319.5, 239.5)
    assert found[0] - centre[0] == pytest.approx(expected_offset_px[0], abs=0.15)
    assert found[1] - centre[1] == pytest.approx(expected_offset_px[1], abs=0.15)


def test_view_heading_30_degrees_matches_geometry() -> None:
    m = _mosaic()
    image = m.image_rgb.copy()
    draw_marker(image, 600, 150)
    m = Mosaic(image, m.georef)
    east, north = (float(v) for v in m.enu_from_pixel(600, 150))
    heading = math.radians(30.0)
    view = m.view(5.0, 4.0, heading_ned_rad=heading, footprint_m=(48.0, 36.0), size_px=(640, 480))
    found_col, found_row = marker_centroid(view)
    # Expected: project the offset on the image right (heading + 90) and down axes.
    de, dn = east - 5.0, north - 4.0
    right = de * math.cos(heading) - dn * math.sin(heading)
    up = de * math.sin(heading) + dn * math.cos(heading)
    assert found_col == pytest.approx(319.5 + right / 0.075, abs=0.15)
    assert found_row == pytest.approx(239.5 - up / 0.075, abs=0.15)
    # And enu_of_view_pixel inverts it.
    e, n = m.enu_of_view_pixel(
        found_col, found_row, 5.0, 4.0, heading_ned_rad=heading, footprint_m=(48.0, 36.0)
    )
    assert (float(e), float(n)) == pytest.approx((east, north), abs=0.02)


def test_view_equals_reference_bilinear_sampling() -> None:
    """The single-warp fast path equals sampling every view pixel through the documented formula."""
    m = _mosaic()
    heading = 0.7
    size = (160, 120)
    view = m.view(
        3.0, -2.0, heading_ned_rad=heading, footprint_m=(12.0, 9.0), size_px=size
    )  # 0.075 m/px: upsampling
    xs, ys = np.meshgrid(np.arange(size[0]), np.arange(size[1]))
    sx, sy = 12.0 / size[0], 9.0 / size[1]
    dx, dy = (xs + 0.5 - size[0] / 2) * sx, (ys + 0.5 - size[1] / 2) * sy
    east = 3.0 + dx * math.cos(heading) - dy * math.sin(heading)
    north = -2.0 - dx * math.sin(heading) - dy * math.cos(heading)
    col, row = m.pixel_from_enu(east, north)
    reference = np.stack(
        [map_coordinates(m.image_rgb[:, :, c].astype(np.float64), [row, col], order=1) for c in range(3)],
        axis=-1,
    )
    assert np.abs(view.astype(np.float64) - reference).max() <= 1.0  # cv2 uses 5-bit sub-pixel weights


def test_shrinking_view_is_area_averaged() -> None:
    """A 1-px checkerboard viewed at 4x coarser GSD is flat grey (no aliasing), not a moire."""
    board = (np.indices((400, 400)).sum(axis=0) % 2 * 255).astype(np.uint8)
    image = np.repeat(board[:, :, None], 3, axis=2)
    m = Mosaic(image, MosaicGeoref(gsd_m=0.1, top_left_east_m=-20.0, top_left_north_m=20.0, origin=ORIGIN))
    view = m.view(0.0, 0.0, heading_ned_rad=0.2, footprint_m=(24.0, 18.0), size_px=(60, 45))
    assert abs(float(view.mean()) - 127.5) < 2.0
    assert float(view.std()) < 3.0


def test_view_inside_and_black_outside() -> None:
    m = _mosaic()
    assert m.view_inside(0.0, 0.0, footprint_m=(60.0, 45.0))
    assert not m.view_inside(0.0, 0.0, heading_ned_rad=math.radians(45), footprint_m=(60.0, 45.0))
    view = m.view(40.0, 0.0, footprint_m=(20.0, 10.0), size_px=(200, 100))
    assert view[:, 105:].max() == 0 and view[:, :95].min() > 0


def test_bad_mosaic_inputs() -> None:
    georef = MosaicGeoref(gsd_m=0.1, top_left_east_m=0.0, top_left_north_m=0.0, origin=ORIGIN)
    with pytest.raises(WorldError, match="uint8"):
        Mosaic(np.zeros((10, 10, 3), np.float32), georef)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="gsd_m"):
        MosaicGeoref(gsd_m=-0.1, top_left_east_m=0.0, top_left_north_m=0.0, origin=ORIGIN)
    with pytest.raises(ConfigError, match="footprint_m"):
        _mosaic().view(0.0, 0.0, footprint_m=(0.0, 10.0))
