"""Parked cars: parking slots (driveways and curbs), seeded occupancy, and their rasters."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from uasnav.world.procedural.classes import Material, car_material
from uasnav.world.procedural.geometry import bbox_px, pixel_grid, rect_corners
from uasnav.world.procedural.lots import HousePlan, lot_frame
from uasnav.world.procedural.objects import Car, Lot, ParkingSlot, Point, Street
from uasnav.world.procedural.roads import PARKING_STRIP_M

#: Paint popularity (white, black, silver, grey, red, blue, dark green, beige).
_PAINT_WEIGHTS = np.array([0.25, 0.18, 0.17, 0.14, 0.09, 0.1, 0.04, 0.03])


def driveway_slots(lot: Lot, plan: HousePlan) -> list[ParkingSlot]:
    frame = lot_frame(lot)
    width = plan.garage_u1 - plan.garage_u0
    centres = [0.5 * (plan.garage_u0 + plan.garage_u1)]
    if width > 5.0:
        centres = [plan.garage_u0 + width * 0.27, plan.garage_u1 - width * 0.27]
    v = plan.garage_v_front - 3.3
    return [ParkingSlot(frame.world(u, v), frame.angle_v_rad, lot.index) for u in centres if v > 2.6]


def street_slots(
    streets: tuple[Street, ...], avoid_m: list[Point], rng: np.random.Generator
) -> list[ParkingSlot]:
    """Curbside slots in the parking strip, clear of driveway aprons and junctions."""
    slots: list[ParkingSlot] = []
    avoid = np.asarray(avoid_m, dtype=np.float64).reshape(-1, 2)
    others = [np.asarray(s.points_m) for s in streets]
    for i, street in enumerate(streets):
        pts = np.asarray(street.points_m)
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        offset = street.carriageway_m / 2.0 - PARKING_STRIP_M / 2.0 - 0.05
        for side in (-1.0, 1.0):
            s = float(rng.uniform(0.0, 4.0))
            while s < arc[-1]:
                j = int(np.clip(np.searchsorted(arc, s), 1, len(arc) - 1))
                t = pts[j] - pts[j - 1]
                t /= max(float(np.hypot(*t)), 1e-9)
                p = np.array([np.interp(s, arc, pts[:, 0]), np.interp(s, arc, pts[:, 1])])
                p = p + np.array([-t[1], t[0]]) * side * offset
                s += 6.8
                if avoid.size and np.min(np.hypot(*(avoid - p).T)) < 5.0:
                    continue
                if any(
                    k != i and np.min(np.hypot(*(o - p).T)) < streets[k].carriageway_m / 2 + 8.0
                    for k, o in enumerate(others)
                ):
                    continue
                heading = math.atan2(t[1], t[0]) + (0.0 if side > 0 else math.pi)
                slots.append(ParkingSlot((float(p[0]), float(p[1])), heading, -1))
    return slots


#: How far along its slot a parked car stands from the slot's centre (m, uniform +-): drivers pull
#: in more or less deep, and a curb space is a car length and a half.
PARK_SPREAD_M = 0.8
#: A car parked on another day never stands within this (m, along the slot) of where the map's
#: car stood in the same slot: the same car is never parked to the decimetre where it stood.
REPARK_MIN_M = 0.5
_MAP_PARKING_STREAM = 44


def map_park_offset_m(seed: int, slot_index: int) -> float:
    """Where along slot ``slot_index`` (m from its centre) the map's car stands (seeded per slot)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, _MAP_PARKING_STREAM, slot_index]))
    return float(rng.uniform(-PARK_SPREAD_M, PARK_SPREAD_M))


def map_car_spots_m(seed: int, map_slots: Sequence[ParkingSlot]) -> np.ndarray:
    """float64 [N, 2]: where the map's car of each of the map's slots stands (or would stand)."""
    spots = np.zeros((len(map_slots), 2))
    for k, slot in enumerate(map_slots):
        along = map_park_offset_m(seed, k)
        spots[k] = (
            slot.center_m[0] + along * math.cos(slot.angle_rad),
            slot.center_m[1] + along * math.sin(slot.angle_rad),
        )
    return spots


def repark_offset_m(slot: ParkingSlot, rng: np.random.Generator, map_spots_m: np.ndarray) -> float:
    """Where along ``slot`` a car stands on another day than the map's: a fresh draw, moved at least
    :data:`REPARK_MIN_M` along the slot away from every spot a map's car stood at on its axis
    (``map_car_spots_m``; a slot laid out again where an old one was is the same place)."""
    offset = float(rng.uniform(-PARK_SPREAD_M, PARK_SPREAD_M))
    centre = np.asarray(slot.center_m)
    axis = np.array([math.cos(slot.angle_rad), math.sin(slot.angle_rad)])
    rel = map_spots_m - centre
    along = rel @ axis
    across = rel @ np.array([-axis[1], axis[0]])
    near = np.abs(across) < 1.0
    spots = np.sort(along[near & (np.abs(along) < PARK_SPREAD_M + 2.0 * REPARK_MIN_M)])
    for _ in range(3):  # a push past one spot may land on the next
        close = spots[np.abs(spots - offset) < REPARK_MIN_M]
        if close.size == 0:
            break
        spot = float(close[0])
        offset = spot + (REPARK_MIN_M if offset >= spot else -REPARK_MIN_M) * 1.001
    return offset


