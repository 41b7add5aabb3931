import math

import numpy as np
import pytest

from uasnav import frames
from uasnav.errors import ConfigError


def test_enu_ned_round_trip_and_axes() -> None:
    v_enu = np.array([1.0, 2.0, 3.0])
    v_ned = frames.ned_from_enu(v_enu)
    np.testing.assert_allclose(v_ned, [2.0, 1.0, -3.0])
    np.testing.assert_allclose(frames.enu_from_ned(v_ned), v_enu)


def test_flu_frd_round_trip() -> None:
    v = np.random.default_rng(0).normal(size=(5, 3))
    np.testing.assert_allclose(frames.flu_from_frd(frames.frd_from_flu(v)), v)


def test_quaternion_orders_round_trip() -> None:
    q_xyzw = np.array([0.1, 0.2, 0.3, 0.9])
    np.testing.assert_allclose(frames.quat_xyzw_from_wxyz(frames.quat_wxyz_from_xyzw(q_xyzw)), q_xyzw)


@pytest.mark.parametrize("yaw_enu", [0.0, 0.5, math.pi / 2, -2.0, 3.0])
def test_attitude_enu_flu_to_ned_frd_heading(yaw_enu: float) -> None:
    q_enu = frames.quat_wxyz_from_euler_rpy(0.0, 0.0, yaw_enu)
    q_ned = frames.quat_ned_frd_from_enu_flu(q_enu)
    roll, pitch, yaw_ned = frames.euler_rpy_from_quat_wxyz(q_ned)
    assert abs(roll) < 1e-9 and abs(pitch) < 1e-9
    assert abs(frames.wrap_angle_rad(yaw_ned - frames.yaw_ned_from_enu(yaw_enu))) < 1e-9
    back = frames.quat_enu_flu_from_ned_frd(q_ned)
    assert min(np.linalg.norm(back - q_enu), np.linalg.norm(back + q_enu)) < 1e-9


def test_attitude_conversion_rotates_vectors_consistently() -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        q_enu = frames.quat_normalize(rng.normal(size=4))
        r_enu = frames.rotation_matrix_from_quat_wxyz(q_enu)
        r_ned = frames.rotation_matrix_from_quat_wxyz(frames.quat_ned_frd_from_enu_flu(q_enu))
        v_flu = rng.normal(size=3)
        np.testing.assert_allclose(
            frames.ned_from_enu(r_enu @ v_flu), r_ned @ frames.frd_from_flu(v_flu), atol=1e-9
        )


def test_pitch_up_nose_is_positive_in_both_frames() -> None:
    # Nose up in FLU is a negative rotation about +y (left); in FRD it is positive about +y (right).
    q_enu = frames.quat_wxyz_from_euler_rpy(0.0, -0.3, 0.0)
    _, pitch_ned, _ = frames.euler_rpy_from_quat_wxyz(frames.quat_ned_frd_from_enu_flu(q_enu))
    assert pitch_ned == pytest.approx(0.3)


def test_euler_quaternion_round_trip() -> None:
    for rpy in [(0.1, -0.2, 0.3), (-1.0, 0.5, -3.0)]:
        np.testing.assert_allclose(
            frames.euler_rpy_from_quat_wxyz(frames.quat_wxyz_from_euler_rpy(*rpy)), rpy, atol=1e-12
        )


def test_georeference_round_trip_metre_scale() -> None:
    geo = frames.GeoReference(40.0, -83.0, 250.0)
    enu = np.array([[100.0, -50.0, 10.0], [-200.0, 150.0, 0.0]])
    lat, lon, alt = geo.geodetic_from_enu(enu)
    np.testing.assert_allclose(geo.enu_from_geodetic(lat, lon, alt), enu, atol=1e-6)
    # 1e-3 deg of latitude is about 111 m north.
    north = geo.enu_from_geodetic(40.001, -83.0, 250.0)[1]
    assert north == pytest.approx(111.0, rel=0.01)
    ned = geo.ned_from_geodetic(lat, lon, alt)
    np.testing.assert_allclose(ned, frames.ned_from_enu(enu), atol=1e-6)


@pytest.mark.parametrize("lat,lon", [(91.0, 0.0), (0.0, 181.0), (math.nan, 0.0)])
def test_georeference_rejects_bad_origin(lat: float, lon: float) -> None:
    with pytest.raises(ConfigError, match="must be"):
        frames.GeoReference(lat, lon)


