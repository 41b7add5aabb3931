"""Cast shadows by extruding object volumes along the sun's shadow vector (polygon fills).

A point at height ``z`` casts its shadow ``z / tan(elevation)`` metres away from the sun
azimuth. Every caster is convex (a roof part is the hull of its footprint, its eave rectangle
and its ridge segment; a car or fence segment is a box; a crown is an ellipsoid, a spruce a
cone), so its shadow on flat ground is the convex hull of the projected vertices; crowns use
the exact ellipse of an ellipsoid's projection. No ray marching.

Two masks: shadows on the ground, and shadows on elevated receivers (roofs, crowns, which sit
about :data:`RECEIVER_HEIGHT_M` up): a caster shades those only with its part above that height,
and never its own footprint (its own facets are shaded by their normal, not cast shadow).
"""

from __future__ import annotations

import functools
import itertools
import math

import cv2
import numpy as np

from uasnav.world.procedural.classes import DECIDUOUS
from uasnav.world.procedural.clutter import outline_m
from uasnav.world.procedural.geometry import SHIFT, rect_corners, to_px_fixed
from uasnav.world.procedural.layout import Layout
from uasnav.world.procedural.objects import Building, Clutter, Tree
from uasnav.world.procedural.surfaces import visible_canopy
from uasnav.world.sun import SunPosition

RECEIVER_HEIGHT_M = 4.0
_RING20 = np.stack([np.cos(np.linspace(0, 2 * np.pi, 20)), np.sin(np.linspace(0, 2 * np.pi, 20))], 1)
_RING12 = np.stack([np.cos(np.linspace(0, 2 * np.pi, 12)), np.sin(np.linspace(0, 2 * np.pi, 12))], 1)
_FULL = 255
_CANOPY = 225  # a leafy crown lets a little light through
_BARE = 70  # leaf-off branches (a lace: about half the pixels of the crown's shadow)
_GAP_CLUMP_M = 0.4  # leaf clumps (and the gaps between them) of a crown
_LEAFY_GAP_LEVEL = -44  # ~15 % of a leafy crown's shadow is sunflecks (gap level of a N(0, 42) field)
# A layout cache flag: keep both leaf states' render caches (set by ``render.warm_caches``).
KEEP_LEAF_STATES = "keep-leaf-states"


def shadow_vector_m(sun: SunPosition) -> np.ndarray:
    """Ground shift (x east, y south) per metre of height: away from the sun, 1/tan(el) long."""
    cot = 1.0 / math.tan(sun.elevation_rad)
    return np.array([-math.sin(sun.azimuth_rad) * cot, math.cos(sun.azimuth_rad) * cot])


def shadow_mask(
    layout: Layout,
    sun: SunPosition,
    *,
    leaf_off: bool = False,
    soften: bool = True,
    partial_leaves: float = 0.0,
) -> np.ndarray:
    """float32 [H, W] cast-shadow strength on the visible surface (0 lit .. 1 fully shaded).

    ``leaf_off``: deciduous crowns are bare (winter), so they cast only thin shadows and the
    ground below them is what is seen. ``partial_leaves``: the share of a deciduous crown that
    has lost its leaves (autumn): its shadow lets that much more light through, in flecks.
    """
    out = shadow_mask_u8(layout, sun, leaf_off=leaf_off, soften=soften, partial_leaves=partial_leaves)
    out = out.astype(np.float32)
    out *= 1.0 / 255.0
    return out


def shadow_mask_u8(
    layout: Layout,
    sun: SunPosition,
    *,
    leaf_off: bool = False,
    soften: bool = True,
    partial_leaves: float = 0.0,
) -> np.ndarray:
    """uint8 [H, W] cast-shadow strength (0 lit .. 255 fully shaded); see :func:`shadow_mask`."""
    ground, elevated = shadow_masks(layout, sun, leaf_off=leaf_off, partial_leaves=partial_leaves)
    cv2.copyTo(elevated, elevated_receivers(layout, leaf_off, partial_leaves=partial_leaves), ground)
    if soften:
        # The sun's 0.5 deg disc blurs edges by ~1 cm per metre of height: about a pixel.
        ground = cv2.GaussianBlur(ground, (0, 0), 0.8)
    return ground