def make_car(index: int, slot: ParkingSlot, rng: np.random.Generator, *, along_m: float = 0.0) -> Car:
    """A car in ``slot``, ``along_m`` from its centre along the slot (a little off it across)."""
    paint = int(rng.choice(len(_PAINT_WEIGHTS), p=_PAINT_WEIGHTS / _PAINT_WEIGHTS.sum()))
    big = rng.random() < 0.35  # SUVs and pickups
    length = float(rng.uniform(4.9, 5.6) if big else rng.uniform(4.3, 4.9))
    width = float(rng.uniform(1.9, 2.05) if big else rng.uniform(1.75, 1.9))
    # Cars stand a little off the slot's axis and angle, and may face either way on driveways.
    flip = math.pi if (slot.lot >= 0 and rng.random() < 0.3) else 0.0
    angle = slot.angle_rad + flip + float(rng.normal(0.0, 0.03))
    across = float(np.clip(rng.normal(0.0, 0.08), -0.2, 0.2))
    axis = (math.cos(slot.angle_rad), math.sin(slot.angle_rad))
    return Car(
        index=index,
        center_m=(
            round(slot.center_m[0] + along_m * axis[0] - across * axis[1], 3),
            round(slot.center_m[1] + along_m * axis[1] + across * axis[0], 3),
        ),
        angle_rad=round(angle, 6),
        length_m=round(length, 3),
        width_m=round(width, 3),
        paint=paint,
        height_m=round(1.9 if big else 1.45, 3),
    )


def rasterize_cars(
    cars: tuple[Car, ...], material: np.ndarray, height_m: np.ndarray, normal_xy: np.ndarray, gsd_m: float
) -> None:
    """Draw car bodies (rounded boxes), windscreens and rear windows; height and normals."""
    shape = material.shape
    for car in cars:
        corners = rect_corners(car.center_m, car.length_m / 2, car.width_m / 2, car.angle_rad)
        bbox = bbox_px(corners, gsd_m, shape, pad_m=gsd_m)
        if bbox is None:
            continue
        r0, r1, c0, c1 = bbox
        x, y = pixel_grid(bbox, gsd_m)
        c, s = math.cos(car.angle_rad), math.sin(car.angle_rad)
        dx = x - np.float32(car.center_m[0])
        dy = y - np.float32(car.center_m[1])
        u = (dx * c + dy * s) / (car.length_m / 2)
        v = (-dx * s + dy * c) / (car.width_m / 2)
        # Superellipse outline: boxy with rounded corners.
        inside = (np.abs(u) ** 6 + np.abs(v) ** 4) <= 1.0
        if not np.any(inside):
            continue
        mat = material[r0:r1, c0:c1]
        mat[inside] = car_material(car.paint)
        glass = inside & (np.abs(v) < 0.78) & (((u > 0.12) & (u < 0.42)) | ((u < -0.38) & (u > -0.62)))
        mat[glass] = Material.CAR_GLASS
        # Body height: a rounded profile, the cabin higher.
        profile = np.clip(1.0 - 0.55 * np.abs(v) ** 3, 0.0, 1.0)
        cabin = (u > -0.6) & (u < 0.42)
        h = np.where(cabin, car.height_m, 0.75 * car.height_m) * profile
        current = height_m[r0:r1, c0:c1]
        write = inside & (h > current)
        current[write] = h[write]
        # Sides of the body lean away from the centre line.
        nv = np.clip(v * 0.6, -0.7, 0.7)
        nxy = normal_xy[r0:r1, c0:c1]
        nxy[..., 0][write] = np.round((-s * nv) * 127)[write].astype(np.int8)
        nxy[..., 1][write] = np.round((c * nv) * 127)[write].astype(np.int8)


def car_footprint(car: Car) -> np.ndarray:
    return rect_corners(car.center_m, car.length_m / 2, car.width_m / 2, car.angle_rad)


__all__ = [
    "PARK_SPREAD_M",
    "REPARK_MIN_M",
    "car_footprint",
    "driveway_slots",
    "make_car",
    "map_car_spots_m",
    "map_park_offset_m",
    "rasterize_cars",
    "repark_offset_m",
    "street_slots",
]
