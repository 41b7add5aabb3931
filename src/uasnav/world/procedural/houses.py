"""Houses, garages and sheds: seeded footprints (L-shapes, attached garages) and pitched roofs.

A building is a union of rectangular roof parts. Each part is a gable (ridge along its length)
or a hip roof; the roof surface height over a part is analytic, and where parts overlap the
higher surface wins, so valleys of L-shaped roofs come out of the union by themselves. The
rasteriser writes the surface height and its slope (for facet shading) per pixel.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from uasnav.world.procedural.classes import Material, roof_material, roof_repair_material
from uasnav.world.procedural.geometry import bbox_px, fill_polygon, pixel_grid, rect_corners
from uasnav.world.procedural.lots import HousePlan, lot_frame, lot_size_m
from uasnav.world.procedural.objects import Building, Lot, Point, RoofPart

ROOF_SHADING_GAIN = 1.5

#: Roof colours (indices into the ROOF_* materials) by how common they are in Ohio suburbs.
_ROOF_COLOUR_WEIGHTS = np.array([0.22, 0.16, 0.14, 0.12, 0.1, 0.08, 0.07, 0.05, 0.04, 0.02])


def _part(
    frame_world: Point, angle: float, half_len: float, half_wid: float, eave: float, pitch: float, kind: str
) -> RoofPart:
    if kind == "hip" and half_len < half_wid:
        # A hip roof's ridge runs along the longer side.
        half_len, half_wid, angle = half_wid, half_len, angle + math.pi / 2
    ridge = eave + (half_wid * pitch if kind != "flat" else 0.0)
    return RoofPart(
        center_m=(round(frame_world[0], 3), round(frame_world[1], 3)),
        half_length_m=round(half_len, 3),
        half_width_m=round(half_wid, 3),
        angle_rad=round(angle, 6),
        eave_m=round(eave, 3),
        ridge_m=round(ridge, 3),
        kind=kind,  # type: ignore[arg-type]
    )


def generate_house(
    lot: Lot, first_index: int, rng: np.random.Generator
) -> tuple[list[Building], HousePlan | None]:
    """House (+ attached garage, optional wing) and maybe a shed on ``lot``; seeded."""
    frame = lot_frame(lot)
    width, depth = lot_size_m(lot)
    half_w = width / 2.0
    side_gap = 1.6
    garage_w = 6.4 if rng.random() < 0.75 else 3.8
    garage_d = float(rng.uniform(6.2, 7.2))
    avail = width - 2 * side_gap - garage_w
    if avail < 6.5 or depth < 20.0:
        return [], None
    house_w = float(min(avail, rng.uniform(9.0, 15.5)))
    house_d = float(rng.uniform(8.0, max(8.5, min(12.5, depth * 0.35))))
    setback = float(rng.uniform(6.0, max(6.5, min(10.5, depth * 0.3))))
    garage_left = bool(rng.random() < 0.5)
    # Centre the house+garage block in the lot with a little jitter.
    block_w = house_w + garage_w
    u_start = -block_w / 2.0 + float(rng.uniform(-1.0, 1.0)) * max(0.0, half_w - side_gap - block_w / 2.0)
    if garage_left:
        gu0, gu1 = u_start, u_start + garage_w
        hu0, hu1 = gu1, gu1 + house_w
    else:
        hu0, hu1 = u_start, u_start + house_w
        gu0, gu1 = hu1, hu1 + garage_w
    garage_front = setback - float(rng.choice([0.0, rng.uniform(0.5, 3.0)]))
    storeys = 2 if rng.random() < 0.55 else 1
    eave = 2.9 if storeys == 1 else 5.6
    eave += float(rng.uniform(-0.2, 0.3))
    pitch = float(rng.uniform(0.38, 0.72))  # rise over run (21-36 deg)
    angle_u = frame.angle_u_rad
    angle_v = frame.angle_v_rad
    parts: list[RoofPart] = []
    hip = rng.random() < 0.35
    front_gable_house = house_d > house_w * 0.95
    center = frame.world(0.5 * (hu0 + hu1), setback + house_d / 2.0)
    if front_gable_house:
        parts.append(_part(center, angle_v, house_d / 2, house_w / 2, eave, pitch, "hip" if hip else "gable"))
    else:
        parts.append(_part(center, angle_u, house_w / 2, house_d / 2, eave, pitch, "hip" if hip else "gable"))
    v_back = setback + house_d
    # L-shape: a wing behind the house on the side away from the garage.
    if rng.random() < 0.5:
        wing_w = float(rng.uniform(4.5, min(8.0, house_w * 0.7)))
        wing_d = float(rng.uniform(4.0, 7.5))
        if wing_d + v_back < depth - 6.0:
            wu0, wu1 = (hu1 - wing_w, hu1) if garage_left else (hu0, hu0 + wing_w)
            wc = frame.world(0.5 * (wu0 + wu1), v_back + wing_d / 2.0 - 0.5)
            wing_pitch = pitch * float(rng.uniform(0.85, 1.05))
            parts.append(
                _part(
                    wc,
                    angle_v,
                    wing_d / 2 + 0.5,
                    wing_w / 2,
                    eave - (0.0 if storeys == 1 else 2.5 * (rng.random() < 0.5)),
                    wing_pitch,
                    "hip" if hip else "gable",
                )
            )
            v_back += wing_d
    # A front gable bump (porch / bay) on many houses.
    if rng.random() < 0.35 and house_w > 9.0:
        bw = float(rng.uniform(3.0, 5.0))
        bu = float(rng.uniform(hu0 + bw / 2 + 0.5, hu1 - bw / 2 - 0.5))
        bd = float(rng.uniform(1.5, 3.0))
        bc = frame.world(bu, setback - bd / 2 + 1.0)
        parts.append(_part(bc, angle_v, bd / 2 + 1.0, bw / 2, min(eave, 3.0), pitch, "gable"))
    # The garage: lower, ridge either way.
    g_center = frame.world(0.5 * (gu0 + gu1), garage_front + garage_d / 2.0)
    g_pitch = pitch * float(rng.uniform(0.8, 1.0))
    if rng.random() < 0.5:
        parts.append(
            _part(g_center, angle_u, garage_w / 2, garage_d / 2, 2.7, g_pitch, "hip" if hip else "gable")
        )
    else:
        parts.append(_part(g_center, angle_v, garage_d / 2, garage_w / 2, 2.7, g_pitch, "gable"))
    colour = int(rng.choice(len(_ROOF_COLOUR_WEIGHTS), p=_ROOF_COLOUR_WEIGHTS / _ROOF_COLOUR_WEIGHTS.sum()))
    vents = tuple(
        frame.world(
            float(rng.uniform(hu0 + 1.5, hu1 - 1.5)), setback + house_d * float(rng.uniform(0.2, 0.8))
        )
        for _ in range(int(rng.integers(0, 4)))
    )
    panels: tuple[tuple[Point, ...], ...] = ()
    main = parts[0]
    if rng.random() < 0.1 and main.kind == "gable":
        panels = solar_panels(main)
    buildings = [Building(first_index, lot.index, "house", tuple(parts), colour, vents, panels)]
    plan = HousePlan(hu0, hu1, setback, v_back, gu0, gu1, garage_front)
    # A garden shed in a back corner.
    if rng.random() < 0.35 and depth - v_back > 8.0:
        su = float(rng.choice([-1.0, 1.0])) * (half_w - 3.0)
        sv = depth - 2.8
        sc = frame.world(su, sv)
        sl, sw = float(rng.uniform(1.2, 1.8)), float(rng.uniform(1.0, 1.4))
        shed = RoofPart(sc, sl, sw, round(angle_u, 6), 2.0, round(2.0 + sw * 0.5, 3), "gable")
        buildings.append(Building(first_index + 1, lot.index, "shed", (shed,), 0))
    return buildings, plan


def solar_panels(main: RoofPart) -> tuple[tuple[Point, ...], ...]:
    """An array of solar panels on the facet of a gable roof part that faces south-ish (+y)."""
    c, s = math.cos(main.angle_rad), math.sin(main.angle_rad)
    across = np.array([-s, c])
    sign = 1.0 if across[1] > 0 else -1.0
    cx, cy = main.center_m
    pc = np.array([cx, cy]) + across * sign * main.half_width_m * 0.5
    corners = rect_corners(
        (float(pc[0]), float(pc[1])), main.half_length_m * 0.6, main.half_width_m * 0.32, main.angle_rad
    )
    return (tuple((float(x), float(y)) for x, y in corners),)


def footprint_polygons(building: Building) -> list[np.ndarray]:
    """Corners [4, 2] (metres) of each part of a building."""
    return [rect_corners(p.center_m, p.half_length_m, p.half_width_m, p.angle_rad) for p in building.parts]


def shingle_texture(seed: int) -> np.ndarray:
    """float32 [256, 256] tileable texture in (along-eave, up-slope) cells: shingle courses.

    Rows are shingle courses (strong row-to-row change, dark gaps between courses); within a
    row, tabs vary in tone. Sampled at 0.9 m per cell along the eaves and 0.25 m up the slope.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 41]))
    tabs = rng.standard_normal((256, 256)).astype(np.float32)
    courses = rng.standard_normal((256, 1)).astype(np.float32) * 0.8
    texture = 0.6 * tabs + courses
    texture[::4, :] -= 1.2  # the shadowed lower edge of every fourth row: visible course lines
    # Blur a wrapped copy so the texture stays tileable (cv2 blurs cannot wrap borders).
    padded = np.pad(texture, 4, mode="wrap")
    return np.ascontiguousarray(cv2.GaussianBlur(padded, (0, 0), 0.6)[4:-4, 4:-4])


