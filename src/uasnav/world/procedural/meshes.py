"""Textured 3D meshes of a procedural layout: houses, trees and cars as geometry (issue 14).

Pure functions of (layout, condition, the condition's ground mosaic); no PyBullet. The simulator
bakes the result into OBJ/MTL/PNG bodies (``uasnav.sim.ground_mesh.bake_object_tiles``).

* **Houses**: every roof part is a convex solid — four walls extruded from its footprint to the
  eaves, gable ends up to the ridge, and its gable, hip or flat roof. Parts of one building
  overlap as the layout's raster union does: the depth buffer keeps the highest surface, as the
  raster's maximum does, so valleys of L-shaped houses come out by themselves.
* **Trees**: a leafy crown is a low-poly ellipsoid (``crown="mesh"``; a spruce a cone) whose
  outline follows the layout's crown outline (the same Fourier wobble and star), or a flat
  polygon at 3/4 of the crown's depth (``crown="cap"``: a horizontal billboard, 1/5 of the
  triangles); a trunk to the crown base. Leaf-off deciduous trees (winter) are a trunk and a
  few bare limbs.
* **Cars**: boxes.

Texturing, so that the 3D scene and the flat mosaic show the same appearance model and
condition: every surface that the orthophoto sees from above (roof facets, crowns, car tops)
takes the condition's mosaic by vertical projection (its season, snow on roofs, wetness, sun,
facet shading and cast shadows are already in it); walls, trunks, limbs and car sides, which
the orthophoto never sees, get cells shaded with the renderer's own light model (ambient sky +
Lambert sun, the same exposure) for their normal. Lighting is baked into the textures, as
PyBullet's EGL renderer ignores light settings (docs/camera.md).

Batching: objects are grouped by the tile of the block their centre lies in (``tile_m``), one
mesh and one texture atlas per tile — a few dozen bodies, not thousands
(:mod:`uasnav.world.procedural.mesh_tiles`: the tile builders, atlases and light model).

Coordinates: vertices are ENU metres (x east, y north, z up), from layout metres
``(x_m east, y_m south)`` by ``east = top_left_east_m + x_m``, ``north = top_left_north_m - y_m``.
Deterministic in (layout, condition, options).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import cv2
import numpy as np
from numpy.typing import NDArray

from uasnav.errors import WorldError
from uasnav.perturbation import GroundCondition
from uasnav.world.procedural.appearance import palette
from uasnav.world.procedural.classes import DECIDUOUS, car_material
from uasnav.world.procedural.geometry import rect_corners
from uasnav.world.procedural.layout import Layout
from uasnav.world.procedural.mesh_tiles import (
    CrownStyle,
    Light,
    MeshOptions,
    SceneMeshes,
    TileBuilder,
    TileGrid,
    TileMesh,
)
from uasnav.world.procedural.objects import Building, Car, LayoutObjects, RoofPart, Tree
from uasnav.world.sun import SunPosition, sun_position

LEAF_OFF_SEASONS = frozenset({"winter-bare", "winter-snow"})

#: Wall colours of suburban siding and brick (sRGB albedo), by how common they are.
SIDING_RGB: tuple[tuple[int, int, int], ...] = (
    (222, 218, 206),  # white vinyl
    (200, 190, 166),  # beige
    (170, 172, 168),  # grey
    (214, 204, 160),  # pale yellow
    (150, 164, 176),  # blue-grey
    (150, 84, 66),  # red brick
    (122, 100, 82),  # brown
    (110, 124, 104),  # sage
)
_SIDING_WEIGHTS = np.array([0.26, 0.2, 0.14, 0.08, 0.1, 0.1, 0.07, 0.05])
SHED_RGB = (132, 110, 86)
BARK_RGB = (74, 66, 58)
WINDOW_RGB = (40, 46, 56)
DOOR_RGB = (92, 70, 56)
CAR_GLASS_RGB = (32, 36, 42)


# --- crown outlines (the layout raster's, see vegetation.rasterize_trees) -------------------------


def crown_outline_factor(tree: Tree, seed: int, bearing_rad: NDArray[np.float64]) -> NDArray[np.float64]:
    """Crown radius / ``tree.radius_m`` at layout bearings ``atan2(dy, dx)`` (x east, y south).

    Reproduces the outline the layout rasteriser draws (its per-tree Fourier wobble, and the
    star of a spruce) without the clump noise; tests/world/test_meshes.py checks it against the
    canopy raster.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7, tree.index]))
    k = np.arange(2, 7)
    amp = rng.uniform(0.0, 1.0, k.size) * (0.16 / k) * 2.0
    phase = rng.uniform(0.0, 2 * np.pi, k.size)
    bearing = np.asarray(bearing_rad, dtype=np.float64)
    wobble = (amp[:, None] * np.cos(k[:, None] * bearing[None, :] + phase[:, None])).sum(axis=0)
    if tree.species == "spruce":
        n_arms = int(rng.integers(9, 14))
        star = 0.78 + 0.22 * np.abs(np.cos(0.5 * n_arms * bearing + phase[0])) ** 0.6
        return np.asarray(star * (1.0 + 0.5 * wobble), dtype=np.float64)
    return np.asarray(1.0 + wobble, dtype=np.float64)


