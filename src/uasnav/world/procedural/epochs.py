"""Years of change in the procedural block: the layout, and the ground, ``N`` years after the reference.

:func:`epoch_objects` turns the objects of a layout into those of a flight ``N`` years later;
:func:`epoch_layout` rasterises them (cached on the layout), so an epoch is an ordinary
:class:`~uasnav.world.procedural.layout.Layout` that any consumer of layouts (the ground renderer,
3D meshes, semantic maps) reads like the reference one. :func:`render_epoch` renders it under
another acquisition (``uasnav.world.procedural.acquisition``) and is what
:func:`~uasnav.world.procedural.render.render_ground` calls for ``GroundCondition.epoch_years > 0``.

**How content changes.** Every lot has, for every kind of change, its own seeded Poisson
process in years: arrival times are unit-rate exponential sums divided by the rate
(:class:`~uasnav.world.procedural.epoch_model.ContentChangeModel`), so a higher rate brings the
same events earlier, and the events of years ``<= N`` are a prefix of those of any later epoch:
a lot changed by year 2 is still changed at year 4 (change accumulates). A lot's events apply
in time order to the lot as it then is (a pool cannot be filled in before it is built):

* renovations: a new roof covering (colour and shingle course phase), solar panels, a rear
  addition or sunroom, a shed built or removed, a pool built or filled in, a patio or deck
  rebuilt, the driveway resurfaced (another material) or widened with a parking pad, a fence
  built, replaced or removed, the garden redesigned (another lawn, new beds and shrubs, hedges);
* trees: every tree grows at its species' rate (times a per-tree vigour), is removed at a
  hazard per year, and young trees are planted in yards;
* construction: a vacant lot becomes a bare construction site and, ``construction_years``
  later, a house with its yard; rarely a house is torn down and rebuilt the same way; the
  demolition sites of the flight condition's own change are finished too;
* streets get asphalt repairs; parked cars turn over (a car still stands where it stood with
  probability ``exp(-N / car_stay_years)``; every slot is refilled afresh for each flight).

Trees, cars and street patches are seeded by their own indices, lots by theirs, so the change
of one lot never depends on another's. Random streams: ``SeedSequence([seed, 1300, kind,
lot])`` and children of it per event.
"""

from __future__ import annotations

import dataclasses
import heapq
import logging
import math
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from uasnav.perturbation import ChangeSpec, GroundCondition, SunSpec
from uasnav.world.procedural.cars import driveway_slots, make_car
from uasnav.world.procedural.classes import N_LAWN_VARIANTS, N_ROOF_COLOURS, Material
from uasnav.world.procedural.epoch_model import DEFAULT_EPOCH_MODEL, ContentChangeModel, EpochModel
from uasnav.world.procedural.geometry import rect_corners, to_px_fixed
from uasnav.world.procedural.houses import generate_house, solar_panels
from uasnav.world.procedural.layout import Layout, rasterize
from uasnav.world.procedural.lots import lot_frame, lot_size_m, yard_objects
from uasnav.world.procedural.noise import value_noise
from uasnav.world.procedural.objects import (
    Building,
    Car,
    Fence,
    Hedge,
    LayoutObjects,
    Lot,
    ParkingSlot,
    Paved,
    Point,
    Pool,
    RoofPart,
    Tree,
)
from uasnav.world.procedural.spec import LayoutSpec
from uasnav.world.procedural.vegetation import make_tree

LOGGER = logging.getLogger(__name__)

_STREAM = 1300  # root of the epoch random streams (other modules use small numbers)
_HORIZON_YEARS = 16.0  # events are drawn up to here: beyond the longest epoch (15 years)
#: Roof colours of a new covering (index into the ROOF_* materials): charcoal and black
#: architectural shingles dominate re-roofing, metal (slate blue, green) is rising.
_REROOF_WEIGHTS = np.array([0.3, 0.12, 0.1, 0.08, 0.16, 0.04, 0.06, 0.07, 0.02, 0.05])
_DRIVEWAY_MATERIALS = (Material.DRIVEWAY_CONCRETE, Material.DRIVEWAY_ASPHALT, Material.PAVERS)
_DRIVEWAY_WEIGHTS = np.array([0.45, 0.4, 0.15])
_DRIVEWAY_LIKE = frozenset(
    {int(Material.DRIVEWAY_CONCRETE), int(Material.DRIVEWAY_ASPHALT), int(Material.DRIVEWAY_UNCLEARED)}
)
_PATIO_LIKE = frozenset({int(Material.PATIO), int(Material.PAVERS)})
#: Growth per year of crown radius and top height (m), and the sizes they level off at (m).
_GROWTH: dict[str, tuple[float, float, float, float]] = {
    "maple": (0.22, 0.35, 7.5, 18.0),
    "oak": (0.18, 0.3, 9.0, 22.0),
    "birch": (0.12, 0.3, 4.0, 14.0),
    "ornamental": (0.08, 0.15, 3.5, 8.0),
    "spruce": (0.09, 0.3, 4.5, 20.0),
}
_LOT_RASTER_GSD_M = 0.5


