"""Rendering appearances: determinism, seasons, shadows (direction and length), clouds, wetness."""

from __future__ import annotations

import datetime as dt
import math

import cv2
import numpy as np
import pytest

from uasnav.config import validate_mapping
from uasnav.errors import ConfigError
from uasnav.perturbation import CONDITIONS, ChangeSpec, GroundCondition, SunSpec
from uasnav.world.procedural import (
    Building,
    Layout,
    LayoutObjects,
    LayoutSpec,
    RoofPart,
    SemanticClass,
    Tree,
    generate_layout,
    render_ground,
    shadow_mask,
    shadow_vector_m,
)
from uasnav.world.procedural.appearance import palette
from uasnav.world.procedural.geometry import rect_corners
from uasnav.world.procedural.layout import rasterize
from uasnav.world.procedural.render import lambert_reference, lambert_table, normal_code
from uasnav.world.procedural.shadows import shadow_masks
from uasnav.world.sun import SunPosition

SITE = {"latitude_deg": 40.0, "longitude_deg": -83.0}
SMALL = LayoutSpec(width_m=120.0, height_m=90.0, seed=7)


@pytest.fixture(scope="module")
def layout() -> Layout:
    return generate_layout(SMALL)


def _ground(season: str = "summer", **kw: object) -> GroundCondition:
    return GroundCondition(season=season, **kw)  # type: ignore[arg-type]


def test_same_seed_and_condition_give_identical_mosaics(layout: Layout) -> None:
    cond = CONDITIONS["autumn-morning-clear"].ground
    a = render_ground(layout, cond, **SITE)
    b = render_ground(generate_layout(SMALL), cond, **SITE)
    assert a.shape == (*SMALL.shape_px, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b)
    c = render_ground(generate_layout(SMALL.replaced(seed=8)), cond, **SITE)
    assert np.mean(np.abs(a.astype(int) - c.astype(int))) > 10.0


def test_conditions_keep_the_layout_and_change_the_appearance(layout: Layout) -> None:
    semantic_before = layout.semantic.copy()
    summer = render_ground(layout, _ground("summer"), **SITE)
    snow = render_ground(
        layout, _ground("winter-snow", sun=SunSpec(date=dt.date(2025, 1, 20), solar_time_h=12.0)), **SITE
    )
    autumn = render_ground(
        layout, _ground("autumn", sun=SunSpec(date=dt.date(2025, 10, 20), solar_time_h=12.0)), **SITE
    )
    assert np.array_equal(layout.semantic, semantic_before)
    sem = layout.semantic
    roof = sem == SemanticClass.ROOF
    lawn = sem == SemanticClass.LAWN
    tree = sem == SemanticClass.TREE
    # Snow on roofs and lawns: much brighter.
    assert snow[roof].mean() > summer[roof].mean() + 60.0
    assert snow[lawn].mean() > summer[lawn].mean() + 80.0
    # Autumn crowns turn red/orange/yellow: red rises against green.
    summer_rg = summer[tree][:, 0].mean() / summer[tree][:, 1].mean()
    autumn_rg = autumn[tree][:, 0].mean() / autumn[tree][:, 1].mean()
    assert autumn_rg > summer_rg + 0.25
    # Roads stay roads: in summer they are grey (low saturation).
    road = summer[sem == SemanticClass.ROAD].astype(float)
    assert np.mean(road.max(axis=1) - road.min(axis=1)) < 25.0