# --- houses ---------------------------------------------------------------------------------------


def _wall_image(
    length_m: float,
    top_m: NDArray[np.float64],
    colour: NDArray[np.float64],
    texel_m: float,
    *,
    windows: bool,
    eave_m: float,
    rng: np.random.Generator,
) -> NDArray[np.uint8]:
    """A wall's texture: lit siding with courses, windows per storey and maybe a door."""
    w = max(2, math.ceil(length_m / texel_m))
    h = max(2, math.ceil(float(top_m.max()) / texel_m))
    rows = np.arange(h)[:, None]
    # Horizontal siding courses (about 0.2 m) as a faint ripple.
    ripple = 1.0 + 0.05 * np.cos(rows * (2 * math.pi * texel_m / 0.2))
    image = np.clip(colour[None, None, :] * ripple[:, :, None] * np.ones((1, w, 1)), 0, 255).astype(np.uint8)
    if windows and length_m > 2.5:
        storeys = max(1, round(eave_m / 2.7))
        n = max(1, int(length_m // 3.2))
        for storey in range(storeys):
            z0, z1 = 0.9 + storey * 2.7, 2.1 + storey * 2.7
            if z1 > eave_m - 0.3:
                continue
            for i in range(n):
                if rng.random() < 0.2:
                    continue
                centre = (i + 0.5) * length_m / n
                x0, x1 = centre - 0.5, centre + 0.5
                c0, c1 = round(x0 / texel_m), round(x1 / texel_m)
                r0, r1 = h - round(z1 / texel_m), h - round(z0 / texel_m)
                image[max(0, r0) : max(0, r1), max(0, c0) : min(w, c1)] = WINDOW_RGB
        if rng.random() < 0.4:
            centre = float(rng.uniform(1.0, length_m - 1.0))
            c0, c1 = round((centre - 0.45) / texel_m), round((centre + 0.45) / texel_m)
            image[max(0, h - round(2.1 / texel_m)) :, max(0, c0) : min(w, c1)] = DOOR_RGB
    return np.ascontiguousarray(image)


def _solid_colour(colour: NDArray[np.float64], shape: tuple[int, int] = (4, 4)) -> NDArray[np.uint8]:
    return np.ascontiguousarray(np.broadcast_to(np.clip(colour, 0, 255).astype(np.uint8), (*shape, 3)))


def _normal_enu(dx: float, dy: float) -> NDArray[np.float64]:
    """ENU unit normal of a horizontal layout direction (x east, y south)."""
    n = np.array([dx, -dy, 0.0])
    return np.asarray(n / max(float(np.linalg.norm(n)), 1e-12), dtype=np.float64)


def _add_wall(
    tb: TileBuilder,
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    top: list[tuple[float, float]],
    colour_rgb: tuple[int, int, int],
    inside: NDArray[np.float64],
    rng: np.random.Generator,
    *,
    windows: bool,
    eave_m: float,
) -> None:
    """A vertical wall from ``a`` to ``b`` (layout metres) up to the profile ``top`` [(t in 0..1, z)]."""
    d = b - a
    length = float(np.hypot(*d))
    if length < 1e-6:
        return
    # Outward normal: away from the solid's inside point.
    n = np.array([d[1], -d[0]]) / length
    mid = 0.5 * (a + b)
    if np.dot(n, mid - inside[:2]) < 0:
        n = -n
    lit = tb.light.shade(colour_rgb, _normal_enu(float(n[0]), float(n[1])))
    ts = np.array([t for t, _ in top])
    zs = np.array([z for _, z in top])
    # Polygon: bottom a, bottom b, then the top profile from b back to a.
    bottom = np.array([[a[0], a[1], 0.0], [b[0], b[1], 0.0]])
    top_pts = np.array(
        [[a[0] + t * d[0], a[1] + t * d[1], z] for t, z in zip(ts[::-1], zs[::-1], strict=True)]
    )
    verts = np.concatenate([bottom, top_pts])
    local = np.concatenate(
        [np.array([[0.0, 0.0], [length, 0.0]]), np.stack([ts[::-1] * length, zs[::-1]], axis=1)]
    )
    k = len(verts)
    faces = np.array([[0, i, i + 1] for i in range(1, k - 1)], dtype=np.int64)
    image = _wall_image(length, zs, lit, tb.options.wall_texel_m, windows=windows, eave_m=eave_m, rng=rng)
    tb.add_cell(verts, local, faces, inside, image)


def _add_roof_part(
    tb: TileBuilder,
    part: RoofPart,
    colour_rgb: tuple[int, int, int],
    rng: np.random.Generator,
    *,
    windows: bool,
) -> None:
    c, s = math.cos(part.angle_rad), math.sin(part.angle_rad)
    u_dir, v_dir = np.array([c, s]), np.array([-s, c])
    centre = np.asarray(part.center_m, dtype=np.float64)
    a, b = part.half_length_m, part.half_width_m
    eave, ridge = part.eave_m, part.ridge_m

    def p(u: float, v: float) -> NDArray[np.float64]:
        return np.asarray(centre + u * u_dir + v * v_dir, dtype=np.float64)

    inside = np.array([centre[0], centre[1], 0.5 * eave])
    corners = [p(-a, -b), p(a, -b), p(a, b), p(-a, b)]
    kind = part.kind if ridge > eave + 1e-3 else "flat"
    # Walls: long sides (v = -b, v = +b) to the eaves; ends (u = +-a) to the eaves, or to the ridge on a gable.
    for i in range(4):
        w0, w1 = corners[i], corners[(i + 1) % 4]
        end_wall = i in (1, 3)  # u = +a and u = -a
        profile = [(0.0, eave), (1.0, eave)]
        if end_wall and kind == "gable":
            profile = [(0.0, eave), (0.5, ridge), (1.0, eave)]
        _add_wall(tb, w0, w1, profile, colour_rgb, inside, rng, windows=windows, eave_m=eave)
    # Roof.
    if kind == "flat":
        verts = np.array([[*q, eave] for q in corners])
        tb.add_ortho(verts, np.array([[0, 1, 2], [0, 2, 3]]), inside)
        return
    half_ridge = a if kind == "gable" else max(a - b, 0.0)
    r0, r1 = p(-half_ridge, 0.0), p(half_ridge, 0.0)
    e = [np.array([*q, eave]) for q in corners]
    r = [np.array([*r0, ridge]), np.array([*r1, ridge])]
    verts = np.array([*e, *r])  # 0..3 eave corners, 4 = ridge at -u, 5 = ridge at +u
    faces = [[0, 1, 5], [0, 5, 4], [2, 3, 4], [2, 4, 5]]  # the two long slopes
    if kind == "hip":
        faces += [[1, 2, 5], [3, 0, 4]]  # hip ends
    tb.add_ortho(verts, np.array(faces), inside)


def _add_building(tb: TileBuilder, building: Building, seed: int) -> None:
    rng = np.random.default_rng(
        np.random.SeedSequence([seed, 61, building.lot if building.lot >= 0 else building.index])
    )
    if building.kind == "shed":
        colour = SHED_RGB
    else:
        colour = SIDING_RGB[int(rng.choice(len(SIDING_RGB), p=_SIDING_WEIGHTS / _SIDING_WEIGHTS.sum()))]
    walls_rng = np.random.default_rng(np.random.SeedSequence([seed, 62, building.index]))
    for part in building.parts:
        _add_roof_part(tb, part, colour, walls_rng, windows=building.kind == "house" and part.eave_m > 2.8)


# --- trees ----------------------------------------------------------------------------------------


def _prism(
    tb: TileBuilder,
    base: NDArray[np.float64],
    top: NDArray[np.float64],
    radius_m: float,
    sides: int,
    colour: tuple[int, int, int],
) -> None:
    """A thin ``sides``-gon prism (trunk, limb) from ``base`` to ``top`` (layout metres, z up), solid colour."""
    axis = top - base
    length = float(np.linalg.norm(axis))
    if length < 1e-6:
        return
    axis_u = axis / length
    ref = np.array([0.0, 0.0, 1.0]) if abs(axis_u[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(axis_u, ref)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis_u, e1)
    angles = np.arange(sides) * (2 * math.pi / sides)
    ring = np.cos(angles)[:, None] * e1[None, :] + np.sin(angles)[:, None] * e2[None, :]
    verts = np.concatenate([base[None, :] + radius_m * ring, top[None, :] + radius_m * 0.7 * ring])
    inside = 0.5 * (base + top)
    faces = []
    for i in range(sides):
        j = (i + 1) % sides
        faces += [[i, j, sides + j], [i, sides + j, sides + i]]
    # One cell for the whole prism, lit for a normal half-way between its side and the sky.
    mean_normal = np.array([0.0, 0.0, 1.0]) if abs(axis_u[2]) < 0.9 else np.array([0.7, 0.0, 0.7])
    lit = tb.light.shade(colour, np.asarray(mean_normal / np.linalg.norm(mean_normal)))
    local = np.full((len(verts), 2), 2.0 * tb.options.wall_texel_m)  # the middle of the 4 x 4 cell
    tb.add_cell(verts, local, np.array(faces), inside, _solid_colour(lit))


def _add_tree(tb: TileBuilder, tree: Tree, seed: int, leaf_off: bool) -> None:
    centre = np.asarray(tree.center_m, dtype=np.float64)
    top, base = tree.height_m, tree.crown_base_m
    trunk_r = max(0.12, tree.radius_m * 0.035)
    bare = leaf_off and tree.species in DECIDUOUS
    trunk_top = base + (0.5 if not bare else 0.35) * (top - base)
    _prism(tb, np.array([*centre, 0.0]), np.array([*centre, trunk_top]), trunk_r, 3, BARK_RGB)
    if bare:
        rng = np.random.default_rng(np.random.SeedSequence([seed, 63, tree.index]))
        for angle in np.sort(rng.uniform(0, 2 * math.pi, int(rng.integers(4, 7)))):
            start_z = float(rng.uniform(base * 0.8, trunk_top))
            reach = tree.radius_m * float(rng.uniform(0.55, 0.9))
            end = np.array(
                [
                    centre[0] + reach * math.cos(angle),
                    centre[1] + reach * math.sin(angle),
                    float(rng.uniform(base + 0.5 * (top - base), top)),
                ]
            )
            _prism(tb, np.array([*centre, start_z]), end, trunk_r * 0.45, 3, BARK_RGB)
        return
    k = tb.options.crown_segments if tree.species != "spruce" else max(tb.options.crown_segments, 12)
    bearings = np.arange(k, dtype=np.float64) * (2 * math.pi / k)
    radius = tree.radius_m * crown_outline_factor(tree, seed, bearings)
    dirs = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
    mid_z = 0.5 * (top + base)
    inside = np.array([centre[0], centre[1], mid_z])
    if tb.options.crown == "cap":
        cap_z = base + 0.75 * (top - base)
        ring = np.concatenate([centre[None, :] + radius[:, None] * dirs, np.full((k, 1), cap_z)], axis=1)
        verts = np.concatenate([np.array([[centre[0], centre[1], cap_z]]), ring])
        fan = np.array([[0, 1 + i, 1 + (i + 1) % k] for i in range(k)])
        tb.add_ortho(verts, fan, np.array([centre[0], centre[1], cap_z - 1.0]))
        return
    if tree.species == "spruce":
        # A cone: apex at the top, the star-shaped rim at the crown base.
        ring = np.concatenate([centre[None, :] + radius[:, None] * dirs, np.full((k, 1), base)], axis=1)
        verts = np.concatenate([np.array([[centre[0], centre[1], top], [centre[0], centre[1], base]]), ring])
        cone: list[list[int]] = []
        for i in range(k):
            j = (i + 1) % k
            cone += [[0, 2 + i, 2 + j], [1, 2 + j, 2 + i]]
        tb.add_ortho(verts, np.array(cone), np.array([centre[0], centre[1], base + 0.25 * (top - base)]))
        return
    # Ellipsoid: horizontal radius(bearing), vertical semi-axis (top - base) / 2 (the shadow model's).
    # Three rings: ~6 k triangles per crown of k segments (48 at 8), enough at 0.15 m/px; the
    # per-frame cost of EGL on a CPU grows with triangles (~0.1 us each, measured).
    polar = np.radians([0.0, 42.0, 84.0, 128.0, 180.0])
    semi_z = 0.5 * (top - base)
    verts_list = []
    for theta in polar:
        z = mid_z + semi_z * math.cos(theta)
        if math.sin(theta) < 1e-9:
            verts_list.append(np.array([[centre[0], centre[1], z]]))
        else:
            ring = centre[None, :] + (radius * math.sin(theta))[:, None] * dirs
            verts_list.append(np.concatenate([ring, np.full((k, 1), z)], axis=1))
    verts = np.concatenate(verts_list)
    faces: list[list[int]] = []
    rings = [1 + i * k for i in range(len(polar) - 2)]  # first vertex of each ring
    bottom = 1 + (len(polar) - 2) * k
    for i in range(k):
        faces.append([0, rings[0] + i, rings[0] + (i + 1) % k])
        faces.append([bottom, rings[-1] + (i + 1) % k, rings[-1] + i])
    for r0, r1 in itertools.pairwise(rings):
        for i in range(k):
            j = (i + 1) % k
            faces += [[r0 + i, r1 + i, r1 + j], [r0 + i, r1 + j, r0 + j]]
    tb.add_ortho(verts, np.array(faces), inside)


# --- cars -----------------------------------------------------------------------------------------


def _add_car(tb: TileBuilder, car: Car) -> None:
    corners = rect_corners(car.center_m, car.length_m / 2, car.width_m / 2, car.angle_rad)
    h = car.height_m * 0.9  # the body's mean height: the raster's cabin is higher, its bonnet lower
    inside = np.array([car.center_m[0], car.center_m[1], 0.5 * h])
    tb.add_ortho(np.array([[*q, h] for q in corners]), np.array([[0, 1, 2], [0, 2, 3]]), inside)
    paint_rgb = palette(tb.season)[car_material(car.paint)]
    paint = (int(paint_rgb[0]), int(paint_rgb[1]), int(paint_rgb[2]))
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        d = b - a
        length = float(np.hypot(*d))
        n = np.array([d[1], -d[0]]) / max(length, 1e-9)
        if np.dot(n, 0.5 * (a + b) - inside[:2]) < 0:
            n = -n
        lit = tb.light.shade(paint, _normal_enu(float(n[0]), float(n[1])))
        glass = tb.light.shade(CAR_GLASS_RGB, _normal_enu(float(n[0]), float(n[1])))
        texel = tb.options.wall_texel_m
        rows = max(3, math.ceil(h / texel))
        image = np.empty((rows, max(2, math.ceil(length / texel)), 3), dtype=np.uint8)
        image[:] = lit.astype(np.uint8)
        image[: max(1, rows // 3)] = glass.astype(np.uint8)  # windows in the upper third
        verts = np.array([[a[0], a[1], 0.0], [b[0], b[1], 0.0], [b[0], b[1], h], [a[0], a[1], h]])
        local = np.array([[0.0, 0.0], [length, 0.0], [length, h], [0.0, h]])
        tb.add_cell(verts, local, np.array([[0, 1, 2], [0, 2, 3]]), inside, image)


# --- the whole layout -----------------------------------------------------------------------------


def build_meshes(
    layout: Layout,
    ground: GroundCondition,
    mosaic_rgb: NDArray[np.uint8],
    *,
    latitude_deg: float,
    longitude_deg: float,
    top_left_enu_m: tuple[float, float],
    options: MeshOptions | None = None,
) -> SceneMeshes:
    """Meshes of what a flight under ``ground`` sees of ``layout`` (:func:`flight_layout`: the
    change, or the epoch), textured for ``ground`` from ``mosaic_rgb``.

    ``mosaic_rgb`` is the flight layout's ground mosaic (uint8 [H, W, 3], the layout raster's
    size and grid): ``render_ground(layout, ground, ...)`` or the world's mosaic, except for an
    epoch, whose world mosaic is another year's orthophoto (leaned and misregistered): there it
    is ``render_layout(*flight_layout(...), ...)``, as ``scene3d.build_scene_3d`` renders it.
    """
    options = options if options is not None else MeshOptions()
    if mosaic_rgb.shape[:2] != layout.shape:
        raise WorldError(
            f"mosaic is {mosaic_rgb.shape[:2]} px but the layout is {layout.shape}: pass the mosaic of this layout"
        )
    lay, ground = flight_layout(layout, ground, latitude_deg=latitude_deg)
    sun = sun_position(ground.sun, latitude_deg=latitude_deg, longitude_deg=longitude_deg)
    light = Light.of(sun, ground)
    leaf_off = ground.season in LEAF_OFF_SEASONS
    seed = lay.spec.seed
    width_m, height_m = lay.spec.width_m, lay.spec.height_m
    tiles = TileGrid(options, light, lay.gsd_m, ground.season, (width_m, height_m))
    # Objects whose centre is off the mosaic are not drawn (the flat scene does not show them either).
    objects = _on_area(lay.objects, width_m, height_m)
    for building in objects.buildings:
        _add_building(tiles.at(building.parts[0].center_m), building, seed)
    for tree in objects.trees:
        _add_tree(tiles.at(tree.center_m), tree, seed, leaf_off)
    if options.cars:
        for car in objects.cars:
            _add_car(tiles.at(car.center_m), car)
    counts = {
        "buildings": len(objects.buildings),
        "roof_parts": sum(len(b.parts) for b in objects.buildings),
        "trees": len(objects.trees),
        "cars": len(objects.cars) if options.cars else 0,
    }
    return SceneMeshes(tiles.finish(mosaic_rgb, top_left_enu_m), counts)


def flight_layout(
    layout: Layout, ground: GroundCondition, *, latitude_deg: float
) -> tuple[Layout, GroundCondition]:
    """The layout a flight under ``ground`` flies over (cached on ``layout``), and the ground to
    render and light it with (:func:`~uasnav.world.procedural.render.render_layout`).

    ``ground.epoch_years > 0``: the epoch (:func:`~uasnav.world.procedural.epochs.epoch_scene`):
    the layout years later, and the condition at the epoch acquisition's sun with no change or
    epoch left; the acquisition's lean, misregistration and camera response are an
    orthophoto's, not the drone camera's, and stay out of the 3D scene. Otherwise
    ``layout.changed(ground.change)`` and ``ground`` itself.
    """
    if ground.epoch_years > 0:
        from uasnav.world.procedural.epochs import epoch_scene

        scene = epoch_scene(layout, ground, latitude_deg=latitude_deg)
        return scene.layout, scene.ground
    return layout.changed(ground.change), ground


def _on_area(objects: LayoutObjects, width_m: float, height_m: float) -> LayoutObjects:
    def inside(point: tuple[float, float]) -> bool:
        return 0.0 <= point[0] < width_m and 0.0 <= point[1] < height_m

    return dataclasses.replace(
        objects,
        buildings=tuple(b for b in objects.buildings if inside(b.parts[0].center_m)),
        trees=tuple(t for t in objects.trees if inside(t.center_m)),
        cars=tuple(c for c in objects.cars if inside(c.center_m)),
    )


def build_footprint_meshes(
    solids: list[tuple[NDArray[np.float64], NDArray[np.int64], float]],
    image_rgb: NDArray[np.uint8],
    gsd_m: float,
    top_left_enu_m: tuple[float, float],
    sun: SunPosition,
    ground: GroundCondition,
    options: MeshOptions | None = None,
) -> SceneMeshes:
    """Flat-roofed extrusions ``(ring [N, 2] in image metres (x east, y south), roof triangles [M, 3], height_m)``.

    Walls are lit with ``sun`` and ``ground``'s light; roofs take ``image_rgb`` (GSD ``gsd_m``)
    seen from above. For imagery worlds with building footprints (``uasnav.world.buildings``).
    """
    options = options if options is not None else MeshOptions()
    light = Light.of(sun, ground)
    size_m = (image_rgb.shape[1] * gsd_m, image_rgb.shape[0] * gsd_m)
    tiles = TileGrid(options, light, gsd_m, ground.season, size_m)
    rng = np.random.default_rng(np.random.SeedSequence([0, 64]))
    for index, (ring, roof_faces, height) in enumerate(solids):
        tb = tiles.at((float(ring[:, 0].mean()), float(ring[:, 1].mean())))
        colour = SIDING_RGB[index % len(SIDING_RGB)]
        contour = ring.astype(np.float32).reshape(-1, 1, 2)
        for i in range(len(ring)):
            a, b = ring[i], ring[(i + 1) % len(ring)]
            d = b - a
            length = float(np.hypot(*d))
            if length < 1e-6:
                continue
            n = np.array([d[1], -d[0]]) / length
            mid = 0.5 * (a + b)
            probe = (float(mid[0] + 0.01 * n[0]), float(mid[1] + 0.01 * n[1]))
            if cv2.pointPolygonTest(contour, probe, False) > 0:
                n = -n
            inside = np.array([mid[0] - 0.05 * n[0], mid[1] - 0.05 * n[1], 0.5 * height])
            _add_wall(
                tb, a, b, [(0.0, height), (1.0, height)], colour, inside, rng, windows=True, eave_m=height
            )
        roof = np.concatenate([ring, np.full((len(ring), 1), height)], axis=1)
        centre = np.array([ring[:, 0].mean(), ring[:, 1].mean(), height - 1.0])
        tb.add_ortho(roof, roof_faces, centre)
    counts = {"buildings": len(solids), "roof_parts": len(solids), "trees": 0, "cars": 0}
    return SceneMeshes(tiles.finish(image_rgb, top_left_enu_m), counts)


__all__ = [
    "BARK_RGB",
    "LEAF_OFF_SEASONS",
    "SIDING_RGB",
    "CrownStyle",
    "MeshOptions",
    "SceneMeshes",
    "TileMesh",
    "build_footprint_meshes",
    "build_meshes",
    "crown_outline_factor",
    "flight_layout",
]
