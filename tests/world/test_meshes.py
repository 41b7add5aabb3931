"""3D meshes of the procedural layout: deterministic, faithful to the layout, and the ground under them."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from uasnav.errors import WorldError
from uasnav.perturbation import CONDITIONS
from uasnav.world.procedural import LayoutSpec, generate_layout, render_ground
from uasnav.world.procedural.classes import DECIDUOUS
from uasnav.world.procedural.meshes import MeshOptions, build_meshes, crown_outline_factor, flight_layout
from uasnav.world.procedural.scene3d import build_scene_3d, covered_mask, ground_under_objects, scene_mosaic

SITE = {"latitude_deg": 40.0, "longitude_deg": -83.02}
TOP_LEFT = (-60.0, 45.0)


@pytest.fixture(scope="module")
def layout():  # type: ignore[no-untyped-def]
    return generate_layout(LayoutSpec(width_m=120.0, height_m=90.0, seed=5))


@pytest.fixture(scope="module")
def summer(layout):  # type: ignore[no-untyped-def]
    ground = CONDITIONS["summer-noon-clear"].ground
    return ground, render_ground(layout, ground, **SITE)


def test_meshes_are_deterministic_per_seed(layout, summer) -> None:  # type: ignore[no-untyped-def]
    ground, mosaic = summer
    a = build_meshes(layout, ground, mosaic, top_left_enu_m=TOP_LEFT, **SITE)
    b = build_meshes(generate_layout(layout.spec), ground, mosaic.copy(), top_left_enu_m=TOP_LEFT, **SITE)
    assert a.triangle_count > 1000 and len(a.tiles) == len(b.tiles)
    for ta, tb in zip(a.tiles, b.tiles, strict=True):
        assert ta.name == tb.name
        for name in ("vertices_enu_m", "uv", "faces", "atlas_rgb"):
            assert np.array_equal(getattr(ta, name), getattr(tb, name)), name
    other = generate_layout(layout.spec.replaced(seed=6))
    c = build_meshes(other, ground, render_ground(other, ground, **SITE), top_left_enu_m=TOP_LEFT, **SITE)
    assert c.triangle_count != a.triangle_count or not np.array_equal(
        c.tiles[0].vertices_enu_m, a.tiles[0].vertices_enu_m
    )


def test_meshes_cover_every_object_and_stay_in_the_layout(layout, summer) -> None:  # type: ignore[no-untyped-def]
    ground, mosaic = summer
    meshes = build_meshes(layout, ground, mosaic, top_left_enu_m=TOP_LEFT, **SITE)
    objects = layout.changed(ground.change).objects  # the flight epoch: cars moved, houses changed

    def on_area(p: tuple[float, float]) -> bool:
        return 0 <= p[0] < layout.spec.width_m and 0 <= p[1] < layout.spec.height_m

    assert meshes.counts["buildings"] == sum(on_area(b.parts[0].center_m) for b in objects.buildings) > 5
    assert meshes.counts["trees"] == sum(on_area(t.center_m) for t in objects.trees) > 20
    vertices = np.concatenate([t.vertices_enu_m for t in meshes.tiles])
    tallest = max(t.height_m for t in objects.trees if on_area(t.center_m))
    assert vertices[:, 2].min() == pytest.approx(0.0) and vertices[:, 2].max() == pytest.approx(
        tallest, abs=1e-6
    )
    # Roof ridges at the layout's ridge heights.
    ridges = {round(p.ridge_m, 3) for b in objects.buildings if on_area(b.parts[0].center_m) for p in b.parts}
    z = set(np.round(vertices[:, 2], 3))
    assert ridges <= z
    for tile in meshes.tiles:
        assert tile.atlas_rgb.shape[1] % 4 == 0 and tile.faces.max() < len(tile.vertices_enu_m)
        assert (tile.uv >= 0).all() and (tile.uv <= 1).all()


def test_faces_point_outwards(layout, summer) -> None:  # type: ignore[no-untyped-def]
    """Roof facets face up, and a crown's faces face away from its centre (counter-clockwise from outside)."""
    ground, mosaic = summer
    meshes = build_meshes(layout, ground, mosaic, top_left_enu_m=TOP_LEFT, **SITE)
    tile = meshes.tiles[0]
    v, f = tile.vertices_enu_m, tile.faces
    normal = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    high = v[f].min(axis=1)[:, 2] > 2.0  # faces entirely above 2 m: roofs and crown tops
    horizontal = np.abs(normal[:, 2]) > 0.9 * np.linalg.norm(normal, axis=1)
    flat_high = high & horizontal
    assert flat_high.any()
    # A horizontal face high up is a flat roof, a car top or a crown cap, all seen from above.
    assert (normal[flat_high, 2] > 0).mean() > 0.5