def _rng(seed: int, *keys: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, _STREAM, *keys]))


def arrival_times(
    rng: np.random.Generator, rate_per_year: float, horizon_years: float = _HORIZON_YEARS
) -> list[float]:
    """Event times (years) of a Poisson process of ``rate_per_year`` up to the horizon.

    Unit-rate arrivals scaled by the rate: the same ``rng`` state gives the same events, earlier
    for a higher rate, so calibrating a rate moves events instead of reshuffling them.
    """
    if rate_per_year <= 0.0:
        return []
    times: list[float] = []
    unit = 0.0
    while True:
        unit += float(rng.exponential(1.0))
        t = unit / rate_per_year
        if t > horizon_years:
            return times
        times.append(t)


# --- the scene being changed -------------------------------------------------------------------


def _inside(polygon: np.ndarray, point: Point) -> bool:
    return bool(cv2.pointPolygonTest(polygon.astype(np.float32).reshape(-1, 1, 2), point, False) >= 0)


def _convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two convex polygons [N, 2] overlap (separating axis test)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for ex, ey in edges:
            axis = np.array([-ey, ex])
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() or pb.max() <= pa.min():
                return False
    return True


@dataclasses.dataclass
class _LotPlan:
    """A lot's house in the lot frame (u along the street, v into the lot), from its roof parts."""

    u0: float
    u1: float
    v0: float
    v1: float


