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


def _tilted_photo(world, vision, camera_en_m: tuple[float, float], attitude) -> np.ndarray:  # type: ignore[no-untyped-def]
    """What the camera of ``attitude`` at ``camera_en_m`` sees of the world's reference ground:
    every photo pixel samples the mosaic through the exact ground homography (flat ground)."""
    import cv2

    from uasnav.vision.rectify import image_from_ground

    mosaic = world.mosaic()
    view = vision.camera_view(np.zeros((480, 640, 3), np.uint8), attitude)
    image_from_camera_en = image_from_ground(view.camera, view.ned_from_camera, view.height_m)
    camera_en_from_world = np.array(
        [[1.0, 0.0, -camera_en_m[0]], [0.0, 1.0, -camera_en_m[1]], [0.0, 0.0, 1.0]]
    )
    world_from_mosaic_px = np.vstack([mosaic.georef.enu_from_pixel_matrix(), [0.0, 0.0, 1.0]])
    image_from_mosaic_px = image_from_camera_en @ camera_en_from_world @ world_from_mosaic_px
    ground_bgr = np.ascontiguousarray(mosaic.image_rgb[:, :, ::-1])
    return cv2.warpPerspective(ground_bgr, image_from_mosaic_px, (640, 480), flags=cv2.INTER_LINEAR)


def test_evidence_with_an_attitude_places_the_tilted_camera_accepted_or_refused(world) -> None:
    # A body-fixed nadir camera on a vehicle pitched 15 deg nose down looks 16 m behind it (60 m
    # up): the camera stands in r0c1's cell, the view's centre in r1c1's. Rectified by the
    # attitude, the evidence places the camera; the attitude ignored, it places the view.
    import math

    from uasnav.agent.vision_link import VisionRecognizer
    from uasnav.link.vehicle import FlightMode, LandedState, Telemetry
    from uasnav.vision.recognizer import PRESETS, LandmarkRecognizer

    # Accepted only above the posterior one candidate alone can reach (its ratio is capped at
    # 1e4): with one candidate every frame is refused, and its placement is evidence.
    calibration = PRESETS["dense"].calibration.replaced(accept_posterior=0.99999)
    config = PRESETS["dense"].replaced(calibration=calibration)
    vision = VisionRecognizer(
        LandmarkRecognizer.from_world(world, config),
        heading_ned_rad=lambda: 0.0,
        altitude_m=lambda: 60.0,
        camera_hfov_rad=2.0 * math.atan(0.8),
    )
    attitude = Telemetry(
        0.0,
        True,
        True,
        FlightMode.OFFBOARD,
        LandedState.IN_AIR,
        altitude_m=60.0,
        heading_ned_rad=0.0,
        roll_rad=0.0,
        pitch_rad=math.radians(-15.0),
        yaw_ned_rad=0.0,
    )
    over = world.grid.landmark("r0c1")
    camera_en_m = (over.center_east_m + 3.0, over.center_north_m - 2.0)
    photo = _tilted_photo(world, vision, camera_en_m, attitude)

    def placed_en_m(recognition) -> tuple[float, float]:  # type: ignore[no-untyped-def]
        landmark = world.grid.landmark(recognition.best.landmark_id)
        return (
            landmark.center_east_m + recognition.best.offset_east_m,
            landmark.center_north_m + recognition.best.offset_north_m,
        )

    accepted = vision.recognise_evidence(photo, world.grid.landmarks, attitude)
    assert accepted is not None and accepted.accepted and accepted.landmark_id == "r0c1"
    assert placed_en_m(accepted) == pytest.approx(camera_en_m, abs=0.5)

    refused = vision.recognise_evidence(photo, [over], attitude)
    assert refused is not None and not refused.accepted
    assert 1.0 < refused.likelihood_ratio < math.inf
    assert placed_en_m(refused) == pytest.approx(camera_en_m, abs=0.5)

    # Without the attitude the frame places the view's centre, 16 m south of the camera (and the
    # one candidate, whose cell holds the camera but not the view, places nothing near the camera).
    view_centre_n_m = camera_en_m[1] - 60.0 * math.tan(math.radians(15.0))
    unrectified = vision.recognise_evidence(photo, world.grid.landmarks)
    assert unrectified is not None and unrectified.landmark_id == "r1c1"
    assert placed_en_m(unrectified)[1] == pytest.approx(view_centre_n_m, abs=1.5)
    alone = vision.recognise_evidence(photo, [over])
    assert alone is None or abs(placed_en_m(alone)[1] - camera_en_m[1]) > 10.0