def test_crown_outlines_follow_the_canopy_raster(layout) -> None:  # type: ignore[no-untyped-def]
    """The mesh's crown outline is the rasteriser's (its clump noise and a pixel aside)."""
    g = layout.gsd_m
    trees = layout.objects.trees
    checked = 0
    width, height = layout.spec.width_m, layout.spec.height_m
    for tree in trees:
        x, y, reach = tree.center_m[0], tree.center_m[1], 2.0 * tree.radius_m
        if not (reach < x < width - reach and reach < y < height - reach):
            continue
        # An isolated tree: no other crown within both radii + 2 m.
        if any(
            o.index != tree.index
            and math.hypot(o.center_m[0] - tree.center_m[0], o.center_m[1] - tree.center_m[1])
            < o.radius_m * 1.4 + tree.radius_m * 1.4 + 2.0
            for o in trees
        ):
            continue
        bearings = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        expected = tree.radius_m * crown_outline_factor(tree, layout.spec.seed, bearings)
        crown = layout.canopy_height_cm > 0
        errors = []
        for bearing, radius in zip(bearings, expected, strict=True):
            steps = np.arange(0.0, tree.radius_m * 2.0, g / 2)
            x = tree.center_m[0] + steps * math.cos(bearing)
            y = tree.center_m[1] + steps * math.sin(bearing)
            cols = np.clip((x / g).astype(int), 0, crown.shape[1] - 1)
            rows = np.clip((y / g).astype(int), 0, crown.shape[0] - 1)
            inside = crown[rows, cols]
            edge = steps[np.argmin(inside)] if not inside.all() else steps[-1]
            # The raster adds 5 % of a clump noise of unit std (up to ~3 std) to the radius.
            assert edge == pytest.approx(radius, abs=0.16 * radius + 2 * g), (tree.index, bearing)
            errors.append(abs(edge - radius) / radius)
        assert np.mean(errors) < 0.06, tree.index
        checked += 1
        if checked >= 4:
            break
    assert checked >= 2


def test_ground_under_objects_keeps_the_mosaic_away_from_them(layout, summer) -> None:  # type: ignore[no-untyped-def]
    ground, mosaic = summer
    under = ground_under_objects(layout, ground, mosaic, **SITE)
    flight = layout.changed(ground.change)
    covered = covered_mask(flight) > 0
    assert np.array_equal(under[~covered], mosaic[~covered])
    # Under roofs and crowns something else is drawn: not the crown's green nor the roof.
    assert np.abs(under[covered].astype(int) - mosaic[covered]).mean() > 10
    # No canopy colours remain under crowns: the ground there matches the render of the bare lawn.
    crown = (flight.canopy > 0) & ~(cv2.dilate((flight.material >= 32).astype(np.uint8), np.ones((3, 3))) > 0)
    assert under[crown].mean(axis=0)[1] > mosaic[crown].mean(axis=0)[1] + 10  # lawn is brighter than foliage


def test_flight_conditions_use_the_changed_epoch_and_leaf_state(layout) -> None:  # type: ignore[no-untyped-def]
    condition = CONDITIONS["winter-snow-noon-clear"]
    mosaic = render_ground(layout, condition.ground, **SITE)
    scene = build_scene_3d(layout, condition.ground, mosaic, top_left_enu_m=TOP_LEFT, **SITE)
    changed = layout.changed(condition.ground.change)
    cars = [c for c in changed.objects.cars if 0 <= c.center_m[0] < 120 and 0 <= c.center_m[1] < 90]
    assert scene.meshes.counts["cars"] == len(cars) > 0
    summer_scene = build_scene_3d(
        layout,
        CONDITIONS["summer-noon-clear"].ground,
        render_ground(layout, CONDITIONS["summer-noon-clear"].ground, **SITE),
        top_left_enu_m=TOP_LEFT,
        **SITE,
    )
    # Leaf-off: bare deciduous trees are trunks and limbs, far fewer triangles than crowns.
    assert scene.meshes.triangle_count < 0.8 * summer_scene.meshes.triangle_count
    # A bare crown is see-through: the ground texture under it keeps the mosaic's twig lace
    # (rendered again from the tree), so the snow under it is not a blank disc.
    roofs = cv2.dilate((changed.material >= 32).astype(np.uint8), np.ones((9, 9))) > 0
    g = layout.gsd_m
    checked = 0
    for tree in changed.objects.trees:
        if tree.species not in DECIDUOUS or not (10 < tree.center_m[0] < 110 and 10 < tree.center_m[1] < 80):
            continue
        col, row = int(tree.center_m[0] / g), int(tree.center_m[1] / g)
        r = max(1, int(0.6 * tree.radius_m / g))
        window = (slice(row - r, row + r), slice(col - r, col + r))
        if roofs[window].any():
            continue  # a roof beside it is replaced by the ground under it
        difference = np.abs(scene.ground_rgb[window].astype(int) - mosaic[window]).mean()
        assert difference < 2.0 and mosaic[window].astype(float).std() > 8.0, (tree.index, difference)
        checked += 1
    assert checked >= 3


