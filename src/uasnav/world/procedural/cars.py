"""Parked cars: parking slots (driveways and curbs), seeded occupancy, and their rasters."""

from __future__ import annotations

import math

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


def make_car(index: int, slot: ParkingSlot, rng: np.random.Generator) -> Car:
    paint = int(rng.choice(len(_PAINT_WEIGHTS), p=_PAINT_WEIGHTS / _PAINT_WEIGHTS.sum()))
    big = rng.random() < 0.35  # SUVs and pickups
    length = float(rng.uniform(4.9, 5.6) if big else rng.uniform(4.3, 4.9))
    width = float(rng.uniform(1.9, 2.05) if big else rng.uniform(1.75, 1.9))
    # Cars stand a little off the slot centre and angle, and may face either way on driveways.
    flip = math.pi if (slot.lot >= 0 and rng.random() < 0.3) else 0.0
    angle = slot.angle_rad + flip + float(rng.normal(0.0, 0.03))
    jitter = rng.normal(0.0, 0.15, 2)
    return Car(
        index=index,
        center_m=(
            round(slot.center_m[0] + float(jitter[0]), 3),
            round(slot.center_m[1] + float(jitter[1]), 3),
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


__all__ = ["car_footprint", "driveway_slots", "make_car", "rasterize_cars", "street_slots"]