# --- cameras: gimbal angles (reference/photo-and-log-formats.md section 6) -------------------------


def test_a_nadir_gimbal_looks_down_with_north_up_and_east_right() -> None:
    from uasnav.frames import rotation_from_gimbal_angles

    ned_from_camera = rotation_from_gimbal_angles(0.0, -math.pi / 2, 0.0)
    right, down_image, axis = ned_from_camera.T  # camera x, y, z in NED
    np.testing.assert_allclose(axis, [0.0, 0.0, 1.0], atol=1e-12)  # optical axis: down
    np.testing.assert_allclose(right, [0.0, 1.0, 0.0], atol=1e-12)  # image right: east
    np.testing.assert_allclose(down_image, [-1.0, 0.0, 0.0], atol=1e-12)  # image bottom: south
    # A point 10 m north of the camera, 50 m below, projects above the image centre.
    point_cam = ned_from_camera.T @ np.array([10.0, 0.0, 50.0])
    assert point_cam[2] > 0 and point_cam[1] / point_cam[2] < 0 and abs(point_cam[0]) < 1e-9


def test_gimbal_yaw_is_the_compass_bearing_of_the_image_top_at_nadir() -> None:
    from uasnav.frames import rotation_from_gimbal_angles

    for yaw_deg in (30.0, 90.0, -135.0):
        up_ned = -rotation_from_gimbal_angles(0.0, -math.pi / 2, math.radians(yaw_deg))[:, 1]
        bearing = math.degrees(math.atan2(up_ned[1], up_ned[0]))
        assert bearing == pytest.approx(yaw_deg, abs=1e-9)


def test_gimbal_pitch_tilts_the_optical_axis_toward_the_yaw_heading() -> None:
    from uasnav.frames import rotation_from_gimbal_angles

    axis = rotation_from_gimbal_angles(0.0, math.radians(-70.0), math.radians(90.0))[:, 2]
    # 20 deg off nadir, toward the east; no north component.
    assert math.degrees(math.acos(axis[2])) == pytest.approx(20.0, abs=1e-9)
    assert axis[1] > 0 and abs(axis[0]) < 1e-12
    # Positive roll turns the image right side down (right-hand rule about the optical axis).
    right = rotation_from_gimbal_angles(math.radians(10.0), math.radians(-30.0), 0.0)[:, 0]
    assert right[2] > 0


def test_gimbal_angles_round_trip() -> None:
    from uasnav.frames import gimbal_angles_from_rotation, rotation_from_gimbal_angles

    rng = np.random.default_rng(3)
    for _ in range(50):
        roll, pitch, yaw = rng.uniform(-0.5, 0.5), rng.uniform(-1.5, 0.0), rng.uniform(-3.1, 3.1)
        rotation = rotation_from_gimbal_angles(roll, pitch, yaw)
        np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
        assert np.linalg.det(rotation) == pytest.approx(1.0)
        back = gimbal_angles_from_rotation(rotation)
        np.testing.assert_allclose(back, (roll, pitch, yaw), atol=1e-9)
    # At nadir (gimbal lock) any split still gives the rotation back.
    locked = rotation_from_gimbal_angles(0.2, -math.pi / 2, 0.5)
    np.testing.assert_allclose(
        rotation_from_gimbal_angles(*gimbal_angles_from_rotation(locked)), locked, atol=1e-9
    )


def test_a_nadir_mount_is_the_simulators_downward_camera() -> None:
    from uasnav.frames import FLU_FROM_FRD, rotation_from_gimbal_angles
    from uasnav.sim.camera import BODY_FROM_CAMERA

    frd_from_camera = rotation_from_gimbal_angles(0.0, -math.pi / 2, 0.0)
    np.testing.assert_allclose(FLU_FROM_FRD @ frd_from_camera, BODY_FROM_CAMERA, atol=1e-12)


def test_a_level_body_camera_is_the_gimbal_rotation_at_the_heading() -> None:
    from uasnav.frames import ned_from_body_camera, ned_from_level_frd, rotation_from_gimbal_angles

    mount = rotation_from_gimbal_angles(0.0, math.radians(-70.0), 0.0)
    np.testing.assert_allclose(
        ned_from_body_camera(ned_from_level_frd(0.7), mount),
        rotation_from_gimbal_angles(0.0, math.radians(-70.0), 0.7),
        atol=1e-12,
    )