class _Scene:
    """Mutable object lists of a layout while the epoch's events are applied."""

    def __init__(self, spec: LayoutSpec, objects: LayoutObjects, seed: int) -> None:
        self.spec = spec
        self.seed = seed
        self.streets = objects.streets
        self.lots = list(objects.lots)
        self.buildings = list(objects.buildings)
        self.paved = list(objects.paved)
        self.pools = list(objects.pools)
        self.fences = list(objects.fences)
        self.hedges = list(objects.hedges)
        self.trees = list(objects.trees)
        self.slots = list(objects.parking_slots)
        self.base_cars = list(objects.cars)
        self.sites: dict[int, tuple[Point, ...]] = {}
        self.other_sites: list[tuple[Point, ...]] = []
        self.planted_at: dict[int, float] = {}
        self.next_building = max((b.index for b in self.buildings), default=-1) + 1
        self.next_tree = max((t.index for t in self.trees), default=-1) + 1
        self._lot_raster = self._rasterise_lots()
        for site in objects.construction_sites:
            centre = np.asarray(site).mean(axis=0)
            lot = self.lot_at((float(centre[0]), float(centre[1])))
            if lot >= 0 and self.house(lot) is None:
                self.sites[lot] = site
            else:
                self.other_sites.append(site)

    def _rasterise_lots(self) -> np.ndarray:
        shape = (
            math.ceil(self.spec.height_m / _LOT_RASTER_GSD_M),
            math.ceil(self.spec.width_m / _LOT_RASTER_GSD_M),
        )
        raster = np.full(shape, -1, dtype=np.int32)
        for lot in self.lots:
            cv2.fillPoly(raster, [to_px_fixed(lot.polygon_m, _LOT_RASTER_GSD_M)], lot.index, cv2.LINE_8, 3)
        return raster

    def lot_at(self, point: Point) -> int:
        """Index of the lot holding ``point`` (-1: none)."""
        col = int(point[0] / _LOT_RASTER_GSD_M)
        row = int(point[1] / _LOT_RASTER_GSD_M)
        if 0 <= row < self._lot_raster.shape[0] and 0 <= col < self._lot_raster.shape[1]:
            return int(self._lot_raster[row, col])
        return -1

    # --- per-lot look-ups ---------------------------------------------------------------------
    def house(self, lot: int) -> Building | None:
        return next((b for b in self.buildings if b.lot == lot and b.kind == "house"), None)

    def shed(self, lot: int) -> Building | None:
        return next((b for b in self.buildings if b.lot == lot and b.kind == "shed"), None)

    def plan(self, lot: Lot) -> _LotPlan | None:
        house = self.house(lot.index)
        if house is None:
            return None
        frame = lot_frame(lot)
        origin = np.asarray(frame.origin_m)
        axes = np.array([frame.eu, frame.ev])
        corners = np.concatenate(
            [rect_corners(p.center_m, p.half_length_m, p.half_width_m, p.angle_rad) for p in house.parts]
        )
        uv = (corners - origin) @ axes.T
        return _LotPlan(
            float(uv[:, 0].min()), float(uv[:, 0].max()), float(uv[:, 1].min()), float(uv[:, 1].max())
        )

    def footprints(self, lot: int, *, house: bool = True, pools: bool = True) -> list[np.ndarray]:
        """Convex footprints [4, 2] of what stands on a lot: buildings (the house unless
        ``house=False``, which an addition joins) and pools with their decks (``pools``)."""
        shapes = [
            rect_corners(p.center_m, p.half_length_m + 0.3, p.half_width_m + 0.3, p.angle_rad)
            for b in self.buildings
            if b.lot == lot and (house or b.kind != "house")
            for p in b.parts
        ]
        if pools:
            shapes += [
                rect_corners(p.center_m, p.half_length_m + 1.0, p.half_width_m + 1.0, p.angle_rad)
                for p in self.pools
                if p.lot == lot
            ]
        return shapes

    def free(self, lot: Lot, quad: np.ndarray, *, house: bool = True, pools: bool = True) -> bool:
        """Whether ``quad`` lies inside the lot and clear of its footprints (see :meth:`footprints`)."""
        polygon = np.asarray(lot.polygon_m)
        if not all(_inside(polygon, (float(x), float(y))) for x, y in quad):
            return False
        others = self.footprints(lot.index, house=house, pools=pools)
        return not any(_convex_overlap(quad, other) for other in others)

    def clear_trees(self, quad: np.ndarray, margin_m: float = 0.8) -> None:
        """Remove trees whose trunk stands within ``margin_m`` of ``quad`` (cleared for building)."""
        grown = _grown(quad, margin_m)
        keep = []
        for tree in self.trees:
            if _inside(grown, tree.center_m):
                self.planted_at.pop(tree.index, None)
            else:
                keep.append(tree)
        self.trees = keep

    def replace_building(self, old: Building, new: Building | None) -> None:
        self.buildings = [b for b in self.buildings if b is not old]
        if new is not None:
            self.buildings.append(new)

    def new_building_index(self) -> int:
        self.next_building += 1
        return self.next_building - 1

    def lot_hedges(self, lot: int) -> list[Hedge]:
        return [h for h in self.hedges if self.lot_at(h.points_m[0]) == lot]

    def lot_fences(self, lot: int) -> list[Fence]:
        return [f for f in self.fences if self.lot_at(_mid(f.points_m)) == lot]

    def objects(self, years: int, content: ContentChangeModel) -> LayoutObjects:
        """The changed objects (trees grown and culled, cars turned over) at year ``years``."""
        return LayoutObjects(
            streets=self.streets,
            lots=tuple(self.lots),
            buildings=tuple(self.buildings),
            paved=tuple(self.paved),
            pools=tuple(self.pools),
            fences=tuple(self.fences),
            hedges=tuple(self.hedges),
            trees=tuple(_grown_trees(self, years, content)),
            cars=tuple(_turned_over_cars(self, years, content)),
            parking_slots=tuple(self.slots),
            construction_sites=tuple(self.other_sites) + tuple(self.sites[k] for k in sorted(self.sites)),
        )


def _mid(points: tuple[Point, ...]) -> Point:
    p = np.asarray(points, dtype=np.float64)
    return (float(p[:, 0].mean()), float(p[:, 1].mean()))


def _grown(polygon: np.ndarray, margin_m: float) -> np.ndarray:
    """``polygon`` [N, 2] with every corner moved ``margin_m`` away from its centroid."""
    centre = polygon.mean(axis=0)
    out = polygon - centre
    out *= (1.0 + margin_m / np.maximum(np.hypot(out[:, 0], out[:, 1]), 1e-6))[:, None]
    return out + centre


def _quad(frame: Any, u0: float, u1: float, v0: float, v1: float) -> np.ndarray:
    return np.asarray(frame.quad(u0, u1, v0, v1), dtype=np.float64)


