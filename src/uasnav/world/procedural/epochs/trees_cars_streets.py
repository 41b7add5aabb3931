"""What the years do outside lot events: trees grow and are cut, shrubs grow and hedges are trimmed,
parked cars turn over, streets are patched.

* Trees: every tree grows at its species' rate times a per-tree vigour, levelling off at its
  species' size, from its planting (year 0 for the reference's trees), and is removed at a
  hazard per year (an exponential lifetime).
* Cars: another day, so every parked car moved or gone: every slot is refilled afresh (none on
  a construction site), and a car in a slot the map's car stood in stands elsewhere along it
  (``cars.repark_offset_m``).
* Streets: asphalt repairs on the carriageways, a Poisson process per street in kilometres and
  years, accumulating.

Trees, cars and streets are seeded by their own indices (streams 30, 40-41, 50-51 of
``events.epoch_rng``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from uasnav.world.procedural.cars import make_car, map_car_spots_m, repark_offset_m
from uasnav.world.procedural.classes import Material
from uasnav.world.procedural.epoch_model import ContentChangeModel
from uasnav.world.procedural.epochs.changing_scene import ChangingScene, as_points, inside
from uasnav.world.procedural.epochs.events import arrival_times, epoch_rng
from uasnav.world.procedural.objects import Car, Hedge, Paved, Point, Tree
from uasnav.world.procedural.roads import street_patch_corners

#: Growth per year of crown radius and top height (m), and the sizes they level off at (m).
_GROWTH: dict[str, tuple[float, float, float, float]] = {
    "maple": (0.22, 0.35, 7.5, 18.0),
    "oak": (0.18, 0.3, 9.0, 22.0),
    "birch": (0.12, 0.3, 4.0, 14.0),
    "ornamental": (0.08, 0.15, 3.5, 8.0),
    "spruce": (0.09, 0.3, 4.5, 20.0),
}


def grown_trees(scene: ChangingScene, years: int, content: ContentChangeModel) -> list[Tree]:
    """Trees ``years`` after the reference: grown by their age since then, culled by their hazard."""
    out = []
    removal = content.rate(content.tree_removal_per_year)
    for tree in scene.trees:
        rng = epoch_rng(scene.seed, 30, tree.index)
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


def _hedge_key(hedge: Hedge) -> int:
    """A hedge's identity over the years: a hash of where it stands (lists are reordered by changes)."""
    x, y = round(hedge.points_m[0][0] * 100.0), round(hedge.points_m[0][1] * 100.0)
    return ((x * 73856093) ^ (y * 19349663)) & 0x7FFFFFFF


def grown_hedges(scene: ChangingScene, years: int, content: ContentChangeModel) -> None:
    """Shrubs grow and hedges are trimmed anew, in place: another size and outline every epoch.

    A shrub's crown grows by ``0.06 m`` a year times its vigour (up to 1.3 m across its radius)
    unless it was cut back this season (two in five are: to 0.8-1.0 of its first size); a hedge
    is trimmed to 0.85-1.2 of its width and 0.9-1.15 of its height, whichever its owner did.
    """
    out = []
    for hedge in scene.hedges:
        key = _hedge_key(hedge)
        rng = epoch_rng(scene.seed, 45, key, years)
        vigour = float(epoch_rng(scene.seed, 44, key).uniform(0.5, 1.5)) * content.tree_growth_scale
        if hedge.points_m[0] == hedge.points_m[-1]:
            radius = hedge.width_m / 2.0
            if float(rng.random()) < 0.4:
                radius *= float(rng.uniform(0.8, 1.0))
            else:
                radius = min(1.3, radius + 0.06 * vigour * years)
            height = min(2.2, hedge.height_m * (1.0 + 0.05 * years * vigour))
            out.append(dataclasses.replace(hedge, width_m=round(2.0 * radius, 3), height_m=round(height, 3)))
        else:
            out.append(
                dataclasses.replace(
                    hedge,
                    width_m=round(hedge.width_m * float(rng.uniform(0.85, 1.2)), 3),
                    height_m=round(hedge.height_m * float(rng.uniform(0.9, 1.15)), 3),
                )
            )
    scene.hedges = out


def turned_over_cars(
    scene: ChangingScene, years: int, content: ContentChangeModel, moved_fraction: float = 1.0
) -> list[Car]:
    """Parked cars of a flight ``years`` later: another day, every slot refilled afresh and no car
    where the map's stood (``moved_fraction`` 1; below 1, that share of the cars before it stays)."""
    blocked = [np.asarray(s) for s in (*scene.other_sites, *scene.sites.values())]

    def on_site(point: Point) -> bool:
        return any(inside(p, point) for p in blocked)

    cars: list[Car] = [
        c
        for c in scene.base_cars
        if float(epoch_rng(scene.seed, 40, c.index).random()) >= moved_fraction and not on_site(c.center_m)
    ]
    taken = np.asarray([c.center_m for c in cars], dtype=np.float64).reshape(-1, 2)
    rng = epoch_rng(scene.seed, 41, years)
    built_lots = {b.lot for b in scene.buildings if b.kind == "house"}
    next_car = max((c.index for c in scene.base_cars), default=-1) + 1 + 10000 * years
    spec = scene.spec
    # The map's slots are the first of the scene's (changes only add slots after them).
    spots = map_car_spots_m(scene.seed, scene.slots[: scene.map_slot_count])
    for slot in scene.slots:
        draw = float(rng.random())
        if slot.lot >= 0 and slot.lot not in built_lots:
            continue
        p_fill = spec.street_parking_fraction if slot.lot < 0 else min(0.95, spec.cars_per_lot / 2.0)
        if draw >= p_fill or on_site(slot.center_m):
            continue
        if taken.size and float(np.min(np.hypot(*(taken - slot.center_m).T))) < 2.5:
            continue
        car_rng = np.random.default_rng(rng.integers(1 << 62))
        car = make_car(next_car, slot, car_rng, along_m=repark_offset_m(slot, car_rng, spots))
        next_car += 1
        cars.append(car)
        taken = np.vstack([taken, np.asarray(slot.center_m)[None, :]])
    return cars


def patch_streets(scene: ChangingScene, years: int, content: ContentChangeModel) -> None:
    """Asphalt repairs on the carriageways, accumulating over the years."""
    rate_per_m = content.rate(content.street_patches_per_km_year) / 1000.0
    patches = []
    for index, street in enumerate(scene.streets):
        pts = np.asarray(street.points_m)
        length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
        rng = epoch_rng(scene.seed, 50, index)
        for k, t in enumerate(arrival_times(rng, rate_per_m * length)):
            if t > years:
                break
            corners = street_patch_corners(pts, epoch_rng(scene.seed, 51, index, k), (1.0, 5.0), (0.6, 2.0))
            patches.append(Paved(as_points(corners), int(Material.ASPHALT_PATCH)))
    # Patches first: they only ever cover carriageway (see ``rasterize``).
    scene.paved = patches + scene.paved
