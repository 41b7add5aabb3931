"""Arrival from offset sequences, and global relocalisation over all landmarks."""

from __future__ import annotations

import numpy as np
import pytest
from vision_synthetic import TILE_GSD_M, SmallWorld, draw_scene

from uasnav.errors import VisionError
from uasnav.vision.arrival import ArrivalConfig, ArrivalDetector
from uasnav.vision.recognizer import PRESETS, LandmarkRecognizer
from uasnav.vision.relocalise import Relocaliser


def _fly_past(detector: ArrivalDetector, closest_m: float, speed_m: float = 0.5) -> int | None:
    """Offsets of a straight pass with the given closest approach; index where arrival fired."""
    for index, east in enumerate(np.arange(-12.0, 12.0 + 1e-9, speed_m)):
        if detector.update(float(east), closest_m).arrived:
            return index
    return None


def test_minimum_rule_fires_just_after_the_closest_point() -> None:
    detector = ArrivalDetector(ArrivalConfig(rule="minimum", rise_m=0.75))
    fired = _fly_past(detector, closest_m=3.0)
    # Closest point at east 0 (index 24); the offset grows past min + 0.75 m a few samples later.
    assert fired is not None and 24 < fired <= 30
    assert detector.update(0.0, 0.0).arrived  # latched


def test_minimum_far_away_is_not_arrival() -> None:
    detector = ArrivalDetector(ArrivalConfig(rule="minimum", capture_m=8.0))
    assert _fly_past(detector, closest_m=10.0) is None


def test_radius_rule() -> None:
    detector = ArrivalDetector(ArrivalConfig(rule="radius", radius_m=1.0))
    assert _fly_past(detector, closest_m=3.0) is None
    detector.reset()
    fired = _fly_past(detector, closest_m=0.5)
    assert fired is not None and fired <= 24


def test_missed_frames_reset_the_track() -> None:
    detector = ArrivalDetector(ArrivalConfig(rule="minimum", max_missed=3))
    for east in (-3.0, -1.0, 0.0):
        detector.update(east, 1.0)
    for _ in range(3):
        detector.update(None)
    # The earlier minimum is forgotten: a far offset after the gap is not a "rise past it".
    assert not detector.update(5.0, 1.0).arrived
    with pytest.raises(VisionError):
        detector.update(float("nan"), 0.0)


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
