"""Sports courts: tennis and basketball courts on some of the block's empty lots, with their lines.

A court is an acrylic surface (green, blue or terracotta) with painted lines at the regulation
positions: tennis (doubles court 23.77 m x 10.97 m, singles side lines, service lines and the
centre line, the net), basketball (28 m x 15 m, centre line and circle, the keys and the
three-point arcs). Courts are resurfaced and re-marked every few years (an epoch's lot event,
``epochs.lot_changes``): another colour, and lines added for another game (pickleball courts
across a tennis or basketball court, 13.41 m x 6.10 m with their kitchens). ``marking`` counts
the re-markings; the lines it adds are seeded by it.
"""

from __future__ import annotations

import math

import numpy as np

from uasnav.world.procedural.classes import N_COURT_COLOURS, Material
from uasnav.world.procedural.geometry import draw_polyline, fill_polygon, rect_corners
from uasnav.world.procedural.lots import lot_frame, lot_size_m
from uasnav.world.procedural.objects import Court, Lot

_LINE_M = 0.08  # painted lines: 5 cm (tennis) to 5 cm (basketball), wider base lines
#: (half length, half width) of the paved surface around each kind of court's lines (m).
_SURFACE_M = {"tennis": (17.4, 8.6), "basketball": (15.0, 8.5)}


def place_court(lot: Lot, rng: np.random.Generator) -> Court | None:
    """A court on an empty lot, its length along the lot's depth (None where none fits)."""
    width, depth = lot_size_m(lot)
    frame = lot_frame(lot)
    for kind in ("tennis", "basketball"):
        half_l, half_w = _SURFACE_M[kind]
        if depth - 3.0 >= 2.0 * half_l and width - 2.0 >= 2.0 * half_w:
            centre = frame.world(0.0, 1.5 + half_l)
            return Court(
                kind,  # type: ignore[arg-type]
                (round(centre[0], 3), round(centre[1], 3)),
                round(frame.angle_v_rad, 6),
                half_l,
                half_w,
                int(rng.integers(0, N_COURT_COLOURS)),
                lot.index,
            )
    return None


def court_lines(court: Court) -> list[np.ndarray]:
    """The painted lines of a court as polylines [N, 2] (layout metres), for its marking."""
    c, s = math.cos(court.angle_rad), math.sin(court.angle_rad)
    centre = np.asarray(court.center_m)

    def world(points: list[tuple[float, float]]) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64)
        return centre + p[:, :1] * np.array([c, s]) + p[:, 1:] * np.array([-s, c])

    def rect(half_l: float, half_w: float, dl: float = 0.0) -> np.ndarray:
        return world(
            [
                (dl - half_l, -half_w),
                (dl + half_l, -half_w),
                (dl + half_l, half_w),
                (dl - half_l, half_w),
                (dl - half_l, -half_w),
            ]
        )

    lines: list[np.ndarray] = []
    if court.kind == "tennis":
        lines.append(rect(11.885, 5.485))
        lines += [world([(-11.885, y), (11.885, y)]) for y in (-4.115, 4.115)]
        lines += [world([(x, -4.115), (x, 4.115)]) for x in (-6.40, 6.40)]
        lines.append(world([(-6.40, 0.0), (6.40, 0.0)]))
        lines.append(world([(0.0, -6.4), (0.0, 6.4)]))  # the net
    else:
        lines.append(rect(14.0, 7.5))
        lines.append(world([(0.0, -7.5), (0.0, 7.5)]))
        angles = np.linspace(0.0, 2.0 * math.pi, 33)
        lines.append(world([(1.8 * math.cos(a), 1.8 * math.sin(a)) for a in angles]))
        for end in (-1.0, 1.0):
            lines.append(rect(2.9, 2.45, end * (14.0 - 2.9)))
            arc = np.linspace(-1.35, 1.35, 25)
            lines.append(
                world([(end * (14.0 - 1.575 - 6.75 * math.cos(a)), 6.75 * math.sin(a)) for a in arc])
            )
    if court.marking > 0:
        # Re-marked for pickleball too: two or three small courts across the big one.
        rng = np.random.default_rng(np.random.SeedSequence([court.lot, 1600, court.marking]))
        if float(rng.random()) < 0.7:
            count = 2 if court.kind == "basketball" else int(rng.integers(2, 4))
            spacing = 2.0 * (_SURFACE_M[court.kind][0] - 1.5) / count
            for k in range(count):
                dl = -(_SURFACE_M[court.kind][0] - 1.5) + spacing * (k + 0.5)
                lines.append(
                    world(
                        [
                            (dl - 3.05, -6.705),
                            (dl + 3.05, -6.705),
                            (dl + 3.05, 6.705),
                            (dl - 3.05, 6.705),
                            (dl - 3.05, -6.705),
                        ]
                    )
                )
                lines += [world([(dl - 3.05, y), (dl + 3.05, y)]) for y in (-2.13, 2.13)]
                lines.append(world([(dl, -6.705), (dl, -2.13)]))
                lines.append(world([(dl, 2.13), (dl, 6.705)]))
    return lines


def rasterize_courts(courts: tuple[Court, ...], material: np.ndarray, gsd_m: float) -> None:
    """Draw each court's surface and lines into the material raster, in place."""
    for court in courts:
        surface = rect_corners(court.center_m, court.half_length_m, court.half_width_m, court.angle_rad)
        fill_polygon(material, surface, gsd_m, int(Material.COURT_0) + court.colour % N_COURT_COLOURS)
        for line in court_lines(court):
            draw_polyline(material, line, gsd_m, int(Material.COURT_LINE), _LINE_M)


__all__ = ["court_lines", "place_court", "rasterize_courts"]