def test_texture_is_not_flat_on_lawns_and_roofs(layout: Layout) -> None:
    img = render_ground(layout, _ground("summer"), **SITE)
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float32)
    # Local texture: high-pass energy inside lawns and roofs (shadow edges excluded by erosion).
    high = np.abs(gray - cv2.GaussianBlur(gray, (0, 0), 2.0))
    for cls in (SemanticClass.LAWN, SemanticClass.ROOF):
        inside = cv2.erode((layout.semantic == cls).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
        assert float(high[inside].mean()) > 1.5, cls
    # SIFT finds plenty of features in a 96 m x 72 m view (resized to the matching tile size).
    view = cv2.resize(
        cv2.cvtColor(img[:720, :960], cv2.COLOR_RGB2GRAY), (640, 480), interpolation=cv2.INTER_AREA
    )
    assert len(cv2.SIFT_create().detect(view)) > 300


def test_change_over_time_is_seeded_and_visible(layout: Layout) -> None:
    base = _ground("summer")
    changed = base.replaced(change=ChangeSpec(moved_cars_fraction=0.8, changed_houses=2, seed=5).model_dump())
    a = render_ground(layout, base, **SITE)
    b = render_ground(layout, changed, **SITE)
    b2 = render_ground(generate_layout(SMALL), changed, **SITE)
    assert np.array_equal(b, b2)
    # Outside lawns (whose grain differs per condition) the change is local: cars, houses, crowns.
    changed_layout = layout.changed(ChangeSpec(moved_cars_fraction=0.8, changed_houses=2, seed=5))
    grassy = (SemanticClass.LAWN, SemanticClass.GRASS)
    stable = ~np.isin(layout.semantic, grassy) & ~np.isin(changed_layout.semantic, grassy)
    differs = np.any(a != b, axis=2)[stable]
    assert 0.001 < differs.mean() < 0.3
    assert np.any(changed_layout.semantic != layout.semantic)


def test_cloud_shadows_darken_about_the_requested_fraction(layout: Layout) -> None:
    clear = render_ground(layout, _ground("summer"), **SITE).astype(np.float32).mean(axis=2)
    cloudy = render_ground(layout, _ground("summer", cloud_cover=0.4), **SITE).astype(np.float32).mean(axis=2)
    darker = cloudy < 0.8 * clear
    assert 0.2 < float(darker.mean()) < 0.6


def test_wet_roads_are_darker(layout: Layout) -> None:
    dry = render_ground(layout, _ground("summer"), **SITE)
    wet = render_ground(layout, _ground("summer", wetness=1.0), **SITE)
    road = layout.semantic == SemanticClass.ROAD
    assert wet[road].mean() < 0.85 * dry[road].mean()


# --- shadows on open lawn ---------------------------------------------------------------------


def _open_lawn(objects: LayoutObjects) -> Layout:
    spec = LayoutSpec(width_m=80.0, height_m=80.0, seed=1)
    return rasterize(spec, objects)


def _direction(sun: SunPosition) -> np.ndarray:
    d = shadow_vector_m(sun)
    return d / np.hypot(*d)


def _pixels_m(mask: np.ndarray, g: float) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    return np.stack([(cols + 0.5) * g, (rows + 0.5) * g], axis=1)


@pytest.mark.parametrize(("elevation_deg", "azimuth_deg"), [(35.0, 210.0), (20.0, 100.0), (60.0, 300.0)])
def test_a_box_house_shadow_points_away_from_the_sun_with_length_h_over_tan_el(
    elevation_deg: float, azimuth_deg: float
) -> None:
    height_m = 6.0
    part = RoofPart((40.0, 40.0), 5.0, 4.0, 0.3, height_m, height_m, "flat")
    lay = _open_lawn(LayoutObjects(buildings=(Building(0, -1, "house", (part,), 0),)))
    sun = SunPosition(math.radians(elevation_deg), math.radians(azimuth_deg))
    ground, _ = shadow_masks(lay, sun)
    g = lay.gsd_m
    corners = rect_corners(part.center_m, part.half_length_m, part.half_width_m, part.angle_rad)
    d_hat = _direction(sun)
    shaded = _pixels_m(ground > 0, g)
    # Length: the far edge of the shadow beyond the far edge of the footprint, along d_hat.
    length = shaded @ d_hat
    expected = height_m / math.tan(sun.elevation_rad)
    assert length.max() - (corners @ d_hat).max() == pytest.approx(expected, abs=2 * g)
    # Direction: the shadow beyond the footprint lies along d_hat from the house.
    footprint = lay.surface_height_m > 0
    beyond = _pixels_m((ground > 0) & ~footprint, g)
    offset = beyond.mean(axis=0) - np.asarray(part.center_m)
    angle = math.degrees(math.atan2(offset[1], offset[0]) - math.atan2(d_hat[1], d_hat[0]))
    assert abs((angle + 180.0) % 360.0 - 180.0) < 3.0
    # The sun side of the house is lit: no shadow a metre beyond the footprint towards the sun.
    towards_sun = np.asarray(part.center_m) - d_hat * (
        math.hypot(part.half_length_m, part.half_width_m) + 1.0
    )
    assert ground[int(towards_sun[1] / g), int(towards_sun[0] / g)] == 0


def test_a_tree_shadow_matches_the_projected_crown_and_shows_in_the_image() -> None:
    tree = Tree(0, (40.0, 40.0), 4.0, 14.0, 4.0, "maple", 0)
    lay = _open_lawn(LayoutObjects(trees=(tree,)))
    sun = SunPosition(math.radians(30.0), math.radians(160.0))
    g = lay.gsd_m
    d_hat = _direction(sun)
    cot = 1.0 / math.tan(sun.elevation_rad)
    mask = shadow_mask(lay, sun, soften=False)
    proj = _pixels_m(mask > 0.5, g) @ d_hat - np.asarray(tree.center_m) @ d_hat
    # Ellipsoid crown from 4 to 14 m: the shadow reaches mid-height * cot + its semi-major axis.
    c = 0.5 * (tree.height_m - tree.crown_base_m)
    far = 0.5 * (tree.height_m + tree.crown_base_m) * cot + math.hypot(tree.radius_m, c * cot)
    assert proj.max() == pytest.approx(far, abs=2 * g)
    # In the rendered mosaic the lawn in that shadow is much darker than sunlit lawn.
    img = (
        render_ground(lay, _ground("summer", sun=SunSpec(elevation_deg=30.0, azimuth_deg=160.0)), **SITE)
        .astype(np.float32)
        .mean(axis=2)
    )
    in_shadow = np.asarray(tree.center_m) + d_hat * (0.5 * (tree.height_m + tree.crown_base_m) * cot + 1.0)
    sunlit = np.asarray(tree.center_m) - d_hat * (tree.radius_m + 6.0)

    def patch(p: np.ndarray) -> float:
        r, cc = int(p[1] / g), int(p[0] / g)
        return float(img[r - 5 : r + 5, cc - 5 : cc + 5].mean())

    assert patch(in_shadow) < 0.6 * patch(sunlit)


def test_lambert_lookup_matches_the_float_reference(layout: Layout) -> None:
    sun = SunPosition(math.radians(40.0), math.radians(120.0))
    normals = layout.surface_normal_xy
    fast = np.take(lambert_table(sun), normal_code(normals)).astype(np.float32) / 180.0
    slow = lambert_reference(normals, sun)
    assert np.max(np.abs(fast - slow)) < 0.01


def test_bad_ground_inputs_raise_config_error(layout: Layout) -> None:
    with pytest.raises(ConfigError, match="season"):
        validate_mapping(GroundCondition, {"season": "monsoon"})
    with pytest.raises(ConfigError, match="monsoon"):
        palette("monsoon")
    bogus = GroundCondition.model_construct(
        season="monsoon", sun=SunSpec(elevation_deg=50.0, azimuth_deg=180.0)
    )
    with pytest.raises(ConfigError, match="monsoon"):
        render_ground(layout, bogus, **SITE)
    with pytest.raises(ConfigError, match="elevation"):
        render_ground(
            layout, _ground("summer", sun=SunSpec(date=dt.date(2025, 7, 1), solar_time_h=23.0)), **SITE
        )
