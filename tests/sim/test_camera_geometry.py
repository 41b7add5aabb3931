"""Camera geometry: intrinsics, the pure projection, and rendered markers at their expected pixels."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _camera_support import (
    MARKER_SIZE_M,
    MARKERS_ENU,
    connect_or_skip,
    marker_texture,
    state_at,
)

from uasnav.errors import SimError
from uasnav.sim import pybullet_scene
from uasnav.sim.camera import (
    DEFAULT_HFOV_DEG,
    CameraConfig,
    CameraIntrinsics,
    DownwardCamera,
    camera_pose,
    image_from_ground_homography,
    project_ground_point,
)
from uasnav.sim.ground_mesh import bake_ground_mesh

RENDERERS = ("egl", "tiny", "warp")

BODY_POSES = (
    dict(position_enu_m=(0.0, 0.0, 60.0)),
    dict(position_enu_m=(12.0, -7.0, 55.0), yaw_enu_rad=0.7),
    dict(position_enu_m=(-20.0, 15.0, 45.0), roll_rad=0.12, pitch_rad=-0.1, yaw_enu_rad=2.5),
    dict(position_enu_m=(5.0, 5.0, 70.0), roll_rad=-0.2, pitch_rad=0.15, yaw_enu_rad=-1.0),
)


def test_default_intrinsics_give_the_landmark_tile_footprint() -> None:
    intrinsics = CameraConfig().intrinsics
    assert (intrinsics.width_px, intrinsics.height_px) == (640, 480)
    assert abs(DEFAULT_HFOV_DEG - 77.3196) < 1e-3
    width_m, height_m = intrinsics.footprint_m(60.0)
    assert width_m == pytest.approx(96.0, abs=1e-9)
    assert height_m == pytest.approx(72.0, abs=1e-9)
    assert intrinsics.gsd_m(60.0) == pytest.approx(0.15, abs=1e-12)
    same = CameraIntrinsics.from_footprint(640, 480, footprint_width_m=96.0, altitude_m=60.0)
    assert same.focal_px == pytest.approx(intrinsics.focal_px)
    assert intrinsics.focal_px == pytest.approx(400.0)
    assert math.degrees(intrinsics.vfov_rad) == pytest.approx(2 * math.degrees(math.atan(36 / 60)))


def test_intrinsics_reject_bad_values_with_a_message() -> None:
    with pytest.raises(SimError, match="FOV"):
        CameraIntrinsics(640, 480, 0.0)
    with pytest.raises(SimError, match="resolution"):
        CameraIntrinsics(1, 480, 1.0)


def test_nadir_projection_north_up_east_right() -> None:
    intrinsics = CameraConfig().intrinsics
    pose = camera_pose(state_at((10.0, 20.0, 60.0)))  # facing north (yaw_enu = pi/2)
    col, row = project_ground_point((10.0, 20.0, 0.0), pose, intrinsics)  # type: ignore[misc]
    assert (col, row) == pytest.approx((319.5, 239.5))
    # 15 m east = 100 px right; 15 m north = 100 px up; the image corners are 48 m / 36 m off.
    assert project_ground_point((25.0, 20.0, 0.0), pose, intrinsics) == pytest.approx((419.5, 239.5))
    assert project_ground_point((10.0, 35.0, 0.0), pose, intrinsics) == pytest.approx((319.5, 139.5))
    assert project_ground_point((10.0 - 48.0, 20.0 + 36.0, 0.0), pose, intrinsics) == pytest.approx(
        (-0.5, -0.5)
    )
    # Facing east, north is to the left of the image.
    east_pose = camera_pose(state_at((10.0, 20.0, 60.0), yaw_enu_rad=0.0))
    assert project_ground_point((10.0, 35.0, 0.0), east_pose, intrinsics) == pytest.approx((219.5, 239.5))
    # A point above the camera is behind it.
    assert project_ground_point((10.0, 20.0, 80.0), pose, intrinsics) is None


def test_body_mount_tilts_with_the_vehicle_and_gimbal_stays_level() -> None:
    intrinsics = CameraConfig().intrinsics
    # FLU pitch -0.1 rad is nose up: the belly, and the optical axis, turn forward (north), so
    # the point straight below appears towards the image bottom.
    tilted = state_at((0.0, 0.0, 60.0), pitch_rad=-0.1)
    col, row = project_ground_point((0.0, 0.0, 0.0), camera_pose(tilted), intrinsics)  # type: ignore[misc]
    assert col == pytest.approx(319.5, abs=1e-9)
    assert row - 239.5 == pytest.approx(400.0 * math.tan(0.1), rel=1e-9)
    col, row = project_ground_point((0.0, 0.0, 0.0), camera_pose(tilted, mount="gimbal"), intrinsics)  # type: ignore[misc]
    assert (col, row) == pytest.approx((319.5, 239.5))
    # FLU roll +0.1 rad lowers the right side: the belly and the optical axis turn left, so the
    # point straight below appears right of the centre.
    rolled = state_at((0.0, 0.0, 60.0), roll_rad=0.1)
    col, _ = project_ground_point((0.0, 0.0, 0.0), camera_pose(rolled), intrinsics)  # type: ignore[misc]
    assert col - 319.5 == pytest.approx(400.0 * math.tan(0.1), rel=1e-9)


def test_a_pitched_mount_looks_ahead_of_the_vehicle() -> None:
    intrinsics = CameraConfig().intrinsics
    # -70 deg: the optical axis meets the ground 60 tan(20 deg) = 21.8 m ahead (north, the nose).
    pose = camera_pose(state_at((0.0, 0.0, 60.0)), pitch_rad=math.radians(-70.0))
    ahead = 60.0 * math.tan(math.radians(20.0))
    assert project_ground_point((0.0, ahead, 0.0), pose, intrinsics) == pytest.approx((319.5, 239.5))
    # Image right stays the vehicle's right (east), and the ground under the vehicle is low in the image.
    col, _ = project_ground_point((5.0, ahead, 0.0), pose, intrinsics)  # type: ignore[misc]
    assert col > 319.5
    _, row = project_ground_point((0.0, 0.0, 0.0), pose, intrinsics)  # type: ignore[misc]
    assert row - 239.5 == pytest.approx(400.0 * math.tan(math.radians(20.0)), rel=1e-9)
    assert CameraConfig(pitch_deg=-70.0).pitch_deg == -70.0
    with pytest.raises(ValueError):
        CameraConfig(pitch_deg=10.0)  # above the horizon


def test_the_simulators_camera_is_the_rectifications_camera_model() -> None:
    """The agent rectifies with gimbal angles (uasnav.frames) what the simulator renders with its mount."""
    from uasnav.frames import (
        NED_FROM_ENU,
        ned_from_body_camera,
        quat_ned_frd_from_enu_flu,
        rotation_from_gimbal_angles,
        rotation_matrix_from_quat_wxyz,
    )
    from uasnav.vision.rectify import PinholeCamera, ground_from_image, ground_points

    intrinsics = CameraConfig().intrinsics
    camera = PinholeCamera(
        640, 480, intrinsics.focal_px, intrinsics.focal_px, intrinsics.cx_px, intrinsics.cy_px
    )
    for pitch_deg, pose_kwargs in ((-70.0, BODY_POSES[2]), (-60.0, BODY_POSES[3]), (-90.0, BODY_POSES[1])):
        state = state_at(**pose_kwargs)  # type: ignore[arg-type]
        pose = camera_pose(state, pitch_rad=math.radians(pitch_deg))
        ned_from_frd = rotation_matrix_from_quat_wxyz(quat_ned_frd_from_enu_flu(state.quat_enu_flu_wxyz))
        ned_from_camera = ned_from_body_camera(
            ned_from_frd, rotation_from_gimbal_angles(0.0, math.radians(pitch_deg), 0.0)
        )
        np.testing.assert_allclose(NED_FROM_ENU @ pose.world_from_camera, ned_from_camera, atol=1e-12)
        east0, north0, height = pose.position_enu_m
        pixels = np.array([[100.0, 400.0], [319.5, 239.5], [600.0, 450.0]])
        ground, sees = ground_points(ground_from_image(camera, ned_from_camera, height), pixels)
        for (col, row), (east, north), seen in zip(pixels, ground, sees, strict=True):
            if seen:
                back = project_ground_point((east0 + east, north0 + north, 0.0), pose, intrinsics)
                assert back == pytest.approx((col, row), abs=1e-6)


def test_ground_homography_equals_point_projection() -> None:
    intrinsics = CameraConfig().intrinsics
    rng = np.random.default_rng(3)
    for pose_kwargs in BODY_POSES:
        pose = camera_pose(state_at(**pose_kwargs))  # type: ignore[arg-type]
        homography = image_from_ground_homography(pose, intrinsics)
        for east, north in rng.uniform(-30, 30, (20, 2)):
            expected = project_ground_point((east, north, 0.0), pose, intrinsics)
            h = homography @ np.array([east, north, 1.0])
            assert expected is not None
            assert (h[0] / h[2], h[1] / h[2]) == pytest.approx(expected, abs=1e-9)


@pytest.fixture(scope="module")
def marker_mesh(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    texture = marker_texture()
    return texture, bake_ground_mesh(texture, tmp_path_factory.mktemp("marker_ground"))


@pytest.fixture(scope="module", params=RENDERERS)
def marker_scene(request: pytest.FixtureRequest, marker_mesh):  # type: ignore[no-untyped-def]
    texture, mesh = marker_mesh
    scene = connect_or_skip(request.param, mesh)
    yield scene, texture
    pybullet_scene.disconnect(scene)


def _marker_centroid(rgb: np.ndarray, expected: tuple[float, float], window_px: int) -> tuple[float, float]:
    """Intensity-weighted centroid (col, row) of the bright marker near ``expected``."""
    gray = rgb.astype(np.float64).mean(axis=2) - 20.0
    c0, r0 = round(expected[0]) - window_px, round(expected[1]) - window_px
    patch = np.clip(gray[r0 : r0 + 2 * window_px + 1, c0 : c0 + 2 * window_px + 1], 0.0, None)
    rows, cols = np.mgrid[0 : patch.shape[0], 0 : patch.shape[1]]
    total = patch.sum()
    assert total > 0, f"no marker near pixel {expected}"
    return c0 + float((patch * cols).sum() / total), r0 + float((patch * rows).sum() / total)


@pytest.mark.parametrize("mount", ["body", "gimbal"])
def test_rendered_markers_land_on_their_expected_pixels(marker_scene, mount: str) -> None:  # type: ignore[no-untyped-def]
    scene, texture = marker_scene
    camera = DownwardCamera(scene, CameraConfig(mount=mount), ground=texture)
    intrinsics = camera.intrinsics
    checked = 0
    worst = 0.0
    for pose_kwargs in BODY_POSES:
        state = state_at(**pose_kwargs)  # type: ignore[arg-type]
        rgb = camera.render_rgb(state)
        assert rgb.shape == (480, 640, 3)
        pose = camera.pose(state)
        for east, north in MARKERS_ENU:
            expected = project_ground_point((east, north, 0.0), pose, intrinsics)
            if expected is None or not (20 <= expected[0] <= 619 and 20 <= expected[1] <= 459):
                continue
            window = math.ceil(MARKER_SIZE_M * intrinsics.focal_px / pose.position_enu_m[2]) + 4
            got = _marker_centroid(rgb, expected, window)
            error_px = math.hypot(got[0] - expected[0], got[1] - expected[1])
            worst = max(worst, error_px)
            assert error_px < 1.0, (
                f"{scene.renderer}/{mount}: marker ({east}, {north}) at {got}, expected {expected} "
                f"(pose {pose_kwargs})"
            )
            checked += 1
    assert checked >= 12, f"only {checked} markers were in view"


def test_subpixel_edge_position_agrees_across_renderers(marker_scene) -> None:  # type: ignore[no-untyped-def]
    """Averaged over sub-pixel phases, a straight ground edge lands where the model says (< 0.25 px)."""
    scene, texture = marker_scene
    camera = DownwardCamera(scene, ground=texture)
    errors = []
    for k in range(8):
        # The west edge of the marker at (0, 0) (a texel edge at east = -0.5 m), seen from 30 m.
        east0 = -0.5 + 0.37 * k / 8
        state = state_at((east0 - 3.0, 0.0, 30.0))
        rgb = camera.render_rgb(state).astype(np.float64).mean(axis=2)
        pose = camera.pose(state)
        edge = project_ground_point((-0.5, 0.0, 0.0), pose, camera.intrinsics)
        assert edge is not None
        row = round(edge[1])
        # Inside the marker rows the profile is dark | bright: the count of dark pixels locates the edge.
        c0 = round(edge[0]) - 6
        profile = (rgb[row - 2 : row + 3, c0 : c0 + 12] - 20.0) / (255.0 - 20.0)
        measured = c0 + float(np.mean(12 - profile.sum(axis=1))) - 0.5
        errors.append(measured - edge[0])
    assert abs(float(np.mean(errors))) < 0.25, f"{scene.renderer}: mean edge error {np.mean(errors):.3f} px"
