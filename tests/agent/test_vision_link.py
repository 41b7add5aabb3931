"""The navigator's recognizer built from a world: presets, cascades, relocalisation."""

from __future__ import annotations

import numpy as np
import pytest

from uasnav.agent.vision_link import build_recognizer
from uasnav.errors import VisionError
from uasnav.vision.features import learned_backends_available


@pytest.fixture(scope="module")
def world(tiny_world):
    return tiny_world


def _frame_over(world, landmark_id: str) -> np.ndarray:
    from uasnav.vision.world_adapter import world_tiles

    rgb = world_tiles(world).load_tile_rgb(landmark_id)
    return np.ascontiguousarray(rgb[:, :, ::-1])


@pytest.mark.parametrize(
    "backend",
    [
        "sift",
        "sift-fast",
        pytest.param(
            "sift-fast>xfeat",
            marks=pytest.mark.skipif(not learned_backends_available(), reason="learned extra not installed"),
        ),
    ],
)
def test_recognizer_from_a_world_recognises_and_relocalises(world, backend: str) -> None:
    recognizer = build_recognizer(world, backend, heading_ned_rad=lambda: 0.0)
    landmarks = world.grid.landmarks
    frame = _frame_over(world, "r0c1")
    sighting = recognizer.recognise(frame, landmarks)
    assert sighting is not None and sighting.landmark_id == "r0c1"
    assert abs(sighting.best.offset_east_m) < 0.5 and abs(sighting.best.offset_north_m) < 0.5
    relocated = recognizer.relocalise(_frame_over(world, "r1c0"))
    assert relocated is not None and relocated.landmark_id == "r1c0"
    # Never a landmark from a frame with nothing on it.
    assert recognizer.recognise(np.zeros_like(frame), landmarks) is None


def test_cascade_has_one_stage_per_preset_and_bad_names_are_refused(world) -> None:
    if learned_backends_available():
        recognizer = build_recognizer(world, "sift>xfeat")
        assert [s.config.features.backend for s in recognizer.recognizer.stages] == ["sift", "xfeat"]
    with pytest.raises(VisionError, match="'surf'"):
        build_recognizer(world, "surf")
    with pytest.raises(VisionError, match="distinct"):
        build_recognizer(world, "sift>sift")


def test_ground_sample_distance_from_altitude_and_field_of_view() -> None:
    import math

    from uasnav.agent.vision_link import VisionRecognizer

    frame = np.zeros((480, 640, 3), np.uint8)
    link = VisionRecognizer(None, altitude_m=lambda: 60.0, camera_hfov_rad=2.0 * math.atan(0.8))
    assert link._gsd_m(frame) == pytest.approx(0.15)  # 96 m over 640 px
    assert VisionRecognizer(None, altitude_m=lambda: 60.0)._gsd_m(frame) is None
    assert VisionRecognizer(None, altitude_m=lambda: math.nan, camera_hfov_rad=1.3)._gsd_m(frame) is None
