"""The street network: curved east-west streets, straight-ish cross streets, a cul-de-sac.

Cross-section of every street (distances from the centreline, ``c`` = half the carriageway):
asphalt lanes to ``c - 2.2`` m, a parking strip to ``c``, curb to ``c + 0.25``, a grass
boulevard (street trees) to ``c + 2.25``, a 1.5 m sidewalk to ``c + 3.75``; lots start at
``c + 4.0`` (the right-of-way edge).
"""

from __future__ import annotations

import math

import numpy as np

from uasnav.world.procedural.classes import Material, lawn_material
from uasnav.world.procedural.geometry import (
    draw_polyline,
    fill_circle,
    polyline_frames,
    rect_corners,
    sample_polyline,
    segment_intersections,
)
from uasnav.world.procedural.objects import Street
from uasnav.world.procedural.spec import LayoutSpec

CURB_M = 0.25
BOULEVARD_M = 2.0
SIDEWALK_M = 1.5
PARKING_STRIP_M = 2.2
RIGHT_OF_WAY_EXTRA_M = CURB_M + BOULEVARD_M + SIDEWALK_M + 0.25
_PRIORITY = {"collector": 2, "local": 1, "culdesac": 0}


def row_half_width_m(street: Street) -> float:
    """Distance from the centreline to the right-of-way edge (where lots start)."""
    return street.carriageway_m / 2.0 + RIGHT_OF_WAY_EXTRA_M


def _wavy(
    rng: np.random.Generator, start: float, stop: float, base: float, amplitude: float, horizontal: bool
) -> np.ndarray:
    """Polyline [N, 2] sampled every 2 m: a sum of two sines around ``base``."""
    t = np.arange(start, stop + 2.0, 2.0)
    wavelength = rng.uniform(280.0, 520.0)
    phase = rng.uniform(0.0, 2 * math.pi)
    offset = amplitude * np.sin(2 * math.pi * t / wavelength + phase)
    offset += 0.35 * amplitude * np.sin(2 * math.pi * t / (0.43 * wavelength) + 2.1 * phase)
    other = base + offset
    return np.stack([t, other], axis=1) if horizontal else np.stack([other, t], axis=1)


def generate_streets(spec: LayoutSpec, rng: np.random.Generator) -> tuple[Street, ...]:
    """Seeded street network covering the layout (with streets running off its edges)."""
    w, h = spec.width_m, spec.height_m
    curv = spec.street_curvature
    streets: list[Street] = []
    # East-west streets: spacing with jitter, the middle one is the wider collector.
    n_ew = max(1, round(h / spec.street_spacing_m))
    ys = (np.arange(n_ew) + 0.5) * (h / n_ew) + rng.uniform(-6.0, 6.0, n_ew)
    collector = n_ew // 2
    for k, y in enumerate(ys):
        amplitude = curv * rng.uniform(3.0, 13.0)
        pts = _wavy(rng, -20.0, w + 20.0, float(y), amplitude, horizontal=True)
        kind = "collector" if k == collector and n_ew >= 3 else "local"
        streets.append(Street(_as_points(pts), 11.0 if kind == "collector" else 9.0, kind))  # type: ignore[arg-type]
    # Cross streets: some run the whole height, others stop at an east-west street (T junctions).
    n_ns = max(1, round(w / spec.cross_street_spacing_m))
    xs = (np.arange(n_ns) + 0.5) * (w / n_ns) + rng.uniform(-15.0, 15.0, n_ns)
    for x in xs:
        y0, y1 = -20.0, h + 20.0
        if n_ew >= 2 and rng.random() < 0.5:
            # Stop at the second east-west street from one end: a T junction.
            if rng.random() < 0.5:
                y0 = float(ys[1]) - 1.0
            else:
                y1 = float(ys[-2]) + 1.0
        amplitude = curv * rng.uniform(1.0, 6.0)
        pts = _wavy(rng, y0, y1, float(x), amplitude, horizontal=False)
        streets.append(Street(_as_points(pts), 9.0, "local"))
    # A cul-de-sac off one east-west street, into the block between it and the next one.
    if n_ew >= 2:
        k = int(rng.integers(0, n_ew - 1))
        base_street = np.asarray(streets[k].points_m)
        # Midway along the widest gap between cross streets keeps it clear of them.
        edges = np.sort(np.concatenate([[0.0, w], xs]))
        widest = int(np.argmax(np.diff(edges)))
        x_mid = float(0.5 * (edges[widest] + edges[widest + 1]) + rng.uniform(-5.0, 5.0))
        y_start = float(np.interp(x_mid, base_street[:, 0], base_street[:, 1]))
        gap = float(ys[k + 1] - ys[k])
        length = max(20.0, 0.36 * gap)
        t = np.arange(0.0, length + 1.0, 2.0)
        bend = curv * rng.uniform(-6.0, 6.0) * np.sin(np.pi * t / max(length, 1.0) / 2.0)
        pts = np.stack([x_mid + bend, y_start + t], axis=1)
        streets.append(Street(_as_points(pts), 8.0, "culdesac", bulb_radius_m=11.5))
    return tuple(streets)