def _as_points(quad: np.ndarray) -> tuple[Point, ...]:
    return tuple((round(float(x), 3), round(float(y), 3)) for x, y in quad)


def _pick(rng: np.random.Generator, weights: np.ndarray, exclude: int | None = None) -> int:
    w = weights.astype(np.float64).copy()
    if exclude is not None and 0 <= exclude < w.size:
        w[exclude] = 0.0
    return int(rng.choice(w.size, p=w / w.sum()))


# --- renovations (one function per kind of change) --------------------------------------------


def _reroof(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    house = scene.house(lot.index)
    if house is None:
        return
    colour = _pick(rng, _REROOF_WEIGHTS[:N_ROOF_COLOURS], exclude=house.roof_colour)
    # A new index: another phase of the shingle courses, as a new covering has.
    scene.replace_building(
        house, dataclasses.replace(house, roof_colour=colour, index=scene.new_building_index())
    )


def _solar(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    house = scene.house(lot.index)
    if house is None or house.solar_panels or house.parts[0].kind != "gable":
        return
    scene.replace_building(house, dataclasses.replace(house, solar_panels=solar_panels(house.parts[0])))


def _extension(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> None:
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
    quad = _quad(frame, u_mid - width / 2, u_mid + width / 2, v0 + 0.5, v0 + extent)
    if not scene.free(lot, quad, house=False):
        return
    kind = "flat" if rng.random() < 0.25 else "gable"
    eave = float(rng.uniform(2.6, 3.1))
    pitch = float(rng.uniform(0.3, 0.5))
    centre = frame.world(u_mid, v0 + extent / 2.0)
    part = RoofPart(
        center_m=(round(centre[0], 3), round(centre[1], 3)),
        half_length_m=round(extent / 2.0, 3),
        half_width_m=round(width / 2.0, 3),
        angle_rad=round(frame.angle_v_rad, 6),
        eave_m=round(eave, 3),
        ridge_m=round(eave + (width / 2.0 * pitch if kind == "gable" else 0.0), 3),
        kind=kind,  # type: ignore[arg-type]
    )
    scene.clear_trees(quad)
    scene.replace_building(house, dataclasses.replace(house, parts=(*house.parts, part)))


def _shed(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> None:
    existing = scene.shed(lot.index)
    if existing is not None:
        if rng.random() < 0.4:
            scene.replace_building(existing, None)
            part = existing.parts[0]
            bare = rect_corners(part.center_m, part.half_length_m, part.half_width_m, part.angle_rad)
            scene.paved.append(Paved(_as_points(bare), int(Material.BARE_SOIL), lot.index))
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
        (round(centre[0], 3), round(centre[1], 3)),
        round(length, 3),
        round(half_width, 3),
        round(frame.angle_u_rad, 6),
        2.0,
        round(2.0 + half_width * 0.5, 3),
        "gable",
    )
    scene.buildings.append(Building(scene.new_building_index(), lot.index, "shed", (part,), 0))


def _pool(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> None:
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
    deck = _quad(
        frame, cu - half_length - 1.0, cu + half_length + 1.0, cv - half_width - 1.0, cv + half_width + 1.0
    )
    if not scene.free(lot, deck, pools=False):
        return
    scene.clear_trees(deck, margin_m=1.5)
    scene.paved.append(Paved(_as_points(deck), int(Material.POOL_DECK), lot.index))
    centre = frame.world(cu, cv)
    scene.pools.append(
        Pool(
            (round(centre[0], 3), round(centre[1], 3)),
            round(half_length, 3),
            round(half_width, 3),
            round(frame.angle_u_rad, 6),
            "kidney" if rng.random() < 0.25 else "rect",
            lot.index,
        )
    )


def _patio(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> None:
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
    quad = _quad(frame, u0, u1, plan.v1 - 0.1, plan.v1 + extent)
    scene.clear_trees(quad, margin_m=0.2)
    scene.paved.append(Paved(_as_points(quad), int(material), lot.index))


def _driveway(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> None:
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
        Paved(_as_points(_grown(np.asarray(p.polygon_m), 0.15)), material, p.lot) if id(p) in ids else p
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
        quad = _quad(frame, u0, u1, v0, min(v1, v0 + 7.0))
        if scene.free(lot, quad) and v1 - v0 > 5.0:
            scene.clear_trees(quad, margin_m=0.3)
            scene.paved.append(Paved(_as_points(quad), material, lot.index))
            centre = frame.world(0.5 * (u0 + u1), v0 + min(v1 - v0, 7.0) / 2.0)
            scene.slots.append(
                ParkingSlot((round(centre[0], 3), round(centre[1], 3)), frame.angle_v_rad, lot.index)
            )


def _touches_street(scene: _Scene, lot: Lot, paved: Paved) -> bool:
    frame = lot_frame(lot)
    origin = np.asarray(frame.origin_m)
    v = (np.asarray(paved.polygon_m) - origin) @ np.asarray(frame.ev)
    return bool(v.min() < 0.5)


def _fence(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> None:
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
    scene.fences.append(Fence(_as_points(pts), round(float(rng.uniform(1.2, 1.9)), 3), int(material)))


def _garden(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> None:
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
        quad = _quad(frame, u0, u1, v0, v1)
        if scene.free(lot, quad):
            scene.paved.append(Paved(_as_points(quad), int(Material.GARDEN_MULCH), lot.index))
            for v in np.arange(v0 + 0.8, v1 - 0.4, float(rng.uniform(1.2, 2.0))):
                if rng.random() < 0.8:
                    c = frame.world(0.5 * (u0 + u1), float(v))
                    r = float(rng.uniform(0.35, 0.75))
                    point = (round(c[0], 3), round(c[1], 3))
                    scene.hedges.append(Hedge((point, point), round(r * 1.6, 3), round(2 * r, 3)))
    if rng.random() < 0.25 and not scene.lot_fences(lot.index):
        p = np.asarray(lot.polygon_m)
        a, b = (p[0], p[3]) if rng.random() < 0.5 else (p[1], p[2])
        centre = p.mean(axis=0)
        a = a + (centre - a) * 0.6 / max(float(np.hypot(*(centre - a))), 1e-6)
        b = b + (centre - b) * 0.6 / max(float(np.hypot(*(centre - b))), 1e-6)
        scene.hedges.append(
            Hedge(
                _as_points(np.array([a, b])),
                round(float(rng.uniform(1.0, 1.8)), 3),
                round(float(rng.uniform(0.7, 1.2)), 3),
            )
        )


def _plant(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> None:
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
    return _as_points(_quad(frame, -width / 2 + 1.2, width / 2 - 1.2, 2.0, min(depth - 3.0, 24.0)))


def _clear_lot(scene: _Scene, lot: Lot, site: tuple[Point, ...]) -> None:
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


def _start_construction(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> bool:
    if scene.house(lot.index) is not None or lot.index in scene.sites or not lot.vacant:
        return False
    _clear_lot(scene, lot, _site_polygon(lot))
    return True


def _start_teardown(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> bool:
    if scene.house(lot.index) is None or lot.index in scene.sites:
        return False
    _clear_lot(scene, lot, _site_polygon(lot))
    return True


def _finish_house(scene: _Scene, lot: Lot, rng: np.random.Generator, t: float) -> None:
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


Handler = Callable[[_Scene, Lot, np.random.Generator, float], Any]
#: (stream id, rate name, handler, what finishes it); the stream ids are fixed: they seed the events.
_KINDS: tuple[tuple[int, str, Handler], ...] = (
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
)
_STARTS_BUILDING = frozenset({11, 12})
_FINISH = 20  # stream of the "house finished" events
_FINISH_SITE = 21  # a site left by the flight condition's own change (ChangeSpec) being finished


def _apply_lot_events(scene: _Scene, years: int, content: ContentChangeModel) -> int:
    """Apply every lot event up to year ``years`` in time order; returns how many applied."""
    queue: list[tuple[float, int, int, int]] = []  # (time, lot, kind, k)
    for lot in list(scene.lots):
        for kind, rate_name, _handler in _KINDS:
            rng = _rng(scene.seed, kind, lot.index)
            for k, t in enumerate(arrival_times(rng, content.rate(getattr(content, rate_name)))):
                if t <= years:
                    queue.append((t, lot.index, kind, k))
        if lot.index in scene.sites:
            t_done = (
                float(_rng(scene.seed, _FINISH_SITE, lot.index).uniform(0.2, 1.0))
                * content.construction_years
            )
            if t_done <= years:
                queue.append((t_done, lot.index, _FINISH_SITE, -1))
    heapq.heapify(queue)
    handlers = {kind: handler for kind, _, handler in _KINDS}
    lot_by_index = {lot.index: i for i, lot in enumerate(scene.lots)}
    applied = 0
    while queue:
        t, lot_index, kind, k = heapq.heappop(queue)
        lot = scene.lots[lot_by_index[lot_index]]
        rng = _rng(scene.seed, kind, lot_index, k + 1)
        if kind == _FINISH_SITE:
            # The flight condition's own demolition: cleared, then built on like any site.
            _clear_lot(scene, lot, scene.sites[lot_index])
            _finish_house(scene, lot, rng, t)
        elif kind == _FINISH:
            _finish_house(scene, lot, rng, t)
        elif handlers[kind](scene, lot, rng, t) is not False and kind in _STARTS_BUILDING:
            done = t + content.construction_years * float(rng.uniform(0.7, 1.3))
            if done <= years:
                heapq.heappush(queue, (done, lot_index, _FINISH, 1000 + k))
        applied += 1
    return applied


def _grown_trees(scene: _Scene, years: int, content: ContentChangeModel) -> list[Tree]:
    """Trees ``years`` after the reference: grown by their age since then, culled by their hazard."""
    out = []
    removal = content.rate(content.tree_removal_per_year)
    for tree in scene.trees:
        rng = _rng(scene.seed, 30, tree.index)
        lifetime = float(rng.exponential(1.0)) / removal if removal > 0 else math.inf
        vigour = float(rng.uniform(0.6, 1.4)) * content.tree_growth_scale
        planted = scene.planted_at.get(tree.index, 0.0)
        if planted + lifetime <= years:
            continue
        age = years - planted
        radius_rate, height_rate, radius_cap, height_cap = _GROWTH.get(tree.species, (0.15, 0.3, 6.0, 16.0))
        radius = tree.radius_m + radius_rate * vigour * age
        height = tree.height_m + height_rate * vigour * age
        out.append(
            dataclasses.replace(
                tree,
                radius_m=round(min(max(radius_cap, tree.radius_m), radius), 3),
                height_m=round(min(max(height_cap, tree.height_m), height), 3),
            )
        )
    return out


def _turned_over_cars(scene: _Scene, years: int, content: ContentChangeModel) -> list[Car]:
    """Parked cars of a flight ``years`` later: a few still where they stood, every free slot refilled afresh."""
    stay = math.exp(-years / content.car_stay_years)
    blocked = [np.asarray(s) for s in (*scene.other_sites, *scene.sites.values())]

    def on_site(point: Point) -> bool:
        return any(_inside(p, point) for p in blocked)

    cars = [
        c
        for c in scene.base_cars
        if float(_rng(scene.seed, 40, c.index).random()) < stay and not on_site(c.center_m)
    ]
    taken = np.asarray([c.center_m for c in cars], dtype=np.float64).reshape(-1, 2)
    rng = _rng(scene.seed, 41, years)
    built_lots = {b.lot for b in scene.buildings if b.kind == "house"}
    next_car = max((c.index for c in scene.base_cars), default=-1) + 1 + 10000 * years
    spec = scene.spec
    for slot in scene.slots:
        draw = float(rng.random())
        if slot.lot >= 0 and slot.lot not in built_lots:
            continue
        p_fill = spec.street_parking_fraction if slot.lot < 0 else min(0.95, spec.cars_per_lot / 2.0)
        if draw >= p_fill or on_site(slot.center_m):
            continue
        if taken.size and float(np.min(np.hypot(*(taken - slot.center_m).T))) < 2.5:
            continue
        car = make_car(next_car, slot, np.random.default_rng(rng.integers(1 << 62)))
        next_car += 1
        cars.append(car)
        taken = np.vstack([taken, np.asarray(slot.center_m)[None, :]])
    return cars


def _street_patches(scene: _Scene, years: int, content: ContentChangeModel) -> None:
    """Asphalt repairs on the carriageways, accumulating over the years."""
    rate_per_m = content.rate(content.street_patches_per_km_year) / 1000.0
    patches = []
    for index, street in enumerate(scene.streets):
        pts = np.asarray(street.points_m)
        length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
        rng = _rng(scene.seed, 50, index)
        for k, t in enumerate(arrival_times(rng, rate_per_m * length)):
            if t > years:
                break
            draw = _rng(scene.seed, 51, index, k)
            j = int(draw.integers(0, len(pts)))
            corners = rect_corners(
                (float(pts[j, 0]), float(pts[j, 1])),
                float(draw.uniform(1.0, 5.0)),
                float(draw.uniform(0.6, 2.0)),
                float(draw.uniform(0, math.pi)),
            )
            patches.append(Paved(_as_points(corners), int(Material.ASPHALT_PATCH)))
    # Patches first: they only ever cover carriageway (see ``rasterize``).
    scene.paved = patches + scene.paved


def epoch_objects(
    spec: LayoutSpec,
    objects: LayoutObjects,
    years: int,
    model: EpochModel = DEFAULT_EPOCH_MODEL,
) -> LayoutObjects:
    """The objects of a layout ``years`` later (seeded by ``spec.seed``; see the module docstring)."""
    if years <= 0:
        return objects
    content = model.content
    scene = _Scene(spec, objects, spec.seed)
    applied = _apply_lot_events(scene, years, content)
    _street_patches(scene, years, content)
    changed = scene.objects(years, content)
    LOGGER.debug(
        "epoch +%dy of seed %d: %d lot events; %d -> %d buildings, %d -> %d trees, %d sites",
        years,
        spec.seed,
        applied,
        len(objects.buildings),
        len(changed.buildings),
        len(objects.trees),
        len(changed.trees),
        len(changed.construction_sites),
    )
    return changed


def epoch_layout(layout: Layout, years: int, model: EpochModel = DEFAULT_EPOCH_MODEL) -> Layout:
    """``layout`` ``years`` later, rasterised (cached on ``layout``: one epoch at a time).

    The lawns are mown anew for every epoch; everything else that is not changed keeps its
    look (crown outlines, shingle courses, ground texture).
    """
    if years <= 0:
        return layout
    key = f"epoch:{years}:{model.key()}"
    cache = layout._cache
    if key not in cache:
        # Memory, not speed, is the limit: one epoch at a time, and the epoch is what renders
        # from now on, so this layout's own render caches go too (as ``Layout.changed`` does).
        for old in [k for k in cache if k not in ("noise", "semantic") and not k.startswith("changed:")]:
            del cache[old]
        objects = epoch_objects(layout.spec, layout.objects, years, model)
        mowing = int(np.random.SeedSequence([layout.spec.seed, _STREAM, 60, years]).generate_state(1)[0])
        ground_noise, clump = layout._noise()
        content = model.content
        rng = _rng(layout.spec.seed, 70, years)
        crowns = _decorrelated(clump, math.exp(-years / content.crown_texture_years), 0.8 / layout.gsd_m, rng)
        epoch = rasterize(layout.spec, objects, noise=(ground_noise, crowns), mowing_seed=mowing)
        del crowns
        _weather_surfaces(epoch, years, content, rng)
        cache[key] = epoch
    return cache[key]  # type: ignore[no-any-return]


def _fresh_grain(shape: tuple[int, int], scale_px: float, rng: np.random.Generator) -> np.ndarray:
    """float32 [H, W] unit-std grain: per-pixel noise plus an octave of ``scale_px``."""
    grain = value_noise(shape, scale_px, rng)
    cv2.scaleAdd(rng.standard_normal(shape, dtype=np.float32), 0.8, grain, dst=grain)
    grain *= np.float32(1.0 / math.sqrt(1.0 + 0.8**2))
    return grain


def _decorrelated(field: np.ndarray, rho: float, scale_px: float, rng: np.random.Generator) -> np.ndarray:
    """int8 ``field`` (127 / 3 per std) mixed with fresh grain: correlation ``rho`` with the old one."""
    if rho >= 0.999:
        return field
    fresh = _fresh_grain(field.shape, scale_px, rng)
    fresh *= np.float32(math.sqrt(1.0 - rho * rho) * float(field[::7, ::7].std()))
    cv2.scaleAdd(field.astype(np.float32), rho, fresh, dst=fresh)
    np.clip(fresh, -127, 127, out=fresh)
    return fresh.astype(np.int8)


def _weather_surfaces(
    layout: Layout, years: int, content: ContentChangeModel, rng: np.random.Generator
) -> None:
    """Decorrelate the fine grain (under 0.5 m) of paving, roofs and lawns, in place.

    The coarse texture (stains and patterns of metres) stays; the fine grain of each surface
    keeps a correlation of ``exp(-years / its texture time)`` with the reference's.
    """
    rho = np.ones(256, dtype=np.float32)
    families = {
        content.paving_texture_years: (
            Material.ASPHALT,
            Material.ASPHALT_EDGE,
            Material.ASPHALT_PATCH,
            Material.ASPHALT_MINOR,
            Material.ASPHALT_PATCH_MINOR,
            Material.CURB,
            Material.SIDEWALK,
            Material.DRIVEWAY_CONCRETE,
            Material.DRIVEWAY_ASPHALT,
            Material.DRIVEWAY_UNCLEARED,
            Material.PATIO,
            Material.PAVERS,
            Material.POOL_DECK,
        ),
        content.roof_texture_years: (
            *range(int(Material.ROOF_0), int(Material.ROOF_TRIM_9) + 1),
            Material.SHED_ROOF,
        ),
        content.lawn_texture_years: (
            Material.GRASS,
            Material.GRASS_ROUGH,
            *range(int(Material.LAWN_0), int(Material.LAWN_5) + 1),
            Material.GARDEN_MULCH,
            Material.BARE_SOIL,
        ),
    }
    for years_e, materials in families.items():
        for material in materials:
            rho[int(material)] = math.exp(-years / years_e)
    detail = layout.ground_detail.astype(np.float32)
    coarse = cv2.GaussianBlur(detail, (0, 0), 0.25 / layout.gsd_m)
    fine = detail - coarse
    del detail
    keep = rho[layout.material]
    fresh = _fresh_grain(layout.shape, 0.35 / layout.gsd_m, rng)
    fresh *= np.float32(float(fine[::7, ::7].std()))
    fresh *= np.sqrt(np.maximum(0.0, 1.0 - keep * keep))
    fine *= keep
    del keep
    fine += fresh
    del fresh
    fine += coarse
    del coarse
    np.clip(fine, -127, 127, out=fine)
    layout.ground_detail[...] = fine.astype(np.int8)


@dataclasses.dataclass(frozen=True)
class EpochScene:
    """What an epoch is made of: its scene, the same ground as of today's rules, its acquisition.

    ``layout``: the layout ``epoch_years`` later (change and epoch applied); ``ground``: the
    condition at the acquisition's sun, with no change and no epoch left to apply (render it with
    ``render_ground(layout, ground, ...)``); ``acquisition``: how the orthophoto images it
    (:func:`~uasnav.world.procedural.acquisition.apply_acquisition`). A 3D scene takes ``layout``
    (and ``ground`` for the light) and leaves the acquisition out: lean, misregistration and
    camera response are an orthophoto's, its own camera makes the view.
    """

    layout: Layout
    ground: GroundCondition
    acquisition: Any  # acquisition.Acquisition (imported lazily: it imports this package's render)
    sun: Any  # uasnav.world.sun.SunPosition


def epoch_scene(
    layout: Layout, ground: GroundCondition, *, latitude_deg: float, model: EpochModel = DEFAULT_EPOCH_MODEL
) -> EpochScene:
    """The :class:`EpochScene` of ``ground`` (any ``epoch_years``; 0 gives today's flight layout)."""
    from uasnav.world.procedural.acquisition import acquisition_sun, draw_acquisition

    years = ground.epoch_years
    lay = epoch_layout(layout.changed(ground.change), years, model)
    acquisition = draw_acquisition(layout.spec.seed, years, model.acquisition)
    sun = acquisition_sun(ground.sun, acquisition, latitude_deg=latitude_deg)
    if years > 0:
        # The same ground at the acquisition's sun, with the change and the epoch already in ``lay``.
        ground = ground.replaced(
            sun=SunSpec(
                elevation_deg=round(sun.elevation_deg, 6), azimuth_deg=round(sun.azimuth_deg, 6) % 360.0
            ),
            change=ChangeSpec(),
            epoch_years=0,
        )
    return EpochScene(lay, ground, acquisition, sun)


def render_epoch(
    layout: Layout,
    ground: GroundCondition,
    *,
    latitude_deg: float,
    longitude_deg: float,
    model: EpochModel = DEFAULT_EPOCH_MODEL,
) -> np.ndarray:
    """RGB uint8 [H, W, 3] of ``ground`` (with ``epoch_years > 0``): the epoch's layout under its acquisition."""
    from uasnav.world.procedural.acquisition import apply_acquisition
    from uasnav.world.procedural.render import render_ground

    scene = epoch_scene(layout, ground, latitude_deg=latitude_deg, model=model)
    image = render_ground(scene.layout, scene.ground, latitude_deg=latitude_deg, longitude_deg=longitude_deg)
    return apply_acquisition(image, scene.layout, scene.acquisition, scene.sun)


__all__ = ["EpochScene", "arrival_times", "epoch_layout", "epoch_objects", "epoch_scene", "render_epoch"]
