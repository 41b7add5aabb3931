"""The kinds of change a lot sees over the years, one function each, and their table (``LOT_CHANGES``).

Renovations (a new roof covering, a roof repaired in patches, solar panels, a rear addition, a shed built or removed, a
pool built or filled in, a patio rebuilt, the driveway resurfaced or widened, a fence built,
replaced or removed, the garden redesigned), young trees planted in the yard, and
construction (a vacant lot or a torn-down house becomes a site, later a new house with its
yard), and courts resurfaced and re-marked. Each change is ``change(scene, lot, rng, t)``: it applies to the lot as it is at time
``t`` (years), drawing only from ``rng`` (its own event's stream), and leaves the lot alone where
it does not fit (no room for a pool, no house to re-roof).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from uasnav.world.procedural.cars import driveway_slots
from uasnav.world.procedural.classes import N_COURT_COLOURS, N_LAWN_VARIANTS, N_ROOF_COLOURS, Material
from uasnav.world.procedural.epochs.changing_scene import (
    ChangingScene,
    as_points,
    grown_polygon,
    lot_quad,
    rounded,
)
from uasnav.world.procedural.geometry import rect_corners
from uasnav.world.procedural.houses import generate_house, solar_panels
from uasnav.world.procedural.lots import lot_frame, lot_size_m, yard_objects
from uasnav.world.procedural.objects import (
    Building,
    Fence,
    Hedge,
    Lot,
    ParkingSlot,
    Paved,
    Point,
    Pool,
    RoofPart,
)
from uasnav.world.procedural.vegetation import make_tree

#: Roof colours of a new covering (index into the ROOF_* materials): charcoal and black
#: architectural shingles dominate re-roofing, metal (slate blue, green) is rising.
_REROOF_WEIGHTS = np.array([0.3, 0.12, 0.1, 0.08, 0.16, 0.04, 0.06, 0.07, 0.02, 0.05])
_DRIVEWAY_MATERIALS = (Material.DRIVEWAY_CONCRETE, Material.DRIVEWAY_ASPHALT, Material.PAVERS)
_DRIVEWAY_WEIGHTS = np.array([0.45, 0.4, 0.15])
_DRIVEWAY_LIKE = frozenset(
    {int(Material.DRIVEWAY_CONCRETE), int(Material.DRIVEWAY_ASPHALT), int(Material.DRIVEWAY_UNCLEARED)}
)
_PATIO_LIKE = frozenset({int(Material.PATIO), int(Material.PAVERS)})


def _pick(rng: np.random.Generator, weights: np.ndarray, exclude: int | None = None) -> int:
    w = weights.astype(np.float64).copy()
    if exclude is not None and 0 <= exclude < w.size:
        w[exclude] = 0.0
    return int(rng.choice(w.size, p=w / w.sum()))


# --- renovations ---------------------------------------------------------------------------------


def _reroof(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    house = scene.house(lot.index)
    if house is None:
        return
    colour = _pick(rng, _REROOF_WEIGHTS[:N_ROOF_COLOURS], exclude=house.roof_colour)
    # A new index: another phase of the shingle courses, as a new covering has.
    scene.replace_building(
        house,
        dataclasses.replace(house, roof_colour=colour, index=scene.new_building_index(), roof_patches=()),
    )


def _solar(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    house = scene.house(lot.index)
    if house is None or house.solar_panels or house.parts[0].kind == "flat":
        return
    scene.replace_building(house, dataclasses.replace(house, solar_panels=solar_panels(house.parts[0])))


def _roof_repair(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    """A patch of new shingles over part of one facet of the house (a leak, storm damage)."""
    house = scene.house(lot.index)
    if house is None:
        return
    part = house.parts[int(rng.integers(0, len(house.parts)))]
    if part.kind == "flat":
        return
    c, s = np.cos(part.angle_rad), np.sin(part.angle_rad)
    side = float(rng.choice([-1.0, 1.0]))
    half_along = float(rng.uniform(0.15, 0.4)) * part.half_length_m
    half_up = float(rng.uniform(0.25, 0.45)) * part.half_width_m
    along = float(rng.uniform(-1.0, 1.0)) * (part.half_length_m - half_along)
    across = side * (part.half_width_m - half_up - 0.2)
    centre = (part.center_m[0] + c * along - s * across, part.center_m[1] + s * along + c * across)
    quad = rect_corners(centre, half_along, half_up, part.angle_rad)
    scene.replace_building(
        house, dataclasses.replace(house, roof_patches=(*house.roof_patches, as_points(quad)))
    )


def _court(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    """A court resurfaced and re-marked: another colour, and lines for another game."""
    court = scene.court(lot.index)
    if court is None:
        return
    colour = (court.colour + int(rng.integers(1, N_COURT_COLOURS))) % N_COURT_COLOURS
    new = dataclasses.replace(court, colour=colour, marking=court.marking + 1)
    scene.courts = [new if c is court else c for c in scene.courts]


def _extension(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    house = scene.house(lot.index)
    plan = scene.plan(lot)
    if house is None or plan is None:
        return
    _, depth = lot_size_m(lot)
    width = float(rng.uniform(3.5, min(7.0, max(3.6, plan.u1 - plan.u0 - 1.0))))
    extent = float(rng.uniform(3.0, 5.0))
    if plan.v1 + extent > depth - 3.0:
        return
    u_mid = float(rng.uniform(plan.u0 + width / 2, max(plan.u0 + width / 2, plan.u1 - width / 2)))
    frame = lot_frame(lot)
    v0 = plan.v1 - 0.4
    quad = lot_quad(frame, u_mid - width / 2, u_mid + width / 2, v0 + 0.5, v0 + extent)
    if not scene.free(lot, quad, house=False):
        return
    kind = "flat" if rng.random() < 0.25 else "gable"
    eave = float(rng.uniform(2.6, 3.1))
    pitch = float(rng.uniform(0.3, 0.5))
    centre = frame.world(u_mid, v0 + extent / 2.0)
    part = RoofPart(
        center_m=rounded(centre),
        half_length_m=round(extent / 2.0, 3),
        half_width_m=round(width / 2.0, 3),
        angle_rad=round(frame.angle_v_rad, 6),
        eave_m=round(eave, 3),
        ridge_m=round(eave + (width / 2.0 * pitch if kind == "gable" else 0.0), 3),
        kind=kind,  # type: ignore[arg-type]
    )
    scene.clear_trees(quad)
    scene.replace_building(house, dataclasses.replace(house, parts=(*house.parts, part)))


def _shed(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    existing = scene.shed(lot.index)
    if existing is not None:
        if rng.random() < 0.4:
            scene.replace_building(existing, None)
            part = existing.parts[0]
            bare = rect_corners(part.center_m, part.half_length_m, part.half_width_m, part.angle_rad)
            scene.paved.append(Paved(as_points(bare), int(Material.BARE_SOIL), lot.index))
        return
    plan = scene.plan(lot)
    width, depth = lot_size_m(lot)
    if plan is None or depth - plan.v1 < 8.0:
        return
    frame = lot_frame(lot)
    su = float(rng.choice([-1.0, 1.0])) * (width / 2.0 - 3.0)
    sv = depth - float(rng.uniform(2.6, 3.6))
    length, half_width = float(rng.uniform(1.2, 2.0)), float(rng.uniform(1.0, 1.5))
    centre = frame.world(su, sv)
    quad = rect_corners(centre, length + 0.3, half_width + 0.3, frame.angle_u_rad)
    if not scene.free(lot, quad):
        return
    scene.clear_trees(quad, margin_m=0.3)
    part = RoofPart(
        rounded(centre),
        round(length, 3),
        round(half_width, 3),
        round(frame.angle_u_rad, 6),
        2.0,
        round(2.0 + half_width * 0.5, 3),
        "gable",
    )
    scene.buildings.append(Building(scene.new_building_index(), lot.index, "shed", (part,), 0))


def _pool(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    pools = [p for p in scene.pools if p.lot == lot.index]
    if pools:
        if rng.random() < 0.35:  # filled in: new sod where pool and deck were
            decks = [p for p in scene.paved if p.lot == lot.index and p.material == Material.POOL_DECK]
            scene.pools = [p for p in scene.pools if p.lot != lot.index]
            scene.paved = [p for p in scene.paved if not any(p is d for d in decks)]
            scene.paved.extend(Paved(d.polygon_m, int(Material.GRASS_ROUGH), lot.index) for d in decks)
        return
    plan = scene.plan(lot)
    width, depth = lot_size_m(lot)
    if plan is None or depth - plan.v1 < 13.0:
        return
    frame = lot_frame(lot)
    half_length, half_width = float(rng.uniform(3.2, 5.0)), float(rng.uniform(1.8, 2.6))
    if width / 2.0 < half_length + 2.5:
        return
    cu = float(rng.uniform(-width / 2 + half_length + 2.0, width / 2 - half_length - 2.0))
    cv = min(plan.v1 + 3.0 + half_width + 1.0, depth - half_width - 2.2)
    deck = lot_quad(
        frame, cu - half_length - 1.0, cu + half_length + 1.0, cv - half_width - 1.0, cv + half_width + 1.0
    )
    if not scene.free(lot, deck, pools=False):
        return
    scene.clear_trees(deck, margin_m=1.5)
    scene.paved.append(Paved(as_points(deck), int(Material.POOL_DECK), lot.index))
    centre = frame.world(cu, cv)
    scene.pools.append(
        Pool(
            rounded(centre),
            round(half_length, 3),
            round(half_width, 3),
            round(frame.angle_u_rad, 6),
            "kidney" if rng.random() < 0.25 else "rect",
            lot.index,
        )
    )


def _patio(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    plan = scene.plan(lot)
    _, depth = lot_size_m(lot)
    if plan is None or depth - plan.v1 < 5.0:
        return
    frame = lot_frame(lot)
    scene.paved = [p for p in scene.paved if not (p.lot == lot.index and p.material in _PATIO_LIKE)]
    extent = float(rng.uniform(2.5, min(6.0, depth - plan.v1 - 2.5)))
    u0 = float(rng.uniform(plan.u0, 0.5 * (plan.u0 + plan.u1)))
    u1 = min(plan.u1 + 1.0, u0 + float(rng.uniform(3.5, 8.0)))
    material = (
        Material.PAVERS
        if rng.random() < 0.45
        else (Material.PATIO if rng.random() < 0.6 else Material.POOL_DECK)
    )
    quad = lot_quad(frame, u0, u1, plan.v1 - 0.1, plan.v1 + extent)
    scene.clear_trees(quad, margin_m=0.2)
    scene.paved.append(Paved(as_points(quad), int(material), lot.index))


def _driveway(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    drives = [
        p for p in scene.paved if p.lot == lot.index and p.material in _DRIVEWAY_LIKE | {int(Material.PAVERS)}
    ]
    drives = [p for p in drives if p.material != Material.PAVERS or _touches_street(scene, lot, p)]
    if not drives:
        return
    current = next((i for i, m in enumerate(_DRIVEWAY_MATERIALS) if int(m) == drives[0].material), -1)
    material = int(_DRIVEWAY_MATERIALS[_pick(rng, _DRIVEWAY_WEIGHTS, exclude=current)])
    if material == Material.DRIVEWAY_CONCRETE and rng.random() < 0.3:
        material = int(Material.DRIVEWAY_UNCLEARED)  # an owner who will not clear its snow
    ids = {id(p) for p in drives}
    # A new slab: another material, its outline a little off the old one's.
    scene.paved = [
        Paved(as_points(grown_polygon(np.asarray(p.polygon_m), 0.15)), material, p.lot) if id(p) in ids else p
        for p in scene.paved
    ]
    if rng.random() < 0.35:
        # Widened by a parking pad along one side, from the sidewalk to the garage front.
        frame = lot_frame(lot)
        origin = np.asarray(frame.origin_m)
        axes = np.array([frame.eu, frame.ev])
        uv = (np.asarray(drives[-1].polygon_m) - origin) @ axes.T
        side = float(rng.choice([-1.0, 1.0]))
        pad = float(rng.uniform(2.4, 3.2))
        edge = uv[:, 0].max() if side > 0 else uv[:, 0].min()
        v0, v1 = max(float(uv[:, 1].min()), -0.25), float(uv[:, 1].max())
        u0, u1 = sorted((float(edge), float(edge + side * pad)))
        quad = lot_quad(frame, u0, u1, v0, min(v1, v0 + 7.0))
        if scene.free(lot, quad) and v1 - v0 > 5.0:
            scene.clear_trees(quad, margin_m=0.3)
            scene.paved.append(Paved(as_points(quad), material, lot.index))
            centre = frame.world(0.5 * (u0 + u1), v0 + min(v1 - v0, 7.0) / 2.0)
            scene.slots.append(ParkingSlot(rounded(centre), frame.angle_v_rad, lot.index))


def _touches_street(scene: ChangingScene, lot: Lot, paved: Paved) -> bool:
    frame = lot_frame(lot)
    origin = np.asarray(frame.origin_m)
    v = (np.asarray(paved.polygon_m) - origin) @ np.asarray(frame.ev)
    return bool(v.min() < 0.5)


def _fence(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    fences = scene.lot_fences(lot.index)
    if fences:
        old = fences[0]
        scene.fences = [f for f in scene.fences if f is not old]
        if rng.random() < 0.6:
            material = Material.FENCE_VINYL if old.material == Material.FENCE_WOOD else Material.FENCE_WOOD
            scene.fences.append(
                dataclasses.replace(
                    old, material=int(material), height_m=round(float(rng.uniform(1.2, 1.9)), 3)
                )
            )
        return
    plan = scene.plan(lot)
    _, depth = lot_size_m(lot)
    p = np.asarray(lot.polygon_m)
    t0 = float(np.clip(((plan.v1 if plan else depth * 0.5) + 0.5) / depth, 0.2, 0.9))
    right = p[1] + t0 * (p[2] - p[1])
    left = p[0] + t0 * (p[3] - p[0])
    pts = np.array([right, p[2], p[3], left])
    centre = p.mean(axis=0)
    pts = pts + (centre - pts) * (0.15 / np.maximum(np.hypot(*(centre - pts).T), 1e-6))[:, None]
    material = Material.FENCE_WOOD if rng.random() < 0.5 else Material.FENCE_VINYL
    scene.fences.append(Fence(as_points(pts), round(float(rng.uniform(1.2, 1.9)), 3), int(material)))


def _garden(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    index = next(i for i, item in enumerate(scene.lots) if item.index == lot.index)
    variant = (lot.lawn_variant + int(rng.integers(1, N_LAWN_VARIANTS))) % N_LAWN_VARIANTS
    scene.lots[index] = dataclasses.replace(lot, lawn_variant=variant)
    frame = lot_frame(lot)
    width, depth = lot_size_m(lot)
    if rng.random() < 0.5:
        # Some shrubs dug out.
        shrubs = [h for h in scene.lot_hedges(lot.index) if h.points_m[0] == h.points_m[-1]]
        gone = {id(h) for h in shrubs if rng.random() < 0.5}
        scene.hedges = [h for h in scene.hedges if id(h) not in gone]
    if rng.random() < 0.6:
        # A new bed with shrubs along a side boundary or in a front corner.
        side = float(rng.choice([-1.0, 1.0]))
        bed_w = float(rng.uniform(1.0, 2.2))
        v0 = float(rng.uniform(1.5, max(2.0, depth - 8.0)))
        v1 = min(depth - 1.0, v0 + float(rng.uniform(3.0, 9.0)))
        u_edge = side * (width / 2.0 - 0.6)
        u0, u1 = sorted((u_edge, u_edge - side * bed_w))
        quad = lot_quad(frame, u0, u1, v0, v1)
        if scene.free(lot, quad):
            scene.paved.append(Paved(as_points(quad), int(Material.GARDEN_MULCH), lot.index))
            for v in np.arange(v0 + 0.8, v1 - 0.4, float(rng.uniform(1.2, 2.0))):
                if rng.random() < 0.8:
                    c = frame.world(0.5 * (u0 + u1), float(v))
                    r = float(rng.uniform(0.35, 0.75))
                    point = rounded(c)
                    scene.hedges.append(Hedge((point, point), round(r * 1.6, 3), round(2 * r, 3)))
    if rng.random() < 0.25 and not scene.lot_fences(lot.index):
        p = np.asarray(lot.polygon_m)
        a, b = (p[0], p[3]) if rng.random() < 0.5 else (p[1], p[2])
        centre = p.mean(axis=0)
        a = a + (centre - a) * 0.6 / max(float(np.hypot(*(centre - a))), 1e-6)
        b = b + (centre - b) * 0.6 / max(float(np.hypot(*(centre - b))), 1e-6)
        scene.hedges.append(
            Hedge(
                as_points(np.array([a, b])),
                round(float(rng.uniform(1.0, 1.8)), 3),
                round(float(rng.uniform(0.7, 1.2)), 3),
            )
        )


# --- planting and construction ---------------------------------------------------------------------


def _plant(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    frame = lot_frame(lot)
    width, depth = lot_size_m(lot)
    plan = scene.plan(lot)
    for _attempt in range(6):
        u = float(rng.uniform(-width / 2 + 1.5, width / 2 - 1.5))
        v = float(rng.uniform(1.5, depth - 1.5))
        if plan is not None and plan.u0 - 2.0 < u < plan.u1 + 2.0 and plan.v0 - 4.0 < v < plan.v1 + 2.0:
            continue
        point = frame.world(u, v)
        probe = rect_corners(point, 1.0, 1.0, frame.angle_u_rad)
        if not scene.free(lot, probe):
            continue
        young = make_tree(scene.next_tree, point, rng)
        radius = float(rng.uniform(0.7, 1.4))
        height = float(rng.uniform(2.5, 4.5))
        scene.trees.append(
            dataclasses.replace(
                young,
                radius_m=round(radius, 3),
                height_m=round(height, 3),
                crown_base_m=round(height * (0.12 if young.species == "spruce" else 0.35), 3),
            )
        )
        scene.planted_at[scene.next_tree] = t
        scene.next_tree += 1
        return


def _site_polygon(lot: Lot) -> tuple[Point, ...]:
    frame = lot_frame(lot)
    width, depth = lot_size_m(lot)
    return as_points(lot_quad(frame, -width / 2 + 1.2, width / 2 - 1.2, 2.0, min(depth - 3.0, 24.0)))


def clear_lot(scene: ChangingScene, lot: Lot, site: tuple[Point, ...]) -> None:
    """A lot cleared for building: its buildings, pools, paving, fences, hedges and the trees on the site go."""
    scene.buildings = [b for b in scene.buildings if b.lot != lot.index]
    scene.pools = [p for p in scene.pools if p.lot != lot.index]
    scene.paved = [p for p in scene.paved if p.lot != lot.index]
    fences = {id(f) for f in scene.lot_fences(lot.index)}
    hedges = {id(h) for h in scene.lot_hedges(lot.index)}
    scene.fences = [f for f in scene.fences if id(f) not in fences]
    scene.hedges = [h for h in scene.hedges if id(h) not in hedges]
    scene.clear_trees(np.asarray(site), margin_m=0.0)
    scene.sites[lot.index] = site


def _start_construction(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> bool:
    if scene.house(lot.index) is not None or lot.index in scene.sites or not lot.vacant:
        return False
    if scene.court(lot.index) is not None:
        return False  # a park's court is not built on
    clear_lot(scene, lot, _site_polygon(lot))
    return True


def _start_teardown(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> bool:
    if scene.house(lot.index) is None or lot.index in scene.sites:
        return False
    clear_lot(scene, lot, _site_polygon(lot))
    return True


def finish_house(scene: ChangingScene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    """A new house with its yard on a construction site (seeded by the event)."""
    if lot.index not in scene.sites or scene.house(lot.index) is not None:
        return
    index = next(i for i, item in enumerate(scene.lots) if item.index == lot.index)
    built = dataclasses.replace(lot, vacant=False)
    new, plan = generate_house(built, scene.next_building, rng)
    if plan is None:
        return  # too small a lot for a house: it stays a site
    scene.next_building = max(scene.next_building, max(b.index for b in new) + 1)
    del scene.sites[lot.index]
    scene.lots[index] = built
    scene.buildings.extend(new)
    for b in new:
        for part in b.parts:
            scene.clear_trees(
                rect_corners(part.center_m, part.half_length_m, part.half_width_m, part.angle_rad)
            )
    paved, pools, fences, hedges, shrubs = yard_objects(
        built, plan, scene.streets[built.street], scene.spec, rng
    )
    scene.paved.extend(paved)
    scene.pools.extend(pools)
    scene.fences.extend(fences)
    scene.hedges.extend(hedges)
    scene.hedges.extend(Hedge((c, c), round(r * 1.6, 3), round(2 * r, 3)) for c, r in shrubs)
    scene.slots.extend(driveway_slots(built, plan))


#: ``change(scene, lot, rng, t)``; False: it did not apply (a construction that could not start).
LotChange = Callable[[ChangingScene, Lot, np.random.Generator, float], bool | None]
#: (stream id, rate name, handler): every kind of lot change; the stream ids are fixed, they seed the events.
LOT_CHANGES: tuple[tuple[int, str, LotChange], ...] = (
    (1, "reroof_per_year", _reroof),
    (2, "solar_per_year", _solar),
    (3, "extension_per_year", _extension),
    (4, "shed_per_year", _shed),
    (5, "pool_per_year", _pool),
    (6, "patio_per_year", _patio),
    (7, "driveway_per_year", _driveway),
    (8, "fence_per_year", _fence),
    (9, "garden_per_year", _garden),
    (10, "planting_per_year", _plant),
    (11, "construction_per_year", _start_construction),
    (12, "teardown_per_year", _start_teardown),
    (13, "roof_repair_per_year", _roof_repair),
    (14, "court_resurface_per_year", _court),
)
#: Kinds that leave a construction site, which ``events`` finishes ``construction_years`` later.
STARTS_BUILDING = frozenset({11, 12})
