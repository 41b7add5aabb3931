"""Garden clutter: what stands in a yard, at the curb or on a roof one day and not the next.

Every acquisition is a day of its own (the map's, a flight's, another year's orthophoto), and
at a drone's scale its small things are the ones that change most: a trampoline moved for
mowing, a patio set put out or away, wheelie bins at the curb on collection day. Drawn lot by
lot for the houses of a layout, seeded by the layout seed, the day and the lot
(``SeedSequence([seed, 1500, day, lot])``), with the rates of
:class:`~uasnav.world.procedural.epoch_model.DayModel`:

* **trampolines** (3.7-4.3 m across: a black mat on a coloured pad ring): owned by a fraction of
  the houses for spells of ``ownership_years``, and stood somewhere else in the back yard
  every day;
* **patio sets** on a patio or deck (a table, chairs round it, an open umbrella over some), or a
  few chairs on the lawn; **loungers** beside a pool;
* **play equipment** (a slide or playhouse);
* **wheelie bins**, by the garage, or at the curb beside the driveway on collection day;
* **blue tarps** over a damaged part of a roof (rare).

Everything is a disc or a rectangle with a height (:class:`~uasnav.world.procedural.objects.Clutter`),
rasterised with a flat top into the surface rasters (:func:`rasterize_clutter`) and casting a
shadow (``shadows``). Cars are the other day-to-day change (``cars.repark_offset_m``).
"""

from __future__ import annotations

import math

import numpy as np

from uasnav.world.procedural.classes import (
    N_BIN_COLOURS,
    N_FURNITURE_COLOURS,
    N_PAD_COLOURS,
    N_PLAY_COLOURS,
    N_UMBRELLA_COLOURS,
    Material,
)
from uasnav.world.procedural.epoch_model import DayModel
from uasnav.world.procedural.geometry import fill_circle, fill_polygon, rect_corners
from uasnav.world.procedural.lots import LotFrame, lot_frame, lot_size_m
from uasnav.world.procedural.objects import Building, Clutter, LayoutObjects, Lot, Point

DAY_STREAM = 1500
#: Height of the flat top of each kind (m): what the rasters and the shadows see.
HEIGHT_M: dict[str, float] = {
    "trampoline": 0.9,
    "table": 0.74,
    "chair": 0.85,
    "umbrella": 2.3,
    "lounger": 0.4,
    "bin": 1.05,
    "play": 1.5,
    "tarp": 0.0,
}
_DISCS = frozenset({"trampoline", "umbrella"})
_PATIO_MATERIALS = frozenset({int(Material.PATIO), int(Material.PAVERS), int(Material.POOL_DECK)})
_DRIVEWAY_MATERIALS = frozenset(
    {
        int(Material.DRIVEWAY_CONCRETE),
        int(Material.DRIVEWAY_ASPHALT),
        int(Material.DRIVEWAY_UNCLEARED),
        int(Material.PAVERS),
    }
)


def day_rng(seed: int, day: int, lot: int) -> np.random.Generator:
    """The random stream of one lot on one day."""
    return np.random.default_rng(np.random.SeedSequence([seed, DAY_STREAM, day, lot]))


def draw_clutter(
    seed: int, objects: LayoutObjects, day: int, years: float, model: DayModel
) -> tuple[Clutter, ...]:
    """The clutter of every house on day ``day``, ``years`` after the map (seeded; see the module docstring)."""
    out: list[Clutter] = []
    for lot in objects.lots:
        house = next((b for b in objects.buildings if b.lot == lot.index and b.kind == "house"), None)
        if house is None:
            continue
        out.extend(_lot_clutter(seed, lot, house, objects, day, years, model))
    return tuple(out)


