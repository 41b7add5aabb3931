"""A small synthetic residential world for vision tests: seeded, drawn with OpenCV, 0.1 m/px.

Deliberately independent of the procedural world builder so these tests pin the vision code
alone. Houses with gabled roofs, streets, trees and cars on textured lawn; a second "flight"
version moves the cars and ages the lawn, like a later date.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from uasnav.config import validate_mapping
from uasnav.frames import GeoReference
from uasnav.world import build_world, load_world
from uasnav.world.georef import MosaicGeoref
from uasnav.world.grid import LandmarkGrid
from uasnav.world.mosaic import Mosaic
from uasnav.world.spec import WorldSpec

GSD_M = 0.1
TILE_FOOTPRINT_M = (96.0, 72.0)
TILE_SIZE_PX = (640, 480)
TILE_GSD_M = TILE_FOOTPRINT_M[0] / TILE_SIZE_PX[0]


def _lawn(rng: np.random.Generator, shape: tuple[int, int], tint: tuple[int, int, int]) -> NDArray[np.uint8]:
    h, w = shape
    coarse = cv2.resize(rng.normal(0, 1, (h // 64 + 1, w // 64 + 1)).astype(np.float32), (w, h))
    fine = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 1.5)
    base = np.array(tint, np.float32)[None, None, :]
    image = base + 18.0 * coarse[..., None] + 10.0 * fine[..., None]
    return np.clip(image, 0, 255).astype(np.uint8)


def draw_scene(
    seed: int, size_px: tuple[int, int], *, car_seed: int, lawn_tint: tuple[int, int, int]
) -> NDArray[np.uint8]:
    """RGB ``[H, W, 3]`` of a residential block; ``car_seed`` alone changes the cars."""
    width, height = size_px
    rng = np.random.default_rng(seed)
    image = _lawn(np.random.default_rng(seed + 1000), (height, width), lawn_tint)
    # Streets: a jittered grid of grey roads with kerb lines.
    street_rows = np.cumsum(rng.integers(420, 620, 12))
    street_cols = np.cumsum(rng.integers(480, 700, 12))
    for y in street_rows[street_rows < height]:
        cv2.rectangle(image, (0, int(y)), (width, int(y) + 70), (95, 95, 100), -1)
        cv2.line(image, (0, int(y) + 35), (width, int(y) + 35), (220, 220, 200), 2)
    for x in street_cols[street_cols < width]:
        cv2.rectangle(image, (int(x), 0), (int(x) + 70, height), (95, 95, 100), -1)
    # Houses: rotated rectangles with two roof halves and a ridge.
    for _ in range(int(width * height / 26000)):
        cx, cy = rng.uniform(0, width), rng.uniform(0, height)
        w, h = rng.uniform(80, 160), rng.uniform(70, 130)
        angle = float(rng.choice([0.0, 90.0]) + rng.normal(0, 4))
        colour = tuple(int(c) for c in rng.integers(60, 230, 3))
        box = cv2.boxPoints(((cx, cy), (w, h), angle)).astype(np.int32)
        cv2.fillConvexPoly(image, box, colour)
        darker = tuple(int(c * 0.7) for c in colour)
        half = cv2.boxPoints(
            (
                (
                    cx + 0.25 * w * math.cos(math.radians(angle)),
                    cy + 0.25 * w * math.sin(math.radians(angle)),
                ),
                (w / 2, h),
                angle,
            )
        ).astype(np.int32)
        cv2.fillConvexPoly(image, half, darker)
        cv2.polylines(image, [box], True, (40, 40, 40), 2)
        if rng.uniform() < 0.5:  # driveway
            cv2.rectangle(image, (int(cx), int(cy)), (int(cx) + 25, int(cy + h)), (170, 170, 165), -1)
    # Trees.
    for _ in range(int(width * height / 9000)):
        centre = (int(rng.uniform(0, width)), int(rng.uniform(0, height)))
        radius = int(rng.uniform(12, 45))
        green = (int(rng.integers(20, 60)), int(rng.integers(70, 120)), int(rng.integers(20, 50)))
        cv2.circle(image, centre, radius, green, -1)
        cv2.circle(
            image,
            (centre[0] - radius // 3, centre[1] - radius // 3),
            radius // 2,
            tuple(min(255, c + 25) for c in green),
            -1,
        )
    # Cars: small bright rectangles, placed by their own seed (they move between dates).
    car_rng = np.random.default_rng(car_seed)
    for _ in range(int(width * height / 30000)):
        cx, cy = car_rng.uniform(0, width), car_rng.uniform(0, height)
        box = cv2.boxPoints(((cx, cy), (45, 20), float(car_rng.choice([0.0, 90.0])))).astype(np.int32)
        cv2.fillConvexPoly(image, box, tuple(int(c) for c in car_rng.integers(0, 255, 3)))
    return image


@dataclass
class SmallWorld:
    grid: LandmarkGrid
    reference: Mosaic
    flight: Mosaic

    def tile(self, landmark_id: str) -> NDArray[np.uint8]:
        lm = self.grid.landmark(landmark_id)
        return self.reference.view(
            lm.center_east_m, lm.center_north_m, footprint_m=TILE_FOOTPRINT_M, size_px=TILE_SIZE_PX
        )

    def observe(
        self,
        east_m: float,
        north_m: float,
        *,
        heading_ned_rad: float = 0.0,
        scale: float = 1.0,
        mosaic: Mosaic | None = None,
    ) -> NDArray[np.uint8]:
        """BGR frame of the flight mosaic (``scale`` = altitude ratio, footprint grows with it)."""
        source = self.flight if mosaic is None else mosaic
        footprint = (TILE_FOOTPRINT_M[0] * scale, TILE_FOOTPRINT_M[1] * scale)
        rgb = source.view(
            east_m, north_m, heading_ned_rad=heading_ned_rad, footprint_m=footprint, size_px=TILE_SIZE_PX
        )
        return np.ascontiguousarray(rgb[..., ::-1])

    @property
    def centers(self) -> dict[str, tuple[float, float]]:
        return {lm.id: lm.center_enu_m for lm in self.grid.landmarks}


def make_small_world(seed: int = 7) -> SmallWorld:
    grid = LandmarkGrid(rows=3, cols=3)
    extent_w = grid.extent_m[0] + 2 * TILE_FOOTPRINT_M[0] + 40.0
    extent_h = grid.extent_m[1] + 2 * TILE_FOOTPRINT_M[1] + 40.0
    size_px = (round(extent_w / GSD_M), round(extent_h / GSD_M))
    georef = MosaicGeoref(
        gsd_m=GSD_M,
        top_left_east_m=-extent_w / 2.0,
        top_left_north_m=extent_h / 2.0,
        origin=GeoReference(40.0, -83.0),
    )
    reference = Mosaic(draw_scene(seed, size_px, car_seed=1, lawn_tint=(80, 130, 60)), georef)
    flight = Mosaic(draw_scene(seed, size_px, car_seed=2, lawn_tint=(110, 125, 70)), georef)
    return SmallWorld(grid, reference, flight)


def build_drone_scale_block(
    folder: Path,
    *,
    name: str,
    seed: int,
    rows: int,
    cols: int,
    margin_m: float,
    match_size_px: tuple[int, int] = (320, 240),
) -> Any:
    """A procedural block of ``rows`` x ``cols`` landmarks, built in ``folder`` and loaded:
    matching tiles of ``match_size_px`` at 0.15 m/px (a drone's scale; 320 x 240 px: 48 m x
    36 m), landmarks 1/2.4 of a tile apart (20 m x 15 m), the ``reference`` condition only (the
    test adds the conditions it renders)."""
    # 0.15 m/px and 1/2.4 of a tile as exact fractions: 320 x 240 px gives exactly 48 x 36 and 20 x 15 m.
    tile_w_m, tile_h_m = match_size_px[0] * 3 / 20, match_size_px[1] * 3 / 20
    spacing_east_m, spacing_north_m = tile_w_m * 5 / 12, tile_h_m * 5 / 12
    spec = validate_mapping(
        WorldSpec,
        {
            "name": name,
            "seed": seed,
            "area_width_m": spacing_east_m * cols,
            "area_height_m": spacing_north_m * rows,
            "margin_m": margin_m,
            "gsd_m": 0.1,
            "grid": {
                "rows": rows,
                "cols": cols,
                "spacing_east_m": spacing_east_m,
                "spacing_north_m": spacing_north_m,
            },
            "tiles": {
                "raw_size_px": [640, 360],
                "raw_footprint_m": [max(64.0, tile_w_m * 4 / 3), tile_h_m],
                "match_size_px": list(match_size_px),
                "match_footprint_m": [tile_w_m, tile_h_m],
            },
            "conditions": ["reference"],
        },
        source=f"{name} test world",
    )
    return load_world(build_world(spec, folder / "world", workers=1))
