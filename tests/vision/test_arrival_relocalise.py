"""Global relocalisation over all landmarks (the one arrival rule is uasnav.agent.arrival)."""

from __future__ import annotations

import numpy as np
import pytest
from vision_synthetic import TILE_GSD_M, SmallWorld, draw_scene

from uasnav.vision.recognizer import PRESETS, LandmarkRecognizer
from uasnav.vision.relocalise import Relocaliser


@pytest.fixture(scope="module")
def relocaliser(small_world: SmallWorld) -> Relocaliser:
    config = PRESETS["sift"].replaced(cell_half_extent_m=(20.0, 15.0))
    ids = [lm.id for lm in small_world.grid.landmarks]
    recognizer = LandmarkRecognizer.from_tiles(
        small_world.tile, ids, gsd_m=TILE_GSD_M, config=config, centers_enu_m=small_world.centers
    )
    return Relocaliser(recognizer)


@pytest.mark.parametrize(
    ("landmark_id", "offset"), [("r0c0", (6.0, -4.0)), ("r2c1", (-8.0, 5.0)), ("r1c2", (0.0, 0.0))]
)
def test_relocalise_finds_the_landmark_among_all(
    small_world: SmallWorld, relocaliser: Relocaliser, landmark_id: str, offset: tuple[float, float]
) -> None:
    lm = small_world.grid.landmark(landmark_id)
    frame = small_world.observe(
        lm.center_east_m + offset[0], lm.center_north_m + offset[1], heading_ned_rad=0.7
    )
    outcome = relocaliser.relocalise(frame)
    assert landmark_id in outcome.shortlist
    assert outcome.recognition is not None and outcome.recognition.landmark_id == landmark_id
    assert outcome.recognition.best.offset_east_m == pytest.approx(offset[0], abs=0.4)


def test_relocalise_rejects_an_unknown_place(relocaliser: Relocaliser) -> None:
    other = draw_scene(123, (640, 480), car_seed=3, lawn_tint=(90, 120, 70))
    assert relocaliser.relocalise(np.ascontiguousarray(other[..., ::-1])).recognition is None