class _Yard:
    """A lot in its own frame: the house's extent and what a new thing must keep clear of."""

    def __init__(self, lot: Lot, house: Building, objects: LayoutObjects) -> None:
        self.lot = lot
        self.frame: LotFrame = lot_frame(lot)
        self.width_m, self.depth_m = lot_size_m(lot)
        origin = np.asarray(self.frame.origin_m)
        self._axes = np.array([self.frame.eu, self.frame.ev])
        corners = np.concatenate(
            [rect_corners(p.center_m, p.half_length_m, p.half_width_m, p.angle_rad) for p in house.parts]
        )
        uv = (corners - origin) @ self._axes.T
        self.u0, self.u1 = float(uv[:, 0].min()), float(uv[:, 0].max())
        self.v0, self.v1 = float(uv[:, 1].min()), float(uv[:, 1].max())
        # Obstacles as discs (centre, radius): sheds, pools with their decks, tree trunks.
        self.obstacles: list[tuple[np.ndarray, float]] = []
        for b in objects.buildings:
            if b.lot == lot.index and b is not house:
                for p in b.parts:
                    self.obstacles.append(
                        (np.asarray(p.center_m), math.hypot(p.half_length_m, p.half_width_m) + 0.4)
                    )
        for pool in objects.pools:
            if pool.lot == lot.index:
                radius = math.hypot(pool.half_length_m + 1.0, pool.half_width_m + 1.0)
                self.obstacles.append((np.asarray(pool.center_m), radius))
        polygon = np.asarray(lot.polygon_m)
        lo, hi = polygon.min(axis=0) - 3.0, polygon.max(axis=0) + 3.0
        for tree in objects.trees:
            c = np.asarray(tree.center_m)
            if np.all(c >= lo) and np.all(c <= hi):
                self.obstacles.append((c, 0.9))
        self.paved = [p for p in objects.paved if p.lot == lot.index]

    def uv(self, point: Point) -> tuple[float, float]:
        d = (np.asarray(point) - np.asarray(self.frame.origin_m)) @ self._axes.T
        return float(d[0]), float(d[1])

    def clear(self, point: Point, radius_m: float) -> bool:
        p = np.asarray(point)
        return all(float(np.hypot(*(p - c))) > r + radius_m for c, r in self.obstacles)

    def back_yard_spot(self, rng: np.random.Generator, radius_m: float) -> Point | None:
        """A free point of the back yard with ``radius_m`` of room around it (None: no room)."""
        half_u = self.width_m / 2.0 - 1.0 - radius_m
        v_lo, v_hi = self.v1 + 1.0 + radius_m, self.depth_m - 1.0 - radius_m
        if half_u <= 0.0 or v_hi <= v_lo:
            return None
        for _attempt in range(8):
            point = self.frame.world(float(rng.uniform(-half_u, half_u)), float(rng.uniform(v_lo, v_hi)))
            if self.clear(point, radius_m):
                return point
        return None


def _thing(
    kind: str, centre: Point, angle: float, half_l: float, half_w: float, colour: int, lot: int
) -> Clutter:
    return Clutter(
        kind,  # type: ignore[arg-type]
        (round(centre[0], 3), round(centre[1], 3)),
        round(angle, 6),
        round(half_l, 3),
        round(half_w, 3),
        HEIGHT_M[kind],
        colour,
        lot,
    )


