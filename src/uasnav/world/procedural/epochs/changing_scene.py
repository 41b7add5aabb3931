"""The objects of a layout while the years' events change them (``ChangingScene``).

Mutable lists of every kind of object, the per-lot look-ups the changes ask (the house, the
shed, the house's extent in the lot frame, what a new footprint would overlap) and the small
geometry the changes share (point in polygon, convex overlap, grown outlines, lot-frame
rectangles). :meth:`ChangingScene.objects` freezes the result back into
:class:`~uasnav.world.procedural.objects.LayoutObjects`.
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from uasnav.world.procedural.geometry import rect_corners, to_px_fixed
from uasnav.world.procedural.lots import LotFrame, lot_frame
from uasnav.world.procedural.objects import (
    Building,
    Car,
    Clutter,
    Court,
    Fence,
    Hedge,
    LayoutObjects,
    Lot,
    Point,
    Tree,
)
from uasnav.world.procedural.spec import LayoutSpec

_LOT_RASTER_GSD_M = 0.5


def inside(polygon: np.ndarray, point: Point) -> bool:
    """Whether ``point`` lies in ``polygon`` [N, 2] or on its edge."""
    return bool(cv2.pointPolygonTest(polygon.astype(np.float32).reshape(-1, 1, 2), point, False) >= 0)


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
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
class LotPlan:
    """A lot's house in the lot frame (u along the street, v into the lot), from its roof parts."""

    u0: float
    u1: float
    v0: float
    v1: float


class ChangingScene:
    """Mutable object lists of a layout while the epoch's events are applied.

    Besides the layout's own lists: ``sites`` (lot -> the site polygon of a construction under
    way on it), ``other_sites`` (sites on no vacant lot, kept as they are), ``planted_at`` (tree
    index -> the year it was planted; the reference's trees are absent: year 0) and
    ``base_cars`` (the reference's cars, which ``trees_cars_streets`` turns over).
    """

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
        self.map_slot_count = len(self.slots)  # the map's own slots (the changes append theirs)
        self.base_cars = list(objects.cars)
        self.courts: list[Court] = list(objects.courts)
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

    def plan(self, lot: Lot) -> LotPlan | None:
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
        return LotPlan(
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
        if not all(inside(polygon, (float(x), float(y))) for x, y in quad):
            return False
        others = self.footprints(lot.index, house=house, pools=pools)
        return not any(convex_overlap(quad, other) for other in others)

    def clear_trees(self, quad: np.ndarray, margin_m: float = 0.8) -> None:
        """Remove trees whose trunk stands within ``margin_m`` of ``quad`` (cleared for building)."""
        grown = grown_polygon(quad, margin_m)
        keep = []
        for tree in self.trees:
            if inside(grown, tree.center_m):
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

    def court(self, lot: int) -> Court | None:
        return next((c for c in self.courts if c.lot == lot), None)

    def objects(self, trees: list[Tree], cars: list[Car], clutter: tuple[Clutter, ...] = ()) -> LayoutObjects:
        """The changed objects, with the epoch's ``trees``, ``cars`` (``trees_cars_streets``) and clutter."""
        return LayoutObjects(
            streets=self.streets,
            lots=tuple(self.lots),
            buildings=tuple(self.buildings),
            paved=tuple(self.paved),
            pools=tuple(self.pools),
            fences=tuple(self.fences),
            hedges=tuple(self.hedges),
            trees=tuple(trees),
            cars=tuple(cars),
            parking_slots=tuple(self.slots),
            construction_sites=tuple(self.other_sites) + tuple(self.sites[k] for k in sorted(self.sites)),
            clutter=clutter,
            courts=tuple(self.courts),
        )


def _mid(points: tuple[Point, ...]) -> Point:
    p = np.asarray(points, dtype=np.float64)
    return (float(p[:, 0].mean()), float(p[:, 1].mean()))


def grown_polygon(polygon: np.ndarray, margin_m: float) -> np.ndarray:
    """``polygon`` [N, 2] with every corner moved ``margin_m`` away from its centroid."""
    centre = polygon.mean(axis=0)
    out = polygon - centre
    out *= (1.0 + margin_m / np.maximum(np.hypot(out[:, 0], out[:, 1]), 1e-6))[:, None]
    return out + centre


def lot_quad(frame: LotFrame, u0: float, u1: float, v0: float, v1: float) -> np.ndarray:
    """The rectangle ``u0..u1`` x ``v0..v1`` of a lot frame, as corners [4, 2] in metres."""
    return np.asarray(frame.quad(u0, u1, v0, v1), dtype=np.float64)


def rounded(point: Point) -> Point:
    """A point rounded as the layout's records are (mm)."""
    return (round(point[0], 3), round(point[1], 3))


def as_points(quad: np.ndarray) -> tuple[Point, ...]:
    """Corners [N, 2] as the rounded point tuples of the layout's records (mm)."""
    return tuple((round(float(x), 3), round(float(y), 3)) for x, y in quad)