def test_an_epoch_is_what_the_3d_scene_shows(layout) -> None:  # type: ignore[no-untyped-def]
    """``<cond>+4y`` in 3D: a house built and a shed torn down in those years are (not) meshes,
    the ground under them is the epoch's, and the objects are those the epoch's mosaic draws."""
    ground = CONDITIONS["summer-noon-clear+4y"].ground
    epoch, plain = flight_layout(layout, ground, latitude_deg=SITE["latitude_deg"])
    today = layout.changed(ground.change)  # the flight without the years

    def on_area(p: tuple[float, float]) -> bool:
        return 0 <= p[0] < layout.spec.width_m and 0 <= p[1] < layout.spec.height_m

    def parts(lay):  # type: ignore[no-untyped-def]
        return {
            (p.center_m, p.ridge_m): p for b in lay.objects.buildings for p in b.parts if on_area(p.center_m)
        }

    built = [p for key, p in parts(epoch).items() if key not in parts(today)]
    gone = [p for key, p in parts(today).items() if key not in parts(epoch)]
    assert built and gone, "seed 5 at 4 years builds a house and removes a shed"
    scene = build_scene_3d(
        layout, ground, render_ground(layout, ground, **SITE), top_left_enu_m=TOP_LEFT, **SITE
    )
    vertices = np.concatenate([t.vertices_enu_m for t in scene.meshes.tiles])
    x_m, y_m = vertices[:, 0] - TOP_LEFT[0], TOP_LEFT[1] - vertices[:, 1]

    def roof_vertices(part) -> int:  # type: ignore[no-untyped-def]
        near = (
            np.hypot(x_m - part.center_m[0], y_m - part.center_m[1]) < part.half_length_m + part.half_width_m
        )
        return int((near & (np.abs(vertices[:, 2] - part.ridge_m) < 1e-4)).sum())

    assert all(roof_vertices(p) > 0 for p in built) and all(roof_vertices(p) == 0 for p in gone)
    counts = scene.meshes.counts
    assert counts["buildings"] == sum(on_area(b.parts[0].center_m) for b in epoch.objects.buildings)
    assert counts["trees"] == sum(on_area(t.center_m) for t in epoch.objects.trees)
    assert counts["cars"] == sum(on_area(c.center_m) for c in epoch.objects.cars)
    # The ground: the epoch rendered without another year's acquisition, roofs and crowns of the
    # epoch taken off (the new house's roof is under it, the removed shed's site is ground).
    mosaic = scene_mosaic(layout, ground, render_ground(layout, ground, **SITE), **SITE)
    assert np.array_equal(mosaic, render_ground(epoch, plain, **SITE))
    covered = covered_mask(epoch) > 0
    assert np.array_equal(scene.ground_rgb[~covered], mosaic[~covered])

    def pixel(part) -> tuple[int, int]:  # type: ignore[no-untyped-def]
        return int(part.center_m[1] / layout.gsd_m), int(part.center_m[0] / layout.gsd_m)

    assert all(covered[pixel(p)] and not covered_mask(today)[pixel(p)] for p in built)


def test_crown_caps_are_cheaper(layout, summer) -> None:  # type: ignore[no-untyped-def]
    ground, mosaic = summer
    mesh = build_meshes(layout, ground, mosaic, top_left_enu_m=TOP_LEFT, **SITE)
    cap = build_meshes(
        layout, ground, mosaic, top_left_enu_m=TOP_LEFT, options=MeshOptions(crown="cap"), **SITE
    )
    assert cap.triangle_count < 0.6 * mesh.triangle_count


def test_bad_options_and_mosaics_are_refused(layout, summer) -> None:  # type: ignore[no-untyped-def]
    ground, mosaic = summer
    with pytest.raises(WorldError, match="crown"):
        MeshOptions(crown="billboard")  # type: ignore[arg-type]
    with pytest.raises(WorldError, match="mosaic of this layout"):
        build_meshes(layout, ground, mosaic[:-1], top_left_enu_m=TOP_LEFT, **SITE)
