"""Resolution-aware presets: decisions depend on the footprint, not on the ground sample distance.

Every image-space parameter of a preset is a resolution relative to the footprint or a fraction
of it (style principle 17), so the same world at a 10x coarser GSD — the same pictures of a
place ten times larger, on a grid ten times wider — gives the same decisions, with offsets ten
times larger; and the same footprint sampled with half the pixels gives the same landmarks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from vision_synthetic import GSD_M, TILE_FOOTPRINT_M, TILE_SIZE_PX, SmallWorld

from uasnav.vision.recognizer import PRESETS, LandmarkRecognizer
from uasnav.vision.reference_cache import cache_key
from uasnav.world.georef import MosaicGeoref
from uasnav.world.grid import LandmarkGrid
from uasnav.world.mosaic import Mosaic

FACTOR = 10.0
#: (landmark, east offset, north offset in fine-world metres, heading rad, altitude ratio)
POSES = [
    ("r1c1", 4.0, -3.0, 0.05, 1.0),
    ("r1c1", -12.0, 9.0, -0.08, 1.15),
    ("r0c1", 15.0, 4.0, 0.0, 0.9),
    ("r2c2", -6.0, -11.0, 0.07, 1.05),
    ("r1c2", 19.0, 0.0, 0.02, 1.0),  # at the cell edge (20 m): either answer may be refused
]


def _scaled_world(world: SmallWorld, factor: float) -> SmallWorld:
    """The same pictures with every length x ``factor`` (GSD, grid, footprints)."""
    grid = world.grid
    scaled_grid = LandmarkGrid(
        rows=grid.rows,
        cols=grid.cols,
        spacing_east_m=grid.spacing_east_m * factor,
        spacing_north_m=grid.spacing_north_m * factor,
        center_east_m=grid.center_east_m * factor,
        center_north_m=grid.center_north_m * factor,
    )

    def scaled(mosaic: Mosaic) -> Mosaic:
        g = mosaic.georef
        georef = MosaicGeoref(
            gsd_m=g.gsd_m * factor,
            top_left_east_m=g.top_left_east_m * factor,
            top_left_north_m=g.top_left_north_m * factor,
            origin=g.origin,
        )
        return Mosaic(mosaic.image_rgb, georef)

    return SmallWorld(scaled_grid, scaled(world.reference), scaled(world.flight))


def _recognizer(world: SmallWorld, name: str, factor: float, tile_px: tuple[int, int]) -> LandmarkRecognizer:
    footprint = (TILE_FOOTPRINT_M[0] * factor, TILE_FOOTPRINT_M[1] * factor)

    def tile(landmark_id: str) -> np.ndarray:
        lm = world.grid.landmark(landmark_id)
        return world.reference.view(
            lm.center_east_m, lm.center_north_m, footprint_m=footprint, size_px=tile_px
        )

    config = PRESETS[name].replaced(
        cell_half_extent_m=(world.grid.spacing_east_m / 2.0, world.grid.spacing_north_m / 2.0)
    )
    ids = [lm.id for lm in world.grid.landmarks]
    return LandmarkRecognizer.from_tiles(
        tile, ids, gsd_m=footprint[0] / tile_px[0], config=config, centers_enu_m=world.centers
    )


def _decisions(
    world: SmallWorld, name: str, factor: float, tile_px: tuple[int, int]
) -> list[tuple[str, float, float]]:
    recognizer = _recognizer(world, name, factor, tile_px)
    tile_gsd = TILE_FOOTPRINT_M[0] * factor / tile_px[0]
    out = []
    for landmark_id, d_east, d_north, heading, altitude_ratio in POSES:
        lm = world.grid.landmark(landmark_id)
        footprint = (
            TILE_FOOTPRINT_M[0] * factor * altitude_ratio,
            TILE_FOOTPRINT_M[1] * factor * altitude_ratio,
        )
        rgb = world.flight.view(
            lm.center_east_m + d_east * factor,
            lm.center_north_m + d_north * factor,
            heading_ned_rad=heading,
            footprint_m=footprint,
            size_px=tile_px,
        )
        candidates = [landmark_id, *(n.id for n in world.grid.neighbours(lm).values())]
        recognition = recognizer.recognise(
            np.ascontiguousarray(rgb[..., ::-1]),
            candidates,
            heading_ned_rad=heading,
            gsd_m=tile_gsd * altitude_ratio,
        )
        if recognition is None:
            out.append(("", math.nan, math.nan))
        else:
            # In fine-world metres, so both worlds' answers compare directly.
            out.append(
                (
                    recognition.landmark_id,
                    recognition.best.offset_east_m / factor,
                    recognition.best.offset_north_m / factor,
                )
            )
    return out


@pytest.mark.parametrize("name", ["sift", "dense"])
def test_ten_times_coarser_world_gives_the_same_decisions(small_world: SmallWorld, name: str) -> None:
    fine = _decisions(small_world, name, 1.0, TILE_SIZE_PX)
    coarse = _decisions(_scaled_world(small_world, FACTOR), name, FACTOR, TILE_SIZE_PX)
    assert sum(1 for lid, _, _ in fine if lid) >= 4  # the test means something: most poses recognised
    for (lid_f, east_f, north_f), (lid_c, east_c, north_c) in zip(fine, coarse, strict=True):
        assert lid_f == lid_c
        if lid_f:
            assert east_c == pytest.approx(east_f, abs=0.02) and north_c == pytest.approx(north_f, abs=0.02)


@pytest.mark.parametrize("name", ["sift", "dense"])
def test_half_the_pixels_on_the_same_footprint_gives_the_same_landmarks(
    small_world: SmallWorld, name: str
) -> None:
    full = _decisions(small_world, name, 1.0, TILE_SIZE_PX)
    half = _decisions(small_world, name, 1.0, (TILE_SIZE_PX[0] // 2, TILE_SIZE_PX[1] // 2))
    # SIFT extracts at 320 px across in both; the dense field is 256 px across in both.
    assert [d[0] for d in full[:4]] == [d[0] for d in half[:4]] == [p[0] for p in POSES[:4]]
    for (_, east_f, north_f), (_, east_h, north_h) in zip(full[:4], half[:4], strict=True):
        assert math.hypot(east_f - east_h, north_f - north_h) < 4 * GSD_M * 1.5


def test_the_tile_gsd_is_part_of_the_reference_cache_key() -> None:
    features = PRESETS["sift"].features
    assert cache_key("world", features, 0.15) != cache_key("world", features, 1.5)
    assert cache_key("world", features, 0.15) == cache_key("world", features, 0.15)