def elevated_receivers(layout: Layout, leaf_off: bool, *, partial_leaves: float = 0.0) -> np.ndarray:
    """uint8 [H, W] 1 where the visible surface is a roof or crown (cached per leaf state)."""
    state = "off" if leaf_off else ("partial" if partial_leaves > 0.0 else "on")
    key = f"receivers:{state}:{partial_leaves}"
    if key not in layout._cache:
        if not layout._cache.get(KEEP_LEAF_STATES):
            for other in [k for k in layout._cache if k.startswith("receivers:") and k != key]:
                del layout._cache[other]
        high = layout.surface_height_cm > 200
        high |= visible_canopy(layout, state, partial_leaves)  # type: ignore[arg-type]
        layout._cache[key] = high.astype(np.uint8)
    return layout._cache[key]  # type: ignore[no-any-return]


def shadow_masks(
    layout: Layout, sun: SunPosition, *, leaf_off: bool = False, partial_leaves: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(ground, elevated) uint8 [H, W] shadow masks (0..255)."""
    shape = layout.shape
    g = layout.gsd_m
    d = shadow_vector_m(sun)
    ground = np.zeros(shape, dtype=np.uint8)
    elevated = np.zeros(shape, dtype=np.uint8)
    objects = layout.objects
    thinning = [t for t in objects.trees if partial_leaves > 0.0 and not leaf_off and t.species in DECIDUOUS]
    thin = {t.index for t in thinning}
    leafy = [t for t in objects.trees if not (leaf_off and t.species in DECIDUOUS) and t.index not in thin]
    gaps = _crown_gaps(layout, d) if leafy or thinning else None
    if leafy:
        # A leafy crown's shadow is not a solid ellipse either: sunflecks where its clumps part.
        # (Drawn first, straight into the masks: the lighter crowns below combine by maximum,
        # the opaque casters after them are drawn over.)
        for tree in leafy:
            _tree_shadow(ground, elevated, tree, d, g, _CANOPY)
        assert gaps is not None
        holes = gaps < _LEAFY_GAP_LEVEL
        ground[holes] = 0
        elevated[holes] = 0
        del holes
    # Low-opacity casters next, so opaque ones drawn later win where they overlap.
    bare_trees = [t for t in objects.trees if leaf_off and t.species in DECIDUOUS]
    if bare_trees:
        # Leaf-off crowns cast a lace of branch shadows, not a solid ellipse.
        lace_g = np.zeros(shape, dtype=np.uint8)
        lace_e = np.zeros(shape, dtype=np.uint8)
        for tree in bare_trees:
            _tree_shadow(lace_g, lace_e, tree, d, g, _BARE)
        holes = layout.ground_detail < 8
        lace_g[holes] = 0
        lace_e[holes] = 0
        np.maximum(ground, lace_g, out=ground)
        np.maximum(elevated, lace_e, out=elevated)
        del lace_g, lace_e, holes
    if thinning:
        # Autumn crowns: lighter shadows, flecked with sun where the leaves have gone.
        value = round(_CANOPY * (1.0 - 0.5 * partial_leaves))
        fleck_g = np.zeros(shape, dtype=np.uint8)
        fleck_e = np.zeros(shape, dtype=np.uint8)
        for tree in thinning:
            _tree_shadow(fleck_g, fleck_e, tree, d, g, value)
        assert gaps is not None
        holes = gaps < int(80 * (1.0 - partial_leaves) - 80)
        fleck_g[holes] = 0
        fleck_e[holes] = 0
        np.maximum(ground, fleck_g, out=ground)
        np.maximum(elevated, fleck_e, out=elevated)
        del fleck_g, fleck_e, holes
    for fence in objects.fences:
        _polyline_shadow(ground, fence.points_m, fence.width_m, fence.height_m, d, g, 210)
    for hedge in objects.hedges:
        _polyline_shadow(ground, hedge.points_m, hedge.width_m, hedge.height_m, d, g, 230)
    for car in objects.cars:
        corners = rect_corners(car.center_m, car.length_m / 2, car.width_m / 2, car.angle_rad)
        _fill_hull(ground, np.concatenate([corners, corners + d * car.height_m * 0.8]), g, _FULL)
    for item in objects.clutter:
        _clutter_shadow(ground, item, d, g)
    for building in objects.buildings:
        footprints = footprints_of(building)
        for part, footprint in zip(building.parts, footprints, strict=True):
            c, s = math.cos(part.angle_rad), math.sin(part.angle_rad)
            ridge_half = part.half_length_m - (part.half_width_m if part.kind == "hip" else 0.0)
            ridge_half = max(ridge_half, 0.0)
            ridge = np.array([part.center_m, part.center_m]) + np.array([[-c, -s], [c, s]]) * ridge_half
            for target, z0 in ((ground, 0.0), (elevated, RECEIVER_HEIGHT_M)):
                eave = max(part.eave_m - z0, 0.0)
                top = part.ridge_m - z0
                if top <= 0.0:
                    continue
                pts = np.concatenate([footprint, footprint + d * eave, ridge + d * top])
                if target is ground:
                    _fill_hull(ground, pts, g, _FULL)
                else:
                    _fill_hull_excluding(elevated, pts, footprints, g, _FULL)
    return ground, elevated


def _crown_gaps(layout: Layout, d: np.ndarray) -> np.ndarray:
    """int8 [H, W] where a crown's gaps fall on the ground under this sun (std ~42, as the detail).

    Clumps of leaves a few decimetres across, one field per world (every layout of a spec, the
    map's and each flight's, shares it), shifted along the shadow vector by a typical crown's
    mid-height: the flecks in a crown's shadow move with the sun (the map's and a flight's
    differ) instead of staying on the ground texture.
    """
    rows, cols = layout.shape
    field = _clump_field(layout.spec.seed, rows, cols, layout.gsd_m)
    trees = layout.objects.trees
    mid_m = float(np.median([0.5 * (t.height_m + t.crown_base_m) for t in trees])) if trees else 0.0
    shift = np.round(d * mid_m / layout.gsd_m).astype(int)
    return np.roll(field, (int(shift[1]), int(shift[0])), axis=(0, 1))


@functools.lru_cache(maxsize=1)
def _clump_field(seed: int, rows: int, cols: int, gsd_m: float) -> np.ndarray:
    """int8 [rows, cols] N(0, 42) noise with features of :data:`_GAP_CLUMP_M` (read-only, cached)."""
    small = (max(2, round(rows * gsd_m / _GAP_CLUMP_M)), max(2, round(cols * gsd_m / _GAP_CLUMP_M)))
    rng = np.random.default_rng([seed, 0x6A95])
    field = np.asarray(
        cv2.resize(
            rng.standard_normal(small).astype(np.float32), (cols, rows), interpolation=cv2.INTER_CUBIC
        ),
        dtype=np.float32,
    )
    field *= np.float32(42.0 / max(float(field.std()), 1e-6))
    out = np.clip(field, -127, 127).astype(np.int8)
    out.setflags(write=False)
    return out


#: Shadow strength of clutter on legs (their top alone casts it) and of solid clutter.
_ON_LEGS = {"trampoline": 205, "umbrella": 235, "table": 215, "lounger": 200}


def _clutter_shadow(ground: np.ndarray, item: Clutter, d: np.ndarray, g: float) -> None:
    """An item's shadow: its top shifted along the sun's shadow vector (on legs), or the swept box."""
    if item.kind == "tarp" or item.height_m <= 0.0:
        return
    outline = outline_m(item)
    top = outline + d * item.height_m
    if item.kind in _ON_LEGS:
        _fill_hull(ground, top, g, _ON_LEGS[item.kind])
    else:
        _fill_hull(ground, np.concatenate([outline, top]), g, _FULL)


def footprints_of(building: Building) -> list[np.ndarray]:
    return [rect_corners(p.center_m, p.half_length_m, p.half_width_m, p.angle_rad) for p in building.parts]


def _tree_shadow(
    ground: np.ndarray, elevated: np.ndarray, t: Tree, d: np.ndarray, g: float, value: int
) -> None:
    cx, cy = t.center_m
    radius = t.radius_m
    top, base = t.height_m, t.crown_base_m
    centre = np.array([cx, cy])
    # Trunk: a thin box from the foot to the crown base.
    trunk = np.array([centre, centre + d * base])
    _polyline_shadow_pts(ground, trunk, max(0.25, radius * 0.07), g, 230)
    length = float(np.hypot(*d))
    angle_deg = math.degrees(math.atan2(d[1], d[0])) if length > 0 else 0.0
    for target, z0 in ((ground, 0.0), (elevated, RECEIVER_HEIGHT_M)):
        lo, hi = max(base - z0, 0.0), top - z0
        if hi <= 0.0:
            continue
        if t.species == "spruce":
            ring = centre + radius * _RING20
            pts = np.concatenate([ring + d * lo, [centre + d * hi]])
            if target is ground:
                _fill_hull(target, pts, g, value)
            else:
                _fill_hull_excluding(target, pts, [ring], g, value)
            continue
        # Ellipsoid crown (horizontal radius R, vertical semi-axis c) -> ellipse on the ground.
        c = 0.5 * (hi - lo)
        mid = centre + d * (0.5 * (hi + lo))
        semi_major = math.sqrt(radius**2 + (c * length) ** 2)
        if target is ground:
            _fill_ellipse(target, mid, semi_major, radius, angle_deg, g, value)
        else:
            scratch_pts = np.array([mid, centre])
            bbox = _roi(target.shape, np.concatenate([scratch_pts, [centre]]), semi_major + radius, g)
            if bbox is None:
                continue
            r0, r1, c0, c1 = bbox
            scratch = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
            offset = np.array([c0, r0]) * g
            _fill_ellipse(scratch, mid - offset, semi_major, radius, angle_deg, g, value)
            cv2.circle(scratch, *_circle_args(centre - offset, radius, g), 0, -1, cv2.LINE_8, SHIFT)
            np.maximum(target[r0:r1, c0:c1], scratch, out=target[r0:r1, c0:c1])


def _circle_args(center_m: np.ndarray, radius_m: float, g: float) -> tuple[tuple[int, int], int]:
    p = to_px_fixed([tuple(center_m)], g)[0]
    return (int(p[0]), int(p[1])), round(radius_m / g * (1 << SHIFT))


def _fill_ellipse(
    img: np.ndarray, center_m: np.ndarray, a_m: float, b_m: float, angle_deg: float, g: float, value: int
) -> None:
    p = to_px_fixed([tuple(center_m)], g)[0]
    axes = (round(a_m / g * (1 << SHIFT)), round(b_m / g * (1 << SHIFT)))
    cv2.ellipse(img, (int(p[0]), int(p[1])), axes, angle_deg, 0, 360, value, -1, cv2.LINE_8, SHIFT)


def _fill_hull(img: np.ndarray, pts_m: np.ndarray, g: float, value: int) -> None:
    hull = cv2.convexHull(to_px_fixed(pts_m, g))
    cv2.fillConvexPoly(img, hull, value, cv2.LINE_8, SHIFT)


def _roi(
    shape: tuple[int, ...], pts_m: np.ndarray, pad_m: float, g: float
) -> tuple[int, int, int, int] | None:
    c0 = max(0, math.floor((pts_m[:, 0].min() - pad_m) / g) - 1)
    c1 = min(shape[1], math.ceil((pts_m[:, 0].max() + pad_m) / g) + 2)
    r0 = max(0, math.floor((pts_m[:, 1].min() - pad_m) / g) - 1)
    r1 = min(shape[0], math.ceil((pts_m[:, 1].max() + pad_m) / g) + 2)
    if r0 >= r1 or c0 >= c1:
        return None
    return r0, r1, c0, c1


def _fill_hull_excluding(
    img: np.ndarray, pts_m: np.ndarray, exclude_m: list[np.ndarray], g: float, value: int
) -> None:
    """Fill the hull of ``pts_m`` except the polygons ``exclude_m``, keeping the max with ``img``."""
    bbox = _roi(img.shape, pts_m, 0.0, g)
    if bbox is None:
        return
    r0, r1, c0, c1 = bbox
    offset = np.array([c0, r0]) * g
    scratch = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
    _fill_hull(scratch, pts_m - offset, g, value)
    for poly in exclude_m:
        cv2.fillPoly(scratch, [to_px_fixed(poly - offset, g)], 0, cv2.LINE_8, SHIFT)
    np.maximum(img[r0:r1, c0:c1], scratch, out=img[r0:r1, c0:c1])


def _polyline_shadow(
    img: np.ndarray,
    points_m: tuple[tuple[float, float], ...],
    width_m: float,
    height_m: float,
    d: np.ndarray,
    g: float,
    value: int,
) -> None:
    pts = np.asarray(points_m, dtype=np.float64)
    if len(pts) == 2 and points_m[0] == points_m[1]:
        # A shrub: a disc swept to its top.
        ring = pts[0] + 0.5 * width_m * _RING12
        _fill_hull(img, np.concatenate([ring, ring + d * height_m]), g, value)
        return
    for a, b in itertools.pairwise(pts):
        seg = np.array([a, b])
        _polyline_shadow_pts(img, np.concatenate([seg, seg + d * height_m]), width_m, g, value)


def _polyline_shadow_pts(img: np.ndarray, pts_m: np.ndarray, width_m: float, g: float, value: int) -> None:
    """Hull of the points, widened by ``width_m`` (a swept thin wall or trunk)."""
    offsets = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]]) * (width_m / 2)
    pts = (pts_m[:, None, :] + offsets[None, :, :]).reshape(-1, 2)
    _fill_hull(img, pts, g, value)


__all__ = ["RECEIVER_HEIGHT_M", "shadow_mask", "shadow_mask_u8", "shadow_masks", "shadow_vector_m"]
