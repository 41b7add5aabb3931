"""Change at a drone's scale: days (cars, clutter), the flight's own sun, seasons, the map an orthophoto."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from uasnav.perturbation import CONDITIONS, ChangeSpec, GroundCondition
from uasnav.world.procedural import (
    Building,
    Layout,
    LayoutObjects,
    LayoutSpec,
    RoofPart,
    generate_layout,
    render_ground,
)
from uasnav.world.procedural.acquisition import draw_acquisition
from uasnav.world.procedural.classes import Material, SemanticClass
from uasnav.world.procedural.epoch_model import DEFAULT_EPOCH_MODEL
from uasnav.world.procedural.epochs import epoch_scene
from uasnav.world.procedural.layout import rasterize
from uasnav.world.procedural.objects import Tree
from uasnav.world.procedural.render import render_layout
from uasnav.world.procedural.shadows import shadow_masks, shadow_vector_m
from uasnav.world.sun import SunPosition, sun_position

SITE = {"latitude_deg": 40.0, "longitude_deg": -83.0}
SPEC = LayoutSpec(width_m=160.0, height_m=120.0, seed=7)
FLIGHTS = ("summer-noon-clear", "autumn-noon-clear+2y", "spring-morning-haze+3y", "reference+2y")


@pytest.fixture(scope="module")
def layout() -> Layout:
    return generate_layout(SPEC)


def _flight_objects(layout: Layout, name: str) -> LayoutObjects:
    scene = epoch_scene(layout, CONDITIONS[name].ground, latitude_deg=SITE["latitude_deg"])
    return scene.layout.objects


# --- days: every car moved or gone, the clutter drawn afresh -----------------------------------------


@pytest.mark.parametrize("name", FLIGHTS)
def test_the_map_and_a_flight_differ_in_every_cars_position(layout: Layout, name: str) -> None:
    on_map = np.asarray([c.center_m for c in layout.objects.cars])
    flight = _flight_objects(layout, name).cars
    assert len(on_map) > 10 and len(flight) > 0.6 * len(on_map), "the slots are refilled, not emptied"
    for car in flight:
        nearest = float(np.min(np.hypot(*(on_map - np.asarray(car.center_m)).T)))
        assert nearest >= 0.45, f"{name}: car {car.index} stands {nearest:.2f} m from where a map's car stood"


def test_the_clutter_of_the_map_is_not_the_flights(layout: Layout) -> None:
    on_map = layout.objects.clutter
    kinds = {c.kind for c in on_map}
    assert {"trampoline", "table", "chair", "bin"} <= kinds, kinds
    for name in ("summer-noon-clear", "autumn-noon-clear+2y"):
        flight = _flight_objects(layout, name).clutter
        assert len(flight) > 0.5 * len(on_map)
        same = {(c.kind, c.center_m) for c in on_map} & {(c.kind, c.center_m) for c in flight}
        assert len(same) < 0.05 * len(on_map), f"{name}: {len(same)} items where the map had them"
    # Rasterised: trampolines and furniture are in the map's rasters, with heights that cast shadows.
    mat = layout.material
    assert np.any(mat == Material.TRAMPOLINE_MAT)
    clutter = np.isin(layout.semantic, [SemanticClass.CLUTTER])
    assert clutter.any() and float(layout.surface_height_m[clutter].max()) > 0.7


def test_days_seasons_and_the_map_are_deterministic_per_seed(layout: Layout) -> None:
    again = generate_layout(SPEC)
    assert again.objects == layout.objects and again.same_rasters(layout)
    ground = CONDITIONS["autumn-noon-clear+2y"].ground
    a = render_ground(layout, ground, **SITE)
    assert np.array_equal(a, render_ground(again, ground, **SITE))
    reference = CONDITIONS["reference"].ground
    assert np.array_equal(render_ground(layout, reference, **SITE), render_ground(again, reference, **SITE))
    other = generate_layout(SPEC.replaced(seed=8))
    assert other.objects.clutter != layout.objects.clutter
    assert float(np.mean(np.abs(a.astype(int) - render_ground(other, ground, **SITE).astype(int)))) > 10.0


# --- shadows: the sun of the flight's own date and time --------------------------------------------


def _box_house() -> tuple[Layout, RoofPart]:
    part = RoofPart((40.0, 40.0), 4.0, 3.0, 0.2, 8.0, 8.0, "flat")
    spec = LayoutSpec(width_m=80.0, height_m=80.0, gsd_m=0.1, seed=3)
    objects = LayoutObjects(buildings=(Building(0, -1, "house", (part,), 0),))
    lay = rasterize(spec, objects)
    lay.material[...] = Material.GRASS
    lay.surface_height_cm[lay.surface_height_cm > 0] = 800
    return lay, part


def _shadow_bearing_deg(
    mask: np.ndarray, footprint: np.ndarray, centre: tuple[float, float], g: float
) -> float:
    rows, cols = np.nonzero(mask & ~footprint)
    dx = float(((cols + 0.5) * g).mean() - centre[0])
    dy = float(((rows + 0.5) * g).mean() - centre[1])  # south
    return math.degrees(math.atan2(dx, -dy)) % 360.0  # compass bearing of the shadow from the house


@pytest.mark.parametrize(
    "name",
    [
        "autumn-noon-clear+2y",
        "spring-morning-clear+2y",
        "summer-evening-haze+4y",
        "winter-bare-morning-clear",
    ],
)
def test_a_shadow_points_away_from_the_flights_own_sun(name: str) -> None:
    lay, part = _box_house()
    # (No houses changed: the one house of this layout would be the one a flight's change pulls down.)
    ground = CONDITIONS[name].ground.replaced(change=ChangeSpec())
    flight_sun = sun_position(ground.sun, **SITE)
    scene = epoch_scene(lay, ground, latitude_deg=SITE["latitude_deg"])
    # The flight's own date and time: no other acquisition's sun.
    assert abs(math.degrees(scene.sun.azimuth_rad - flight_sun.azimuth_rad)) < 0.01
    assert abs(math.degrees(scene.sun.elevation_rad - flight_sun.elevation_rad)) < 0.01
    away = (math.degrees(flight_sun.azimuth_rad) + 180.0) % 360.0
    footprint = scene.layout.surface_height_m > 0
    cast, _ = shadow_masks(scene.layout, scene.sun)
    bearing = _shadow_bearing_deg(cast > 0, footprint, part.center_m, lay.gsd_m)
    assert abs((bearing - away + 180.0) % 360.0 - 180.0) < 2.0, (name, bearing, away)
    # As rendered: the lawn darkens there (against the same rasters with nothing casting a shadow).
    lit = render_layout(scene.layout, scene.ground, **SITE).astype(np.float32).mean(axis=2)
    uncast = dataclasses.replace(scene.layout, objects=LayoutObjects(), _cache={})
    lit0 = render_layout(uncast, scene.ground, **SITE).astype(np.float32).mean(axis=2)
    dark = lit < 0.9 * np.maximum(lit0, 1.0)  # (a low winter sun lights a lawn little more than the sky)
    bearing = _shadow_bearing_deg(dark, footprint, part.center_m, lay.gsd_m)
    assert abs((bearing - away + 180.0) % 360.0 - 180.0) < 2.0, (name, bearing, away)


def test_another_years_orthophoto_has_its_own_time_of_day_a_drone_flight_does_not() -> None:
    model = DEFAULT_EPOCH_MODEL
    ortho = draw_acquisition(7, 2, model.acquisition, imagery="orthophoto", basemap=model.basemap)
    drone = draw_acquisition(7, 2, model.acquisition, imagery="drone", basemap=model.basemap)
    assert ortho.solar_time_offset_h != 0.0 and ortho.lean_tan > 0 and ortho.base_lean_tan > 0
    assert drone.solar_time_offset_h == 0.0 and drone.date_offset_days == 0.0
    assert drone.lean_tan == 0.0 and drone.base_lean_tan == 0.0 and drone.blur_m == 0.0
    assert drone.misregistration_m > 0.0, "the registration between the map and the flight is left"
    assert draw_acquisition(7, 0, model.acquisition, imagery="drone").is_identity


# --- the map: an orthophoto with its own lean; seasons -------------------------------------------------


def test_the_map_leans_and_a_drone_flight_sees_roofs_on_their_footprints() -> None:
    lay, _part = _box_house()
    reference = CONDITIONS["reference"].ground
    assert reference.imagery == "orthophoto"
    drone = reference.replaced(imagery="drone")
    leaned = render_ground(lay, reference, **SITE).astype(np.float32).mean(axis=2)
    straight = render_ground(lay, drone, **SITE).astype(np.float32).mean(axis=2)
    roof_grey = float(np.median(straight[lay.surface_height_m > 0]))
    footprint = lay.surface_height_m > 0

    def roof_centre(image: np.ndarray) -> np.ndarray:
        rows, cols = np.nonzero(np.abs(image - roof_grey) < 6.0)
        return np.array([cols.mean(), rows.mean()]) * lay.gsd_m

    shift = float(np.hypot(*(roof_centre(leaned) - roof_centre(straight))))
    expected = 8.0 * math.tan(math.radians(DEFAULT_EPOCH_MODEL.basemap.lean_deg))
    assert 0.3 * expected < shift < 2.0 * expected, (shift, expected)
    assert np.count_nonzero(np.abs(straight - roof_grey) < 6.0) > 0.9 * np.count_nonzero(footprint)


def test_an_autumn_flight_has_thinning_crowns_fallen_leaves_and_dry_lawns(layout: Layout) -> None:
    summer = render_ground(layout, CONDITIONS["summer-noon-clear"].ground, **SITE)
    autumn = render_ground(layout, CONDITIONS["autumn-noon-clear"].ground, **SITE)
    lawn = np.isin(layout.semantic, [SemanticClass.LAWN]) & (layout.canopy == 0)
    near_trees = lawn & (layout.surface_height_cm == 0)
    rgb = autumn.astype(int)
    leaves = (rgb[..., 0] > rgb[..., 1] + 25) & (rgb[..., 0] > rgb[..., 2] + 50)  # orange and brown
    assert leaves[near_trees].mean() > 0.05, "fallen leaves lie on the lawns"
    assert (
        leaves[near_trees].mean()
        > 5 * (summer[..., 0].astype(int) > summer[..., 1].astype(int) + 25)[near_trees].mean()
    )
    deciduous = (layout.canopy > 0) & (layout.canopy < int(Material.TREE_SPRUCE_0))
    gaps = np.abs(autumn.astype(int) - summer.astype(int)).sum(axis=2)[deciduous]
    assert gaps.mean() > 30.0
    straw = np.all(np.abs(summer.astype(int) - np.array([152, 140, 96])) < 40, axis=2) & lawn
    assert straw.mean() > 0.05, "some summer lawns are dry"


def test_a_ground_condition_without_imagery_is_a_drone_flight() -> None:
    assert GroundCondition().imagery == "drone"
    assert CONDITIONS["summer-noon-clear+2y"].ground.imagery == "drone"
    assert CONDITIONS["reference+4y"].ground.imagery == "orthophoto"


def test_a_leafy_crowns_shadow_has_sunflecks_that_move_with_the_sun() -> None:
    """Not a solid ellipse: a sixth or so of it lit through the crown's gaps, in a pattern that
    belongs to the crown (it moves with the sun, as the shadow does), not to the ground."""
    tree = Tree(0, (40.0, 40.0), 4.0, 14.0, 4.0, "oak", 0)
    lay = rasterize(LayoutSpec(width_m=80.0, height_m=80.0, gsd_m=0.1, seed=3), LayoutObjects(trees=(tree,)))
    crown = lay.surface_height_m > 0
    suns = [SunPosition(math.radians(45.0), math.radians(az)) for az in (170.0, 190.0)]
    casts = [shadow_masks(lay, sun)[0] for sun in suns]
    for cast in casts:
        inside = cv2.morphologyEx((cast > 0).astype(np.uint8), cv2.MORPH_CLOSE, np.ones((9, 9), np.uint8)) > 0
        inside &= ~crown
        share = float(((cast == 0) & inside).sum() / inside.sum())
        assert inside.sum() * lay.gsd_m**2 > 20.0 and 0.06 < share < 0.3, f"{share:.2f} of the shadow lit"
    # The second sun's shadow is the first's moved by the shadow vectors' difference at the crown's
    # mid-height: so are its flecks (a pattern fixed to the ground would not follow).
    mid_m = 0.5 * (tree.height_m + tree.crown_base_m)
    dx, dy = np.round((shadow_vector_m(suns[1]) - shadow_vector_m(suns[0])) * mid_m / lay.gsd_m).astype(int)
    shaded = [cast > 110 for cast in casts]  # (the flecks' edges are softened by the sun's disc)
    moved = np.roll(shaded[0], (int(dy), int(dx)), axis=(0, 1))
    core = cv2.morphologyEx((shaded[1] & moved).astype(np.uint8), cv2.MORPH_CLOSE, np.ones((9, 9), np.uint8))
    core = (cv2.erode(core, np.ones((15, 15), np.uint8)) > 0) & ~crown
    agree = float(np.mean(moved[core] == shaded[1][core]))
    fixed = float(np.mean(shaded[0][core] == shaded[1][core]))
    assert core.sum() > 500 and agree > 0.85 and fixed < 0.7, (agree, fixed)
