"""The one module that converts between frames, quaternion orders and geodetic coordinates.

Conventions (written once, used everywhere):

* **World ENU** — PyBullet's world frame: x east, y north, z up, origin at the home point.
* **Local NED** — MAVLink's local frame: x north, y east, z down, same origin.
* **Body FLU** — PyBullet body frame: x forward, y left, z up.
* **Body FRD** — MAVLink/PX4 body frame: x forward, y right, z down.
* Quaternions are stored as numpy arrays. PyBullet orders them ``(x, y, z, w)``; MAVLink's
  ATTITUDE_QUATERNION and MAVSDK order them ``(w, x, y, z)``. Names say which: ``quat_xyzw``,
  ``quat_wxyz``. A quaternion ``world_from_body`` rotates body vectors into the world frame.
* Headings: ``yaw_ned_rad`` is measured from north, clockwise seen from above (compass heading);
  ``yaw_enu_rad`` from east, counter-clockwise. ``yaw_ned = pi/2 - yaw_enu``.
* Geodetic: WGS84 latitude/longitude in degrees (the only degrees inside the package, because
  every geodetic library and file format uses them), altitude in metres above the ellipsoid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uasnav.errors import ConfigError

FloatArray = NDArray[np.float64]

# ENU <-> NED is a swap of the first two axes and a sign flip of the third; the matrix is its own inverse.
NED_FROM_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
ENU_FROM_NED = NED_FROM_ENU
# FLU <-> FRD flips y and z; also its own inverse.
FRD_FROM_FLU = np.diag([1.0, -1.0, -1.0])
FLU_FROM_FRD = FRD_FROM_FLU


def _vec3(v: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(v, dtype=np.float64)
    if arr.shape[-1:] != (3,):
        raise ConfigError(f"{name} must have 3 components as its last axis, got shape {arr.shape}")
    return arr


def ned_from_enu(vector_enu: ArrayLike) -> FloatArray:
    """Vector(s) ``[..., 3]`` in ENU to NED (positions, velocities, accelerations)."""
    v = _vec3(vector_enu, "vector_enu")
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def enu_from_ned(vector_ned: ArrayLike) -> FloatArray:
    """Vector(s) ``[..., 3]`` in NED to ENU."""
    v = _vec3(vector_ned, "vector_ned")
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def frd_from_flu(vector_flu: ArrayLike) -> FloatArray:
    """Body vector(s) ``[..., 3]`` in FLU to FRD (also angular rates)."""
    v = _vec3(vector_flu, "vector_flu")
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


def flu_from_frd(vector_frd: ArrayLike) -> FloatArray:
    """Body vector(s) ``[..., 3]`` in FRD to FLU."""
    v = _vec3(vector_frd, "vector_frd")
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


def enu_from_heading_flu(vector_flu: ArrayLike, yaw_enu_rad: float) -> FloatArray:
    """Vector(s) ``[..., 3]`` in the yaw-only "heading" frame (x forward, y left, z up) to ENU.

    This is how PX4 reads ``MAV_FRAME_BODY_NED`` velocity setpoints: rotated by the heading
    only, so a level "forward" command stays level whatever the current pitch and roll.
    """
    v = _vec3(vector_flu, "vector_flu")
    c, s = math.cos(yaw_enu_rad), math.sin(yaw_enu_rad)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1)


# --- quaternions -------------------------------------------------------------------------------


def quat_wxyz_from_xyzw(quat_xyzw: ArrayLike) -> FloatArray:
    q = np.asarray(quat_xyzw, dtype=np.float64)
    return np.concatenate([q[..., 3:4], q[..., 0:3]], axis=-1)


def quat_xyzw_from_wxyz(quat_wxyz: ArrayLike) -> FloatArray:
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def quat_multiply_wxyz(a_wxyz: ArrayLike, b_wxyz: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b`` (apply b, then a), both ``(w, x, y, z)``."""
    aw, ax, ay, az = np.asarray(a_wxyz, dtype=np.float64)
    bw, bx, by, bz = np.asarray(b_wxyz, dtype=np.float64)
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_normalize(q: ArrayLike) -> FloatArray:
    arr = np.asarray(q, dtype=np.float64)
    norm = float(np.linalg.norm(arr))
    if not math.isfinite(norm) or norm < 1e-12:
        raise ConfigError(f"quaternion must be finite and non-zero, got {arr.tolist()}")
    return arr / norm