def _lot_clutter(
    seed: int, lot: Lot, house: Building, objects: LayoutObjects, day: int, years: float, model: DayModel
) -> list[Clutter]:
    rng = day_rng(seed, day, lot.index)
    yard = _Yard(lot, house, objects)
    frame = yard.frame
    things: list[Clutter] = []
    # A trampoline: owned for spells of years (the same spell for every day in it), placed anew each day.
    spell = math.floor(years / model.ownership_years)
    owner = np.random.default_rng(np.random.SeedSequence([seed, DAY_STREAM, 1_000_000 + spell, lot.index]))
    if float(owner.random()) < model.trampoline_fraction:
        radius = float(owner.uniform(1.85, 2.15))
        colour = int(owner.integers(0, N_PAD_COLOURS))
        spot = yard.back_yard_spot(rng, radius)
        if spot is not None:
            things.append(_thing("trampoline", spot, 0.0, radius, radius, colour, lot.index))
            yard.obstacles.append((np.asarray(spot), radius))
    # A patio set on the patio or deck, else perhaps chairs on the lawn.
    patios = [p for p in yard.paved if p.material in _PATIO_MATERIALS]
    furniture = int(rng.integers(0, N_FURNITURE_COLOURS))
    if patios and float(rng.random()) < model.patio_set_fraction:
        patio = patios[int(rng.integers(0, len(patios)))]
        centre = np.asarray(patio.polygon_m).mean(axis=0) + rng.uniform(-0.6, 0.6, 2)
        things.extend(
            _patio_set(rng, (float(centre[0]), float(centre[1])), frame.angle_u_rad, furniture, lot.index)
        )
        if float(rng.random()) < model.umbrella_fraction:
            colour = int(rng.integers(0, N_UMBRELLA_COLOURS))
            r = float(rng.uniform(1.1, 1.45))
            things.append(
                _thing("umbrella", (float(centre[0]), float(centre[1])), 0.0, r, r, colour, lot.index)
            )
    elif float(rng.random()) < model.lawn_chairs_fraction:
        spot = yard.back_yard_spot(rng, 1.2)
        if spot is not None:
            for _ in range(int(rng.integers(2, 4))):
                a = float(rng.uniform(0.0, 2.0 * math.pi))
                p = (spot[0] + 0.9 * math.cos(a), spot[1] + 0.9 * math.sin(a))
                things.append(_thing("chair", p, a, 0.3, 0.28, furniture, lot.index))
    # Loungers by the pool.
    for pool in (p for p in objects.pools if p.lot == lot.index):
        if float(rng.random()) >= model.lounger_fraction:
            continue
        c, s = math.cos(pool.angle_rad), math.sin(pool.angle_rad)
        side = float(rng.choice([-1.0, 1.0]))
        for k in range(int(rng.integers(1, 4))):
            t = (k - 1) * 1.0 + float(rng.uniform(-0.2, 0.2))
            d = pool.half_width_m + 0.55
            p = (pool.center_m[0] + c * t - s * side * d, pool.center_m[1] + s * t + c * side * d)
            things.append(
                _thing("lounger", p, pool.angle_rad + math.pi / 2, 0.95, 0.33, furniture, lot.index)
            )
    # Play equipment.
    if float(rng.random()) < model.play_fraction:
        spot = yard.back_yard_spot(rng, 1.0)
        if spot is not None:
            colour = int(rng.integers(0, N_PLAY_COLOURS))
            angle = float(rng.uniform(0.0, math.pi))
            things.append(
                _thing(
                    "play",
                    spot,
                    angle,
                    float(rng.uniform(0.6, 1.0)),
                    float(rng.uniform(0.5, 0.7)),
                    colour,
                    lot.index,
                )
            )
    # Wheelie bins: at the curb beside the driveway on collection day, else by the garage.
    drive = _driveway_uv(yard)
    if drive is not None and model.bins_per_house > 0:
        u0, u1, v_front = drive
        at_curb = float(rng.random()) < model.bins_at_curb_fraction
        side = float(rng.choice([-1.0, 1.0]))
        u_edge = (u1 + 0.55) if side > 0 else (u0 - 0.55)
        v = 0.6 if at_curb else max(0.8, v_front - 0.7)
        for k in range(model.bins_per_house):
            p = frame.world(u_edge + side * 0.8 * k, v + float(rng.uniform(-0.1, 0.1)))
            colour = int(rng.integers(0, N_BIN_COLOURS))
            angle = frame.angle_u_rad + float(rng.normal(0.0, 0.15))
            things.append(_thing("bin", p, angle, 0.36, 0.31, colour, lot.index))
    # A tarp over part of the main roof.
    if float(rng.random()) < model.tarp_fraction:
        part = house.parts[0]
        c, s = math.cos(part.angle_rad), math.sin(part.angle_rad)
        side = float(rng.choice([-1.0, 1.0]))
        along = float(rng.uniform(-0.4, 0.4)) * part.half_length_m
        across = side * 0.5 * part.half_width_m
        p = (part.center_m[0] + c * along - s * across, part.center_m[1] + s * along + c * across)
        things.append(
            _thing("tarp", p, part.angle_rad, 0.3 * part.half_length_m, 0.4 * part.half_width_m, 0, lot.index)
        )
    return things


def _patio_set(rng: np.random.Generator, centre: Point, angle: float, colour: int, lot: int) -> list[Clutter]:
    """A table with two to six chairs round it."""
    round_table = float(rng.random()) < 0.5  # a round table is a disc: equal half sizes
    half = float(rng.uniform(0.45, 0.6))
    things = [_thing("table", centre, angle, half, half if round_table else half * 0.65, colour, lot)]
    chairs = int(rng.integers(2, 7))
    start = float(rng.uniform(0.0, 2.0 * math.pi))
    for k in range(chairs):
        a = start + 2.0 * math.pi * k / chairs
        r = half + 0.45
        p = (centre[0] + r * math.cos(a), centre[1] + r * math.sin(a))
        things.append(_thing("chair", p, a, 0.28, 0.26, colour, lot))
    return things


def _driveway_uv(yard: _Yard) -> tuple[float, float, float] | None:
    """(u0, u1, far end v) of the lot's driveway in its frame (the paved strip that reaches the street)."""
    best = None
    for paved in yard.paved:
        if paved.material not in _DRIVEWAY_MATERIALS:
            continue
        uv = np.array([yard.uv(p) for p in paved.polygon_m])
        if uv[:, 1].min() > 0.5 or uv[:, 1].max() < 3.0:
            continue  # the apron across the boulevard, or not reaching the street
        extent = (float(uv[:, 0].min()), float(uv[:, 0].max()), float(uv[:, 1].max()))
        if best is None or extent[2] > best[2]:
            best = extent
    return best


