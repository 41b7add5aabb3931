"""Parcels along the streets, and what is on them besides the buildings and trees.

Lots are laid out by walking along each side of each street with a seeded frontage, the lot
running back from the right-of-way edge along the street normals (so lots on curves are
wedge-shaped, as in real subdivisions). A coarse 0.5 m occupancy raster rejects lots that would
overlap streets or earlier lots; a rejected lot is first tried shallower.

Lot frame: origin at the middle of the frontage, ``u`` along the street, ``v`` into the lot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from uasnav.world.procedural.classes import Material
from uasnav.world.procedural.geometry import draw_polyline, fill_circle, polyline_frames, to_px_fixed
from uasnav.world.procedural.objects import Fence, Hedge, Lot, Paved, Point, Pool, Street
from uasnav.world.procedural.roads import CURB_M, row_half_width_m
from uasnav.world.procedural.spec import LayoutSpec

_OCC_GSD_M = 0.5


@dataclass(frozen=True)
class LotFrame:
    origin_m: Point
    eu: Point  # unit vector along the street
    ev: Point  # unit vector into the lot

    def world(self, u_m: float, v_m: float) -> Point:
        return (
            self.origin_m[0] + u_m * self.eu[0] + v_m * self.ev[0],
            self.origin_m[1] + u_m * self.eu[1] + v_m * self.ev[1],
        )

    def quad(self, u0: float, u1: float, v0: float, v1: float) -> tuple[Point, ...]:
        return (self.world(u0, v0), self.world(u1, v0), self.world(u1, v1), self.world(u0, v1))

    @property
    def angle_u_rad(self) -> float:
        return math.atan2(self.eu[1], self.eu[0])

    @property
    def angle_v_rad(self) -> float:
        return math.atan2(self.ev[1], self.ev[0])


def lot_frame(lot: Lot) -> LotFrame:
    eu = (math.cos(lot.angle_rad), math.sin(lot.angle_rad))
    return LotFrame(lot.front_m, eu, lot.depth_dir)


def lot_size_m(lot: Lot) -> tuple[float, float]:
    """(frontage width, depth) of a lot, measured on its polygon."""
    p = np.asarray(lot.polygon_m)
    return float(np.hypot(*(p[1] - p[0]))), float(np.hypot(*(p[3] - p[0])))


def _occupancy(spec: LayoutSpec, streets: tuple[Street, ...]) -> np.ndarray:
    shape = (math.ceil(spec.height_m / _OCC_GSD_M), math.ceil(spec.width_m / _OCC_GSD_M))
    occ = np.zeros(shape, dtype=np.uint8)
    for street in streets:
        # 0.75 m short of the right-of-way edge, so lots that start at the edge fit.
        half = row_half_width_m(street) - 0.75
        draw_polyline(occ, np.asarray(street.points_m), _OCC_GSD_M, 1, 2.0 * half)
        if street.bulb_radius_m > 0.0:
            fill_circle(
                occ,
                street.points_m[-1],
                street.bulb_radius_m + half - street.carriageway_m / 2,
                _OCC_GSD_M,
                1,
            )
    return occ


def _overlaps(occ: np.ndarray, polygon: np.ndarray) -> bool:
    px = to_px_fixed(polygon, _OCC_GSD_M)
    x0, y0 = np.maximum(px.min(axis=0) // 8 - 1, 0)
    x1, y1 = px.max(axis=0) // 8 + 2
    if x1 <= x0 or y1 <= y0 or x0 >= occ.shape[1] or y0 >= occ.shape[0]:
        return False
    window = occ[y0:y1, x0:x1]
    scratch = np.zeros_like(window)
    cv2.fillPoly(scratch, [px - np.array([x0 * 8, y0 * 8], dtype=np.int32)], 1, cv2.LINE_8, 3)
    return bool(np.any(scratch & window))


def generate_lots(spec: LayoutSpec, streets: tuple[Street, ...], rng: np.random.Generator) -> tuple[Lot, ...]:
    """Seeded lots along both sides of every street (cul-de-sacs first: they are tightest)."""
    occ = _occupancy(spec, streets)
    order = sorted(
        range(len(streets)), key=lambda i: {"culdesac": 0, "collector": 1, "local": 2}[streets[i].kind]
    )
    lots: list[Lot] = []
    fmin, fmax = spec.lot_frontage_m
    dmin, dmax = spec.lot_depth_m
    margin = 8.0
    for i in order:
        street = streets[i]
        row_half = row_half_width_m(street)
        paths: list[tuple[np.ndarray, tuple[float, ...], bool]] = [
            (np.asarray(street.points_m), (-1.0, 1.0), False)
        ]
        if street.bulb_radius_m > 0.0:
            # Lots fan out around the turning circle: walk its right-of-way edge.
            cx, cy = street.points_m[-1]
            px, py = street.points_m[-2]
            t0 = math.atan2(cy - py, cx - px)
            radius = street.bulb_radius_m + row_half - street.carriageway_m / 2.0
            ang = t0 - math.pi / 2 + np.linspace(-0.3, math.pi + 0.3, 80)
            circle = np.stack([cx + radius * np.cos(ang), cy + radius * np.sin(ang)], axis=1)
            paths.append((circle, (1.0,), True))
        for pts, sides, is_circle in paths:
            if len(pts) < 3:
                continue
            arc, _tangent, normal = polyline_frames(pts)
            offset = row_half
            if is_circle:
                centre = np.asarray(street.points_m[-1])
                out = pts - centre
                normal = out / np.hypot(out[:, 0], out[:, 1])[:, None]
                # Lot fronts are chords of the circle: start them a little out so they clear it.
                offset = 3.0
            for side in sides:
                s = float(rng.uniform(0.0, 6.0))
                while s < arc[-1]:
                    frontage = float(rng.uniform(fmin, fmax))
                    if is_circle:
                        frontage *= 0.85  # wedges widen behind the curb
                    s0, s1 = s, s + frontage
                    if s1 > arc[-1]:
                        break
                    p0, n0 = _point_normal(pts, arc, normal, s0)
                    p1, n1 = _point_normal(pts, arc, normal, s1)
                    placed = False
                    for depth in (
                        float(rng.uniform(dmin, dmax)),
                        0.8 * dmax,
                        0.65 * dmax,
                        dmin * 0.75,
                        dmin * 0.68,
                    ):
                        a = p0 + n0 * side * offset
                        b = p1 + n1 * side * offset
                        c = p1 + n1 * side * (offset + depth)
                        d = p0 + n0 * side * (offset + depth)
                        poly = np.array([a, b, c, d])
                        mid = 0.25 * poly.sum(axis=0)
                        if not (
                            -margin < mid[0] < spec.width_m + margin
                            and -margin < mid[1] < spec.height_m + margin
                        ):
                            break
                        # Test a slightly inset polygon: neighbours share their side lines.
                        centre = poly.mean(axis=0)
                        to_c = centre - poly
                        inset = (
                            poly + to_c * (0.6 / np.maximum(np.hypot(to_c[:, 0], to_c[:, 1]), 1e-6))[:, None]
                        )
                        if _overlaps(occ, inset):
                            continue
                        cv2.fillPoly(occ, [to_px_fixed(poly, _OCC_GSD_M)], 1, cv2.LINE_8, 3)
                        front = 0.5 * (a + b)
                        eu = (b - a) / max(float(np.hypot(*(b - a))), 1e-9)
                        into = 0.5 * (d + c) - front
                        ev = into / max(float(np.hypot(*into)), 1e-9)
                        # Make (eu, ev) an orthonormal frame (ev wins: houses face the street).
                        eu = (
                            np.array([ev[1], -ev[0]])
                            if float(np.dot(eu, [ev[1], -ev[0]])) > 0
                            else np.array([-ev[1], ev[0]])
                        )
                        lots.append(
                            Lot(
                                index=len(lots),
                                polygon_m=tuple((round(float(x), 3), round(float(y), 3)) for x, y in poly),
                                lawn_variant=int(rng.integers(0, 6)),
                                vacant=bool(rng.random() < spec.vacant_lot_fraction),
                                front_m=(round(float(front[0]), 3), round(float(front[1]), 3)),
                                angle_rad=round(math.atan2(eu[1], eu[0]), 6),
                                depth_dir=(round(float(ev[0]), 6), round(float(ev[1]), 6)),
                                street=i,
                            )
                        )
                        placed = True
                        break
                    s = s1 if placed else s + 3.0
    return tuple(lots)


def _point_normal(
    pts: np.ndarray, arc: np.ndarray, normal: np.ndarray, s: float
) -> tuple[np.ndarray, np.ndarray]:
    x = np.interp(s, arc, pts[:, 0])
    y = np.interp(s, arc, pts[:, 1])
    nx = np.interp(s, arc, normal[:, 0])
    ny = np.interp(s, arc, normal[:, 1])
    n = np.array([nx, ny])
    return np.array([x, y]), n / max(float(np.hypot(nx, ny)), 1e-9)


@dataclass(frozen=True)
class HousePlan:
    """Where the house sits in its lot (lot frame), so the yard can be laid out around it."""

    u0: float
    u1: float
    v_front: float
    v_back: float
    garage_u0: float
    garage_u1: float
    garage_v_front: float


def yard_objects(
    lot: Lot,
    plan: HousePlan | None,
    street: Street,
    spec: LayoutSpec,
    rng: np.random.Generator,
) -> tuple[list[Paved], list[Pool], list[Fence], list[Hedge], list[tuple[Point, float]]]:
    """Driveway, walkway, patio, beds, pool, fences, hedges and shrubs of one lot.

    Returns (paved, pools, fences, hedges, shrubs as (centre, radius)).
    """
    frame = lot_frame(lot)
    width, depth = lot_size_m(lot)
    half_w = width / 2.0
    paved: list[Paved] = []
    pools: list[Pool] = []
    fences: list[Fence] = []
    hedges: list[Hedge] = []
    shrubs: list[tuple[Point, float]] = []
    # Curb line and boulevard edges measured back from the lot front.
    v_curb = -(row_half_width_m(street) - street.carriageway_m / 2.0) + 0.05
    v_boulevard = -(row_half_width_m(street) - street.carriageway_m / 2.0 - CURB_M - 2.0)
    if plan is not None:
        drive = Material.DRIVEWAY_CONCRETE
        roll = rng.random()
        if roll < 0.25:
            drive = Material.DRIVEWAY_ASPHALT
        elif roll < 0.45:
            drive = Material.DRIVEWAY_UNCLEARED
        g0, g1 = plan.garage_u0 + 0.2, plan.garage_u1 - 0.2
        paved.append(Paved(frame.quad(g0 - 0.5, g1 + 0.5, v_curb, v_boulevard + 0.02), int(drive), lot.index))
        paved.append(Paved(frame.quad(g0, g1, -0.25, plan.garage_v_front + 0.05), int(drive), lot.index))
        # Front walk from the door: to the driveway or straight to the sidewalk.
        door_u = 0.5 * (plan.u0 + plan.u1)
        if rng.random() < 0.5:
            paved.append(
                Paved(
                    frame.quad(door_u - 0.6, door_u + 0.6, -0.25, plan.v_front),
                    int(Material.SIDEWALK),
                    lot.index,
                )
            )
        else:
            v_walk = plan.v_front - 1.6
            lo, hi = sorted((door_u, 0.5 * (g0 + g1)))
            paved.append(
                Paved(
                    frame.quad(door_u - 0.6, door_u + 0.6, v_walk, plan.v_front),
                    int(Material.SIDEWALK),
                    lot.index,
                )
            )
            paved.append(
                Paved(frame.quad(lo, hi, v_walk - 0.6, v_walk + 0.6), int(Material.SIDEWALK), lot.index)
            )
        # Mulch bed along the front with shrubs.
        bed_u0, bed_u1 = plan.u0, plan.u1
        if plan.garage_u0 >= plan.u1 - 0.1:
            bed_u1 = min(bed_u1, plan.garage_u0)
        elif plan.garage_u1 <= plan.u0 + 0.1:
            bed_u0 = max(bed_u0, plan.garage_u1)
        bed_depth = float(rng.uniform(1.0, 2.0))
        paved.append(
            Paved(
                frame.quad(bed_u0, bed_u1, plan.v_front - bed_depth, plan.v_front),
                int(Material.GARDEN_MULCH),
                lot.index,
            )
        )
        for u in np.arange(bed_u0 + 0.8, bed_u1 - 0.5, float(rng.uniform(1.2, 2.2))):
            if rng.random() < 0.75:
                shrubs.append(
                    (frame.world(float(u), plan.v_front - bed_depth / 2), float(rng.uniform(0.4, 0.8)))
                )
        # Patio behind the house.
        back_room = depth - plan.v_back
        if back_room > 6.0:
            patio_d = float(rng.uniform(2.5, min(5.0, back_room - 3.0)))
            pu0 = float(rng.uniform(plan.u0, 0.5 * (plan.u0 + plan.u1)))
            pu1 = min(plan.u1, pu0 + float(rng.uniform(3.5, 7.0)))
            paved.append(
                Paved(
                    frame.quad(pu0, pu1, plan.v_back - 0.1, plan.v_back + patio_d),
                    int(rng.choice([Material.PATIO, Material.PAVERS])),
                    lot.index,
                )
            )
            # A pool where the back yard is deep enough.
            if back_room > 14.0 and rng.random() < spec.pool_fraction * 1.6:
                pl = float(rng.uniform(3.2, 5.0))
                pw = float(rng.uniform(1.8, 2.6))
                cu = float(rng.uniform(-half_w + pl + 2.0, half_w - pl - 2.0)) if half_w > pl + 2.5 else 0.0
                cv = plan.v_back + patio_d + 1.2 + pw + 1.0
                cv = min(cv, depth - pw - 2.2)
                center = frame.world(cu, cv)
                angle = frame.angle_u_rad
                deck = 1.0
                paved.append(
                    Paved(
                        frame.quad(cu - pl - deck, cu + pl + deck, cv - pw - deck, cv + pw + deck),
                        int(Material.POOL_DECK),
                        lot.index,
                    )
                )
                pools.append(
                    Pool(center, pl, pw, angle, "kidney" if rng.random() < 0.3 else "rect", lot.index)
                )
    # Fences around the back yard (shared lines between neighbours are drawn twice, harmlessly).
    if rng.random() < 0.65:
        p = np.asarray(lot.polygon_m)
        t0 = float(np.clip(((plan.v_back if plan else depth * 0.5) + 0.5) / depth, 0.2, 0.9))
        fr = p[1] + t0 * (p[2] - p[1])
        fl = p[0] + t0 * (p[3] - p[0])
        inset = 0.15
        pts = np.array([fr, p[2], p[3], fl])
        centre = p.mean(axis=0)
        pts = pts + (centre - pts) * (inset / np.maximum(np.hypot(*(centre - pts).T), 1e-6))[:, None]
        mat = Material.FENCE_WOOD if rng.random() < 0.6 else Material.FENCE_VINYL
        fences.append(
            Fence(tuple((float(x), float(y)) for x, y in pts), float(rng.uniform(1.2, 1.9)), int(mat))
        )
    elif rng.random() < 0.4:
        # A hedge along one side boundary instead.
        p = np.asarray(lot.polygon_m)
        a, b = (p[0], p[3]) if rng.random() < 0.5 else (p[1], p[2])
        centre = p.mean(axis=0)
        a = a + (centre - a) * 0.6 / max(float(np.hypot(*(centre - a))), 1e-6)
        b = b + (centre - b) * 0.6 / max(float(np.hypot(*(centre - b))), 1e-6)
        hedges.append(
            Hedge(
                ((float(a[0]), float(a[1])), (float(b[0]), float(b[1]))),
                float(rng.uniform(1.2, 2.2)),
                float(rng.uniform(0.8, 1.4)),
            )
        )
    return paved, pools, fences, hedges, shrubs


__all__ = ["HousePlan", "LotFrame", "generate_lots", "lot_frame", "lot_size_m", "yard_objects"]