def rotation_matrix_from_quat_wxyz(quat_wxyz: ArrayLike) -> FloatArray:
    """3x3 rotation matrix ``frame_from_body`` of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = quat_normalize(quat_wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_wxyz_from_rotation_matrix(matrix: ArrayLike) -> FloatArray:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` from a proper rotation matrix."""
    m = np.asarray(matrix, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s])
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = np.array([(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s])
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = np.array([(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s])
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = np.array([(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s])
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quat_ned_frd_from_enu_flu(quat_enu_from_flu_wxyz: ArrayLike) -> FloatArray:
    """Attitude ``world_from_body`` in ENU/FLU (PyBullet) to NED/FRD (MAVLink), both ``wxyz``."""
    r_enu_flu = rotation_matrix_from_quat_wxyz(quat_enu_from_flu_wxyz)
    return quat_wxyz_from_rotation_matrix(NED_FROM_ENU @ r_enu_flu @ FLU_FROM_FRD)


def quat_enu_flu_from_ned_frd(quat_ned_from_frd_wxyz: ArrayLike) -> FloatArray:
    """Attitude ``world_from_body`` in NED/FRD (MAVLink) to ENU/FLU (PyBullet), both ``wxyz``."""
    r_ned_frd = rotation_matrix_from_quat_wxyz(quat_ned_from_frd_wxyz)
    return quat_wxyz_from_rotation_matrix(ENU_FROM_NED @ r_ned_frd @ FRD_FROM_FLU)


def euler_rpy_from_quat_wxyz(quat_wxyz: ArrayLike) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad, intrinsic Z-Y-X (aerospace) of ``world_from_body``."""
    w, x, y, z = quat_normalize(quat_wxyz)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def quat_wxyz_from_euler_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> FloatArray:
    """Unit quaternion ``(w, x, y, z)`` from intrinsic Z-Y-X (yaw, then pitch, then roll)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def wrap_angle_rad(angle_rad: float) -> float:
    """Wrap to ``[-pi, pi)``."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


def yaw_ned_from_enu(yaw_enu_rad: float) -> float:
    """Heading from north, clockwise, from a yaw measured from east, counter-clockwise."""
    return wrap_angle_rad(math.pi / 2 - yaw_enu_rad)


def yaw_enu_from_ned(yaw_ned_rad: float) -> float:
    return wrap_angle_rad(math.pi / 2 - yaw_ned_rad)


# --- cameras ----------------------------------------------------------------------------------
#
# Camera axes are OpenCV's: x to the image right, y to the image bottom, z along the optical axis.
# A camera's attitude is given as gimbal angles (DJI's XMP ``Gimbal*Degree``, the ``--camera`` CSV,
# a fixed mount on the body): roll, pitch, yaw applied as intrinsic Z-Y-X (yaw, then pitch, then
# roll) to a *gimbal frame* whose x is the optical axis, y the image right and z the image bottom.
# Relative to NED, pitch -90 deg looks straight down and yaw is the compass heading the camera
# looks toward (for a nadir camera, where the image top points); relative to a body's FRD axes the
# same angles describe a mount (pitch -90: the nadir camera, image top toward the nose).

#: columns: the camera's x (right), y (down), z (optical axis) in gimbal axes (x optical axis, y right, z down)
GIMBAL_FROM_CAMERA = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def rotation_from_gimbal_angles(roll_rad: float, pitch_rad: float, yaw_rad: float) -> FloatArray:
    """``parent_from_camera`` (3x3, OpenCV camera axes) of gimbal angles relative to a NED or FRD parent.

    ``R = Rz(yaw) Ry(pitch) Rx(roll) GIMBAL_FROM_CAMERA``: with a NED parent, ``(0, -pi/2, 0)``
    looks straight down with the image top to the north, ``(0, -pi/2, pi/2)`` with it to the east.
    """
    for name, value in (("roll_rad", roll_rad), ("pitch_rad", pitch_rad), ("yaw_rad", yaw_rad)):
        if not math.isfinite(value):
            raise ConfigError(f"gimbal {name} must be finite, got {value!r}")
    parent_from_gimbal = rotation_matrix_from_quat_wxyz(
        quat_wxyz_from_euler_rpy(roll_rad, pitch_rad, yaw_rad)
    )
    return parent_from_gimbal @ GIMBAL_FROM_CAMERA


def gimbal_angles_from_rotation(parent_from_camera: ArrayLike) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad of a camera rotation: the inverse of :func:`rotation_from_gimbal_angles`.

    At pitch +-90 deg yaw and roll turn about the same axis (gimbal lock): roll is then 0 and the
    yaw carries the whole turn, which gives the same rotation back.
    """
    r = np.asarray(parent_from_camera, dtype=np.float64) @ GIMBAL_FROM_CAMERA.T
    cos_pitch = math.hypot(r[0, 0], r[1, 0])
    pitch = math.atan2(-r[2, 0], cos_pitch)
    if cos_pitch < 1e-9:
        return 0.0, pitch, math.atan2(-r[0, 1], r[1, 1])
    return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])


def ned_from_body_camera(ned_from_frd: ArrayLike, frd_from_camera: ArrayLike) -> FloatArray:
    """A body-mounted camera's ``ned_from_camera``: the body attitude (``ned_from_frd``) after the mount."""
    return np.asarray(ned_from_frd, dtype=np.float64) @ np.asarray(frd_from_camera, dtype=np.float64)


def ned_from_level_frd(yaw_ned_rad: float) -> FloatArray:
    """``ned_from_frd`` of a level body (or a gimbal that levels the camera) at a compass heading."""
    c, s = math.cos(yaw_ned_rad), math.sin(yaw_ned_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# --- geodetic ---------------------------------------------------------------------------------

_WGS84_A = 6378137.0
_WGS84_F = 1.0 / 298.257223563
_WGS84_E2 = _WGS84_F * (2.0 - _WGS84_F)


@dataclass(frozen=True)
class GeoReference:
    """The geodetic origin of a local ENU/NED frame (the home point or a world's origin)."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.latitude_deg) and -90.0 <= self.latitude_deg <= 90.0):
            raise ConfigError(f"latitude_deg must be in [-90, 90], got {self.latitude_deg!r}")
        if not (math.isfinite(self.longitude_deg) and -180.0 <= self.longitude_deg <= 180.0):
            raise ConfigError(f"longitude_deg must be in [-180, 180], got {self.longitude_deg!r}")
        if not math.isfinite(self.altitude_m):
            raise ConfigError(f"altitude_m must be finite, got {self.altitude_m!r}")

    def enu_from_geodetic(
        self, latitude_deg: ArrayLike, longitude_deg: ArrayLike, altitude_m: ArrayLike = 0.0
    ) -> FloatArray:
        """ENU metres ``[..., 3]`` of WGS84 points relative to this origin."""
        import pymap3d

        e, n, u = pymap3d.geodetic2enu(
            np.asarray(latitude_deg, dtype=np.float64),
            np.asarray(longitude_deg, dtype=np.float64),
            np.asarray(altitude_m, dtype=np.float64),
            self.latitude_deg,
            self.longitude_deg,
            self.altitude_m,
        )
        return np.stack(np.broadcast_arrays(e, n, u), axis=-1).astype(np.float64)

    def geodetic_from_enu(self, position_enu_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(latitude_deg, longitude_deg, altitude_m) of ENU points ``[..., 3]``."""
        import pymap3d

        p = _vec3(position_enu_m, "position_enu_m")
        lat, lon, alt = pymap3d.enu2geodetic(
            p[..., 0], p[..., 1], p[..., 2], self.latitude_deg, self.longitude_deg, self.altitude_m
        )
        return (
            np.asarray(lat, dtype=np.float64),
            np.asarray(lon, dtype=np.float64),
            np.asarray(alt, dtype=np.float64),
        )

    def geodetic_from_enu_point(
        self, east_m: float, north_m: float, up_m: float
    ) -> tuple[float, float, float]:
        """(latitude_deg, longitude_deg, altitude_m) of one ENU point, in plain floats.

        The same WGS84 transform as :meth:`geodetic_from_enu` (ENU -> ECEF -> geodetic, exact
        to well below a millimetre), written for scalars: telemetry converts a position 50 times
        per simulated second and pymap3d's array path costs ~0.5 ms a call.
        """
        lat0, lon0 = math.radians(self.latitude_deg), math.radians(self.longitude_deg)
        sl0, cl0, so0, co0 = math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0)
        n0 = _WGS84_A / math.sqrt(1.0 - _WGS84_E2 * sl0 * sl0)
        x0 = (n0 + self.altitude_m) * cl0 * co0
        y0 = (n0 + self.altitude_m) * cl0 * so0
        z0 = (n0 * (1.0 - _WGS84_E2) + self.altitude_m) * sl0
        x = x0 - so0 * east_m - sl0 * co0 * north_m + cl0 * co0 * up_m
        y = y0 + co0 * east_m - sl0 * so0 * north_m + cl0 * so0 * up_m
        z = z0 + cl0 * north_m + sl0 * up_m
        lon = math.atan2(y, x)
        p = math.hypot(x, y)
        lat = math.atan2(z, p * (1.0 - _WGS84_E2))
        h = 0.0
        for _ in range(6):  # fixed-point iteration; converges to < 1e-12 rad in 3-4 steps near the surface
            sin_lat = math.sin(lat)
            n = _WGS84_A / math.sqrt(1.0 - _WGS84_E2 * sin_lat * sin_lat)
            h = p / math.cos(lat) - n
            lat = math.atan2(z, p * (1.0 - _WGS84_E2 * n / (n + h)))
        return math.degrees(lat), math.degrees(lon), h

    def ned_from_geodetic(
        self, latitude_deg: ArrayLike, longitude_deg: ArrayLike, altitude_m: ArrayLike = 0.0
    ) -> FloatArray:
        return ned_from_enu(self.enu_from_geodetic(latitude_deg, longitude_deg, altitude_m))

    def geodetic_from_ned(self, position_ned_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        return self.geodetic_from_enu(enu_from_ned(position_ned_m))


__all__ = [
    "ENU_FROM_NED",
    "FLU_FROM_FRD",
    "FRD_FROM_FLU",
    "GIMBAL_FROM_CAMERA",
    "NED_FROM_ENU",
    "GeoReference",
    "enu_from_heading_flu",
    "enu_from_ned",
    "euler_rpy_from_quat_wxyz",
    "flu_from_frd",
    "frd_from_flu",
    "gimbal_angles_from_rotation",
    "ned_from_body_camera",
    "ned_from_enu",
    "ned_from_level_frd",
    "quat_enu_flu_from_ned_frd",
    "quat_multiply_wxyz",
    "quat_ned_frd_from_enu_flu",
    "quat_normalize",
    "quat_wxyz_from_euler_rpy",
    "quat_wxyz_from_rotation_matrix",
    "quat_wxyz_from_xyzw",
    "quat_xyzw_from_wxyz",
    "rotation_from_gimbal_angles",
    "rotation_matrix_from_quat_wxyz",
    "wrap_angle_rad",
    "yaw_enu_from_ned",
    "yaw_ned_from_enu",
]
