"""The rectification's geometry against full projection, and its pixels against an exact render."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from uasnav.errors import VisionError
from uasnav.frames import rotation_from_gimbal_angles
from uasnav.vision.rectify import (
    PinholeCamera,
    ground_from_image,
    ground_points,
    image_from_ground,
    largest_rectangle,
    plan_rectification,
    rectify,
    usable_footprint,
    view_heading_ned_rad,
)

#: the simulator's default camera: at 60 m its nadir footprint is the 96 m x 72 m landmark tile
CAMERA = PinholeCamera.from_hfov(640, 480, 2.0 * math.atan(48.0 / 60.0))


def _project(camera: PinholeCamera, ned_from_camera: np.ndarray, height_m: float, east_north: np.ndarray):
    """Full pinhole projection of ground points (east, north) relative to the nadir point."""
    points_ned = np.c_[east_north[:, 1], east_north[:, 0], np.full(len(east_north), height_m)]
    cam = points_ned @ ned_from_camera  # rows: R^T p
    pixels = cam @ camera.matrix.T
    return pixels[:, :2] / pixels[:, 2:3], cam[:, 2]


@pytest.mark.parametrize(
    ("roll_deg", "pitch_deg", "yaw_deg", "height_m"),
    [(0, -90, 0, 60), (0, -70, 30, 60), (4, -60, -120, 45), (-7, -80, 200, 96), (0, -30, 10, 20)],
)
def test_the_ground_homography_is_full_projection(roll_deg, pitch_deg, yaw_deg, height_m) -> None:
    rotation = rotation_from_gimbal_angles(*(math.radians(a) for a in (roll_deg, pitch_deg, yaw_deg)))
    rng = np.random.default_rng(1)
    pixels = rng.uniform([0, 0], [639, 479], size=(50, 2))
    ground, sees = ground_points(ground_from_image(CAMERA, rotation, height_m), pixels)
    back, depth = _project(CAMERA, rotation, height_m, ground[sees])
    assert sees.sum() > 10
    np.testing.assert_allclose(back, pixels[sees], atol=1e-6)
    assert np.all(depth > 0)
    # ... and its inverse maps the ground points back to the same pixels.
    h = np.c_[ground[sees], np.ones(sees.sum())] @ image_from_ground(CAMERA, rotation, height_m).T
    np.testing.assert_allclose(h[:, :2] / h[:, 2:3], pixels[sees], atol=1e-6)


def test_a_nadir_photo_of_the_tile_footprint_is_its_own_rectification() -> None:
    for yaw_deg in (0.0, 30.0, -100.0):
        rotation = rotation_from_gimbal_angles(0.0, -math.pi / 2, math.radians(yaw_deg))
        plan = plan_rectification(CAMERA, rotation, 60.0, gsd_m=0.15, max_extent_m=(96.0, 72.0))
        assert plan.size_px == (640, 480)
        assert math.degrees(plan.heading_ned_rad) == pytest.approx(yaw_deg)
        np.testing.assert_allclose(plan.rectified_from_image, np.eye(3), atol=1e-9)
        assert plan.nadir_px == pytest.approx((319.5, 239.5))


def test_the_nadir_pixel_is_the_ground_under_the_camera_and_the_view_is_heading_up() -> None:
    rotation = rotation_from_gimbal_angles(0.0, math.radians(-70.0), math.radians(40.0))
    plan = plan_rectification(CAMERA, rotation, 60.0, gsd_m=0.15, max_extent_m=(96.0, 72.0))
    np.testing.assert_allclose(plan.ground_en_m(np.array(plan.nadir_px)), [0.0, 0.0], atol=1e-9)
    # One view pixel up is 0.15 m along the heading (40 deg); one right is 0.15 m to its right.
    nadir = np.array(plan.nadir_px)
    top = plan.ground_en_m(nadir - np.array([0.0, 1.0]))
    right = plan.ground_en_m(nadir + np.array([1.0, 0.0]))
    np.testing.assert_allclose(top, 0.15 * np.array([math.sin(0.698132), math.cos(0.698132)]), atol=1e-6)
    np.testing.assert_allclose(right, 0.15 * np.array([math.cos(0.698132), -math.sin(0.698132)]), atol=1e-6)
    # The view lies inside the photo's footprint, ahead of the camera.
    corners = plan.view_corners_en_m
    heading = np.array([math.sin(0.698132), math.cos(0.698132)])
    assert np.all(corners @ heading > -15.0)
    photo = cv2.perspectiveTransform(
        np.c_[corners, np.ones(4)][:, None, :2].astype(np.float64), image_from_ground(CAMERA, rotation, 60.0)
    ).reshape(-1, 2)
    assert np.all(photo >= -1.0) and np.all(photo <= [640.0, 480.0])


def _ground_texture(size_m: float, gsd_m: float) -> tuple[np.ndarray, float]:
    """A random blocky texture centred on the nadir point, and its GSD."""
    rng = np.random.default_rng(7)
    cells = rng.integers(0, 255, size=(int(size_m / 4), int(size_m / 4), 3), dtype=np.uint8)
    side = int(size_m / gsd_m)
    texture = cv2.resize(cells, (side, side), interpolation=cv2.INTER_NEAREST)
    return cv2.GaussianBlur(texture, (0, 0), 1.0), gsd_m


def _texture_from_en(size_m: float, gsd_m: float) -> np.ndarray:
    """texture pixel (c, r) of (east, north): centred on (0, 0), north up."""
    half = size_m / 2.0
    return np.array([[1 / gsd_m, 0, half / gsd_m - 0.5], [0, -1 / gsd_m, half / gsd_m - 0.5], [0, 0, 1]])


def test_rectified_pixels_are_the_level_view_of_the_ground() -> None:
    texture, tex_gsd = _ground_texture(400.0, 0.1)
    texture_from_en = _texture_from_en(400.0, tex_gsd)
    for pitch_deg, roll_deg in ((-70.0, 0.0), (-60.0, 3.0)):
        rotation = rotation_from_gimbal_angles(
            math.radians(roll_deg), math.radians(pitch_deg), math.radians(25.0)
        )
        # The photo: each pixel samples the ground through the exact homography.
        photo_from_texture = image_from_ground(CAMERA, rotation, 60.0) @ np.linalg.inv(texture_from_en)
        photo = cv2.warpPerspective(texture, photo_from_texture, (640, 480), flags=cv2.INTER_LINEAR)
        plan = plan_rectification(CAMERA, rotation, 60.0, gsd_m=0.15, max_extent_m=(96.0, 72.0))
        view = rectify(photo, plan)
        # The same view straight from the ground texture.
        view_from_texture = np.linalg.inv(texture_from_en @ np.vstack([plan.ground_from_view, [0, 0, 1]]))
        expected = cv2.warpPerspective(texture, view_from_texture, plan.size_px, flags=cv2.INTER_LINEAR)
        inner = (slice(20, -20), slice(20, -20))
        difference = np.abs(view[inner].astype(float) - expected[inner].astype(float))
        assert view.shape[:2] == (plan.size_px[1], plan.size_px[0])
        assert np.median(difference) < 6.0, (pitch_deg, np.median(difference))


def test_a_fine_photo_is_averaged_down_not_aliased() -> None:
    # A 2 cm/px nadir photo of a fine checkerboard into a 15 cm/px view: grey, not moire.
    camera = PinholeCamera.from_hfov(2000, 1500, 2.0 * math.atan(20.0 / 40.0))
    yy, xx = np.mgrid[0:1500, 0:2000]
    photo = np.where((xx // 2 + yy // 2) % 2 == 0, 255, 0).astype(np.uint8)
    photo = np.dstack([photo] * 3)
    rotation = rotation_from_gimbal_angles(0.0, -math.pi / 2, 0.0)
    plan = plan_rectification(camera, rotation, 40.0, gsd_m=0.15, max_extent_m=(96.0, 72.0))
    view = rectify(photo, plan)
    assert view.std() < 12.0 and abs(view.mean() - 127.5) < 10.0


def test_a_camera_that_looks_above_the_horizon_is_refused() -> None:
    # 40 deg up: even the bottom of the 62 deg tall frame looks 9 deg above the horizon.
    rotation = rotation_from_gimbal_angles(0.0, math.radians(40.0), 0.0)
    with pytest.raises(VisionError, match="horizon"):
        view_heading_ned_rad(CAMERA, rotation, 60.0)
    with pytest.raises(VisionError, match=r"horizon|ground"):
        plan_rectification(CAMERA, rotation, 60.0, gsd_m=0.15, max_extent_m=(96.0, 72.0))
    with pytest.raises(VisionError, match="height"):
        ground_from_image(CAMERA, np.eye(3), 0.0)


def test_the_footprint_stops_at_the_off_nadir_limit() -> None:
    rotation = rotation_from_gimbal_angles(0.0, math.radians(-20.0), 0.0)  # 70 deg off nadir
    polygon = usable_footprint(CAMERA, rotation, 50.0, max_off_nadir_rad=math.radians(60.0))
    assert len(polygon) >= 3
    # (the limit is a 48-gon around the circle)
    limit = 50.0 * math.tan(math.radians(60.0)) / math.cos(math.pi / 48)
    assert np.max(np.hypot(polygon[:, 0], polygon[:, 1])) <= limit + 1e-6


def test_the_largest_rectangle_in_a_trapezoid() -> None:
    # 80 m wide at the origin, 180 m wide 100 m ahead: a 96 x 72 rectangle fits from 16 m on.
    trapezoid = np.array([[-40.0, 0.0], [40.0, 0.0], [90.0, 100.0], [-90.0, 100.0]])
    x0, y0, width, height = largest_rectangle(trapezoid, (96.0, 72.0), 0.1)
    assert width * height >= 0.98 * 96.0 * 72.0 and height <= 72.0 + 1e-9 and width <= 96.0 + 1e-9
    assert 13.0 <= y0 <= 16.1  # the nearest place where (nearly) the full size fits
    assert x0 == pytest.approx(-width / 2.0, abs=1e-6)  # centred on the camera's line
    # No cap: the largest rectangle in 40 + 0.8 y wide, 100 m long: y0 = 25, 60 m x 75 m.
    narrow = np.array([[-20.0, 0.0], [20.0, 0.0], [60.0, 100.0], [-60.0, 100.0]])
    x0, y0, width, height = largest_rectangle(narrow, (500.0, 500.0), 0.1)
    assert width * height == pytest.approx(60.0 * 75.0, rel=0.02)


def test_a_resized_camera_sees_the_same_rays() -> None:
    small = CAMERA.resized(320, 240)
    rays_full = np.linalg.inv(CAMERA.matrix) @ np.array([639.5 - 0.5, 0.0 - 0.0, 1.0])
    rays_small = np.linalg.inv(small.matrix) @ np.array([(639.0 + 0.5) / 2 - 0.5, (0.0 + 0.5) / 2 - 0.5, 1.0])
    np.testing.assert_allclose(rays_small, rays_full, atol=1e-12)
    with pytest.raises(VisionError, match="fx_px"):
        PinholeCamera(640, 480, -1.0, 400.0, 319.5, 239.5)


def test_a_match_is_placed_at_the_camera_not_the_view_centre() -> None:
    from uasnav.vision.geometry import similarity_matrix
    from uasnav.vision.records import MatchResult
    from uasnav.vision.rectified import placed_at_camera

    # A 640 x 480 view matched into a 640 x 480 tile at 0.15 m/px, shifted 100 px right, 40 px down
    # (the view's centre 15 m east, 6 m south of the landmark); the camera stands 240 px below
    # the view's centre (a tilted camera, 36 m further south).
    tile_from_live = similarity_matrix(1.0, 0.0, (100.0, 40.0))
    centre = MatchResult("r1c1", 50, 40, 0.8, tile_from_live, (419.5, 279.5), 15.0, -6.0, 0.0, 1.0, 0.7)
    placed = placed_at_camera(centre, (319.5, 479.5), (640, 480), 0.15)
    assert (placed.offset_east_m, placed.offset_north_m) == pytest.approx((15.0, -42.0))
    assert placed.live_center_in_tile_px == pytest.approx((419.5, 519.5))
    assert (placed.num_inliers, placed.confidence, placed.landmark_id) == (40, 0.7, "r1c1")
    unverified = MatchResult.unverified("r0c0", 3)
    assert placed_at_camera(unverified, (0.0, 0.0), (640, 480), 0.15) is unverified