def _as_points(pts: np.ndarray) -> tuple[tuple[float, float], ...]:
    return tuple((round(float(x), 3), round(float(y), 3)) for x, y in pts)


def draw_streets(material: np.ndarray, streets: tuple[Street, ...], gsd_m: float) -> None:
    """Draw right-of-way layers of all streets, outermost first so crossings stay clean."""
    layers = (
        (CURB_M + BOULEVARD_M + SIDEWALK_M, Material.SIDEWALK),
        (CURB_M + BOULEVARD_M, lawn_material(0)),
        (CURB_M, Material.CURB),
        (0.0, Material.ASPHALT_EDGE),
        (-PARKING_STRIP_M, Material.ASPHALT),
    )
    for extra_m, value in layers:
        for street in streets:
            half = street.carriageway_m / 2.0 + extra_m
            pts = np.asarray(street.points_m)
            draw_polyline(material, pts, gsd_m, int(value), 2.0 * half)
            if street.bulb_radius_m > 0.0:
                radius = street.bulb_radius_m + extra_m
                if value == Material.ASPHALT:
                    radius = street.bulb_radius_m - PARKING_STRIP_M
                fill_circle(material, street.points_m[-1], radius, gsd_m, int(value))
    # Local streets get their own lane surface and tyre tracks (the same colour as asphalt in
    # summer; in winter packed snow with slushy tracks), then the collectors are redrawn so
    # their junction boxes stay clear.
    for street in streets:
        if street.kind == "collector":
            continue
        pts = np.asarray(street.points_m)
        lane_half = street.carriageway_m / 2.0 - PARKING_STRIP_M
        draw_polyline(material, pts, gsd_m, int(Material.ASPHALT_MINOR), 2.0 * lane_half)
        if street.bulb_radius_m > 0.0:
            fill_circle(
                material,
                street.points_m[-1],
                street.bulb_radius_m - PARKING_STRIP_M,
                gsd_m,
                int(Material.ASPHALT_MINOR),
            )
        _arc, _tangent, normal = polyline_frames(pts)
        for offset in (
            -0.5 * lane_half - 0.75,
            -0.5 * lane_half + 0.75,
            0.5 * lane_half - 0.75,
            0.5 * lane_half + 0.75,
        ):
            draw_polyline(material, pts + normal * offset, gsd_m, int(Material.ASPHALT), 0.45)
    for street in streets:
        if street.kind == "collector":
            half = street.carriageway_m / 2.0 - PARKING_STRIP_M
            draw_polyline(material, np.asarray(street.points_m), gsd_m, int(Material.ASPHALT), 2.0 * half)
    draw_markings(material, streets, gsd_m)


def intersections(streets: tuple[Street, ...]) -> list[list[tuple[float, int, tuple[float, float]]]]:
    """Per street: (arc length on it, index of the other street, point) of each crossing."""
    result: list[list[tuple[float, int, tuple[float, float]]]] = [[] for _ in streets]
    arrays = [np.asarray(s.points_m) for s in streets]
    for i in range(len(streets)):
        for j in range(i + 1, len(streets)):
            for s_i, s_j, point in segment_intersections(arrays[i], arrays[j]):
                result[i].append((s_i, j, point))
                result[j].append((s_j, i, point))
    # A street that ends on another (T junction, cul-de-sac stem) meets it near its end.
    for i in range(len(streets)):
        pts = arrays[i]
        for end_index, s_end in ((0, 0.0), (-1, None)):
            end = pts[end_index]
            for j, other in enumerate(streets):
                if j == i:
                    continue
                d = np.hypot(*(np.asarray(other.points_m) - end).T).min()
                if d < other.carriageway_m / 2.0 + 2.5:
                    arc, _, _ = polyline_frames(pts)
                    s_value = s_end if s_end is not None else float(arc[-1])
                    if all(abs(s_value - s) > 3.0 for s, _, _ in result[i]):
                        result[i].append((s_value, j, (float(end[0]), float(end[1]))))
    return result