def rasterize_buildings(
    buildings: tuple[Building, ...],
    material: np.ndarray,
    height_m: np.ndarray,
    normal_xy: np.ndarray,
    detail: np.ndarray,
    gsd_m: float,
    seed: int,
) -> None:
    """Draw roofs in place: material ids, surface height [H, W], int8 normals [H, W, 2] and
    int8 texture detail [H, W] (shingle courses parallel to the eaves).

    ``normal_xy`` holds the (x east, y south) components of the unit surface normal * 127.
    """
    shape = material.shape
    shingles = shingle_texture(seed)
    for building in buildings:
        for part in building.parts:
            corners = rect_corners(part.center_m, part.half_length_m, part.half_width_m, part.angle_rad)
            bbox = bbox_px(corners, gsd_m, shape, pad_m=gsd_m)
            if bbox is None:
                continue
            r0, r1, c0, c1 = bbox
            x, y = pixel_grid(bbox, gsd_m)
            c, s = math.cos(part.angle_rad), math.sin(part.angle_rad)
            dx = x - np.float32(part.center_m[0])
            dy = y - np.float32(part.center_m[1])
            u = dx * c + dy * s
            v = -dx * s + dy * c
            a, b = part.half_length_m, part.half_width_m
            inside = (np.abs(u) <= a) & (np.abs(v) <= b)
            rise = part.ridge_m - part.eave_m
            tan_p = rise / b if b > 0 else 0.0
            dist_v = b - np.abs(v)
            if part.kind == "hip":
                dist_u = a - np.abs(u)
                along = dist_u < dist_v
                dist = np.where(along, dist_u, dist_v)
            else:
                along = np.zeros_like(inside)
                dist = dist_v
            h = part.eave_m + np.minimum(dist, b) * tan_p
            # Gradient of h in (x, y): d/dv = -sign(v) tan_p; d/du = -sign(u) tan_p on hip ends.
            gu = np.where(along, -np.sign(u) * tan_p, 0.0)
            gv = np.where(along, 0.0, -np.sign(v) * tan_p)
            gx = gu * c - gv * s
            gy = gu * s + gv * c
            current = height_m[r0:r1, c0:c1]
            write = inside & (h > current)
            if not np.any(write):
                continue
            # Shade facets as if 1.5x steeper: shingles reflect anisotropically, and aerial
            # photographs show facets further apart than a Lambert surface of the true pitch.
            gx = gx * ROOF_SHADING_GAIN
            gy = gy * ROOF_SHADING_GAIN
            norm = np.sqrt(1.0 + gx * gx + gy * gy)
            current[write] = h[write]
            nxy = normal_xy[r0:r1, c0:c1]
            nxy[..., 0][write] = np.round(-gx / norm * 127.0)[write].astype(np.int8)
            nxy[..., 1][write] = np.round(-gy / norm * 127.0)[write].astype(np.int8)
            # Shingle courses run along the eaves: sample the texture at (along, up-slope).
            # (On a hip end the eave runs across the part, so the courses do too.)
            eave_coord = np.where(along, v, u)
            offset = float(building.index * 37 % 256)
            map_x = (eave_coord * np.float32(1.0 / 0.9) + np.float32(offset)).astype(np.float32)
            map_y = (dist * np.float32(1.0 / 0.25) + np.float32(offset * 0.5)).astype(np.float32)
            sample = cv2.remap(shingles, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
            window = detail[r0:r1, c0:c1]
            mixed = window[write].astype(np.float32) * 0.5 + sample[write] * 28.0
            window[write] = np.clip(mixed, -127, 127).astype(np.int8)
            mat = material[r0:r1, c0:c1]
            if building.kind == "shed":
                mat[write] = Material.SHED_ROOF
            else:
                # Ridge caps and eaves in the trim colour of the same roof; a hip roof also has
                # caps along its ridge and its four hips (where two facets meet: dist_u == dist_v).
                trim = (dist < 0.18) | (np.minimum(dist_v, a - np.abs(u)) < 0.12)
                if part.kind == "hip":
                    trim |= (np.abs(dist_u - dist_v) < 0.2) | ((np.abs(v) < 0.12) & ~along)
                if part.kind == "gable":
                    trim = (dist_v > b - 0.14) | (dist_v < 0.12) | (a - np.abs(u) < 0.12)
                mat[write] = roof_material(building.roof_colour)
                mat[write & trim] = roof_material(building.roof_colour, trim=True)
        if building.kind == "house":
            for vent in building.vents_m:
                fill_polygon(
                    material,
                    rect_corners(vent, 0.25, 0.25, building.parts[0].angle_rad),
                    gsd_m,
                    int(Material.ROOF_VENT),
                )
            for patch in building.roof_patches:
                fill_polygon(material, np.asarray(patch), gsd_m, roof_repair_material(building.roof_colour))
            for panel in building.solar_panels:
                fill_polygon(material, np.asarray(panel), gsd_m, int(Material.SOLAR_PANEL))
                _panel_grid(material, np.asarray(panel), gsd_m)


def _panel_grid(material: np.ndarray, quad: np.ndarray, gsd_m: float) -> None:
    """Thin frame lines between solar modules (about 1 m x 1.7 m)."""
    a, b, _, d = quad
    along = b - a
    across = d - a
    n_along = max(1, int(np.hypot(*along) / 1.05))
    for k in range(1, n_along):
        p = a + along * k / n_along
        pts = np.array([p, p + across])
        cv2.polylines(
            material,
            [np.round((pts / gsd_m - 0.5) * 8).astype(np.int32)],
            False,
            int(Material.ROOF_VENT),
            1,
            cv2.LINE_8,
            3,
        )


__all__ = ["footprint_polygons", "generate_house", "rasterize_buildings", "solar_panels"]