def clutter_material(item: Clutter) -> int:
    """The material of an item's top (a trampoline's pad ring: see :func:`rasterize_clutter`)."""
    base = {
        "trampoline": Material.TRAMPOLINE_PAD_0,
        "table": Material.FURNITURE_0,
        "chair": Material.FURNITURE_0,
        "lounger": Material.FURNITURE_0,
        "umbrella": Material.UMBRELLA_0,
        "bin": Material.BIN_0,
        "play": Material.PLAY_0,
        "tarp": Material.TARP,
    }[item.kind]
    size = {
        "trampoline": N_PAD_COLOURS,
        "table": N_FURNITURE_COLOURS,
        "chair": N_FURNITURE_COLOURS,
        "lounger": N_FURNITURE_COLOURS,
        "umbrella": N_UMBRELLA_COLOURS,
        "bin": N_BIN_COLOURS,
        "play": N_PLAY_COLOURS,
        "tarp": 1,
    }[item.kind]
    return int(base) + item.colour % size


def outline_m(item: Clutter) -> np.ndarray:
    """float64 [N, 2] outline of an item's top (a 16-gon for discs), layout metres."""
    if item.kind in _DISCS or (item.kind == "table" and item.half_length_m == item.half_width_m):
        angles = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=1) * item.half_length_m
        return ring + np.asarray(item.center_m)
    return rect_corners(item.center_m, item.half_length_m, item.half_width_m, item.angle_rad)


def rasterize_clutter(
    clutter: tuple[Clutter, ...],
    material: np.ndarray,
    height_m: np.ndarray,
    normal_xy: np.ndarray,
    gsd_m: float,
) -> None:
    """Draw each item's top in place: material, height (flat, or a shallow cone for an umbrella), normals."""
    for item in clutter:
        mat = clutter_material(item)
        if item.kind == "tarp":
            fill_polygon(material, outline_m(item), gsd_m, mat)  # on the roof: the roof's height stays
            continue
        if item.kind == "trampoline":
            fill_circle(material, item.center_m, item.half_length_m, gsd_m, mat)
            fill_circle(
                material, item.center_m, item.half_length_m * 0.8, gsd_m, int(Material.TRAMPOLINE_MAT)
            )
            fill_circle(height_m, item.center_m, item.half_length_m, gsd_m, item.height_m)
            continue
        outline = outline_m(item)
        fill_polygon(material, outline, gsd_m, mat)
        fill_polygon(height_m, outline, gsd_m, item.height_m)
        if item.kind == "umbrella":
            # A shallow cone: the canopy's sides face out, so the sun lights one side.
            _cone_normals(normal_xy, item, gsd_m)


def _cone_normals(normal_xy: np.ndarray, item: Clutter, gsd_m: float) -> None:
    r = item.half_length_m
    c0 = max(0, int((item.center_m[0] - r) / gsd_m))
    c1 = min(normal_xy.shape[1], int((item.center_m[0] + r) / gsd_m) + 2)
    r0 = max(0, int((item.center_m[1] - r) / gsd_m))
    r1 = min(normal_xy.shape[0], int((item.center_m[1] + r) / gsd_m) + 2)
    if r0 >= r1 or c0 >= c1:
        return
    x = (np.arange(c0, c1, dtype=np.float32) + 0.5) * gsd_m - item.center_m[0]
    y = (np.arange(r0, r1, dtype=np.float32) + 0.5) * gsd_m - item.center_m[1]
    dx, dy = np.meshgrid(x, y)
    dist = np.hypot(dx, dy)
    inside = dist < r
    slope = 0.35  # the canopy drops 0.35 m per metre out from the pole
    norm = math.sqrt(1.0 + slope * slope)
    with np.errstate(invalid="ignore", divide="ignore"):
        nx = np.where(dist > 1e-6, dx / dist, 0.0) * (slope / norm)
        ny = np.where(dist > 1e-6, dy / dist, 0.0) * (slope / norm)
    window = normal_xy[r0:r1, c0:c1]
    window[..., 0][inside] = np.round(nx * 127.0)[inside].astype(np.int8)
    window[..., 1][inside] = np.round(ny * 127.0)[inside].astype(np.int8)


__all__ = [
    "DAY_STREAM",
    "HEIGHT_M",
    "clutter_material",
    "day_rng",
    "draw_clutter",
    "outline_m",
    "rasterize_clutter",
]