def draw_markings(material: np.ndarray, streets: tuple[Street, ...], gsd_m: float) -> None:
    """Centre lines (double yellow on collectors, dashed on locals), stop bars, crosswalks."""
    crossings = intersections(streets)
    for i, street in enumerate(streets):
        pts = np.asarray(street.points_m)
        arc, _tangent, normal = polyline_frames(pts)
        half = street.carriageway_m / 2.0
        # Keep paint out of the junction boxes.
        keep = np.ones(len(pts), dtype=bool)
        for s_cross, j, _ in crossings[i]:
            clear = streets[j].carriageway_m / 2.0 + 6.0
            keep &= np.abs(arc - s_cross) > clear
        if street.kind == "collector":
            for side in (-0.16, 0.16):
                for run in _runs(keep):
                    seg = pts[run] + normal[run] * side
                    draw_polyline(material, seg, gsd_m, int(Material.MARKING_YELLOW), 0.12)
        elif street.kind == "local":
            period, dash = 12.0, 3.0
            on = keep & ((arc % period) < dash)
            for run in _runs(on):
                draw_polyline(material, pts[run], gsd_m, int(Material.MARKING_YELLOW), 0.12)
        for s_cross, j, _ in crossings[i]:
            other = streets[j]
            if _PRIORITY[street.kind] > _PRIORITY[other.kind]:
                continue
            if _PRIORITY[street.kind] == _PRIORITY[other.kind] and i < j:
                continue  # between equals the later (cross) street yields
            stop_dist = other.carriageway_m / 2.0 + 4.2
            for direction in (-1.0, 1.0):
                s_stop = s_cross + direction * stop_dist
                if not 0.0 < s_stop < arc[-1]:
                    continue
                p, t = sample_polyline(pts, arc, s_stop)
                n = np.array([-t[1], t[0]])
                # Traffic keeps right: the approaching lane is on the right of its travel.
                lane_side = -direction
                bar = np.array([p + n * lane_side * 0.2, p + n * lane_side * (half - 0.3)])
                draw_polyline(material, bar, gsd_m, int(Material.MARKING_WHITE), 0.45)
                if other.kind == "collector" or street.kind == "collector":
                    # Ladder crosswalk between the stop bar and the junction.
                    s_walk = s_cross + direction * (other.carriageway_m / 2.0 + 2.2)
                    pw, tw = sample_polyline(pts, arc, s_walk)
                    nw = np.array([-tw[1], tw[0]])
                    for k in np.arange(-half + 0.5, half - 0.4, 1.2):
                        a = pw + nw * k - tw * 1.4
                        b = pw + nw * k + tw * 1.4
                        draw_polyline(material, np.array([a, b]), gsd_m, int(Material.MARKING_WHITE), 0.5)


def _runs(mask: np.ndarray) -> list[np.ndarray]:
    """Index arrays of the consecutive True runs (at least 2 long) of a boolean vector."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1)
    runs = np.split(idx, breaks + 1)
    return [r for r in runs if r.size >= 2]


def street_patch_corners(
    points_m: np.ndarray,
    rng: np.random.Generator,
    half_length_m: tuple[float, float],
    half_width_m: tuple[float, float],
) -> np.ndarray:
    """Corners [4, 2] of an asphalt repair around a random vertex of a street's centre line.

    Its half length and half width are uniform in the given ranges, its angle uniform; the
    draws come from ``rng`` in that order (vertex, length, width, angle).
    """
    j = int(rng.integers(0, len(points_m)))
    return rect_corners(
        (float(points_m[j, 0]), float(points_m[j, 1])),
        float(rng.uniform(*half_length_m)),
        float(rng.uniform(*half_width_m)),
        float(rng.uniform(0, math.pi)),
    )


__all__ = [
    "BOULEVARD_M",
    "CURB_M",
    "PARKING_STRIP_M",
    "RIGHT_OF_WAY_EXTRA_M",
    "SIDEWALK_M",
    "draw_streets",
    "generate_streets",
    "intersections",
    "row_half_width_m",
    "street_patch_corners",
]
