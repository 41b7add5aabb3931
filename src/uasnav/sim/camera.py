"""The downward camera: intrinsics, mount, pose, projection, and rendering of frames.

Camera frame (written once): OpenCV axes — x to the image right, y to the image bottom, z along
the optical axis. Pixel ``(col, row)`` integers address pixel *centres* (docs/architecture.md),
so the principal point of a W x H image is ``((W - 1) / 2, (H - 1) / 2)``.

Nadir mount on the body (FLU): the optical axis is body -z (down), the image top is body +x
(forward), the image right is body -y (the vehicle's right). A north-facing vehicle therefore
sees north up and east right, like the north-up landmark tiles. The gimbal mount keeps the same
axes but levels them: roll and pitch are removed, yaw follows the body. ``pitch_deg`` tilts the
camera on its mount in the gimbal convention of :mod:`uasnav.frames` (-90 = straight down, the
default; -70 looks 20 deg ahead of the nadir, toward the nose).

Three renderers give the same image of the flat ground:

* ``egl`` / ``tiny`` render the baked ground mesh through PyBullet (:mod:`.pybullet_scene`);
* ``warp`` maps the ground texture through the exact ground-plane homography
  ``pixel ~ K R_cam_from_world (X - C)`` with ``cv2.warpPerspective`` (flat ground makes this
  exact, and it costs a few milliseconds on a CPU).

Image effects (:mod:`uasnav.image_effects`) are then applied, with motion blur from the body
rates, the vehicle velocity and the exposure time.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from uasnav.config import FrozenModel
from uasnav.errors import SimError
from uasnav.frames import (
    FLU_FROM_FRD,
    euler_rpy_from_quat_wxyz,
    rotation_from_gimbal_angles,
    rotation_matrix_from_quat_wxyz,
)
from uasnav.image_effects import ImageMotion, apply_image_effects, image_motion_from_rates
from uasnav.perturbation import ImageEffects
from uasnav.sim import pybullet_scene
from uasnav.sim.ground_mesh import GroundTexture
from uasnav.sim.state import Frame, VehicleState

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

DEFAULT_WIDTH_PX = 640
DEFAULT_HEIGHT_PX = 480
DEFAULT_ALTITUDE_M = 60.0
DEFAULT_FOOTPRINT_WIDTH_M = 96.0
#: 2 atan(48 / 60) ≈ 77.32 deg: at 60 m the 640x480 footprint is 96 m x 72 m (0.15 m/px).
DEFAULT_HFOV_RAD = 2.0 * math.atan(DEFAULT_FOOTPRINT_WIDTH_M / 2.0 / DEFAULT_ALTITUDE_M)
DEFAULT_HFOV_DEG = math.degrees(DEFAULT_HFOV_RAD)

CameraMount = Literal["body", "gimbal"]

#: body FLU axes of the nadir camera's (x right, y down, z optical axis): columns are camera axes in FLU.
BODY_FROM_CAMERA = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
NADIR_PITCH_DEG = -90.0


def body_from_camera(pitch_rad: float = math.radians(NADIR_PITCH_DEG)) -> FloatArray:
    """FLU columns of a camera mounted at ``pitch_rad`` (gimbal convention; -pi/2: :data:`BODY_FROM_CAMERA`)."""
    return np.asarray(FLU_FROM_FRD @ rotation_from_gimbal_angles(0.0, pitch_rad, 0.0), dtype=np.float64)


# OpenGL eye axes (x right, y up, z backwards) from OpenCV camera axes.
_GL_FROM_CV = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics with square pixels, from resolution and horizontal field of view."""

    width_px: int
    height_px: int
    hfov_rad: float

    def __post_init__(self) -> None:
        if self.width_px < 2 or self.height_px < 2:
            raise SimError(f"camera resolution must be at least 2x2, got {self.width_px}x{self.height_px}")
        if not (0.0 < self.hfov_rad < math.pi * 0.99):
            raise SimError(
                f"horizontal FOV must be in (0, 178) deg, got {math.degrees(self.hfov_rad):.3f} deg"
            )

    @classmethod
    def from_footprint(
        cls, width_px: int, height_px: int, *, footprint_width_m: float, altitude_m: float
    ) -> CameraIntrinsics:
        """The intrinsics whose nadir footprint at ``altitude_m`` is ``footprint_width_m`` wide."""
        if footprint_width_m <= 0 or altitude_m <= 0:
            raise SimError(
                f"footprint width and altitude must be positive, got {footprint_width_m!r} m at {altitude_m!r} m"
            )
        return cls(width_px, height_px, 2.0 * math.atan(footprint_width_m / 2.0 / altitude_m))

    @property
    def focal_px(self) -> float:
        return self.width_px / 2.0 / math.tan(self.hfov_rad / 2.0)

    @property
    def cx_px(self) -> float:
        return (self.width_px - 1) / 2.0

    @property
    def cy_px(self) -> float:
        return (self.height_px - 1) / 2.0

    @property
    def vfov_rad(self) -> float:
        return 2.0 * math.atan(self.height_px / 2.0 / self.focal_px)

    @property
    def matrix(self) -> FloatArray:
        """3x3 K in the pixel-centre convention."""
        f = self.focal_px
        return np.array([[f, 0.0, self.cx_px], [0.0, f, self.cy_px], [0.0, 0.0, 1.0]])

    def footprint_m(self, altitude_m: float) -> tuple[float, float]:
        """(width, height) in metres of the nadir view of flat ground ``altitude_m`` below."""
        return self.width_px * altitude_m / self.focal_px, self.height_px * altitude_m / self.focal_px

    def gsd_m(self, altitude_m: float) -> float:
        """Ground sample distance (m/px) at nadir from ``altitude_m``."""
        return altitude_m / self.focal_px


class CameraConfig(FrozenModel):
    """The downward camera. Degrees only here, in a user-facing field that says so."""

    width_px: int = Field(default=DEFAULT_WIDTH_PX, ge=2, le=8192)
    height_px: int = Field(default=DEFAULT_HEIGHT_PX, ge=2, le=8192)
    hfov_deg: float = Field(default=DEFAULT_HFOV_DEG, gt=1.0, lt=170.0)
    mount: CameraMount = "body"
    pitch_deg: float = Field(
        default=NADIR_PITCH_DEG,
        ge=-90.0,
        le=0.0,
        description="the camera's pitch on its mount: -90 straight down, -70 tilted 20 deg toward the nose",
    )
    rate_hz: float = Field(default=20.0, gt=0.0, le=240.0)
    exposure_time_s: float = Field(default=0.004, ge=0.0, le=0.5, description="shutter time for motion blur")
    offset_flu_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # 0.1 m clips the vehicle's own collision box around the camera in renderers that draw it.
    near_m: float = Field(default=0.1, gt=0.0)
    far_m: float = Field(default=2000.0, gt=0.0)

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics(self.width_px, self.height_px, math.radians(self.hfov_deg))


@dataclass(frozen=True)
class CameraPose:
    """Where the camera is: optical centre in ENU and ``world_from_camera`` (OpenCV axes)."""

    position_enu_m: FloatArray  # [3]
    world_from_camera: FloatArray  # [3, 3], columns = camera x, y, z in ENU


def camera_pose(
    state: VehicleState,
    *,
    mount: CameraMount = "body",
    offset_flu_m: ArrayLike = (0.0, 0.0, 0.0),
    pitch_rad: float = math.radians(NADIR_PITCH_DEG),
) -> CameraPose:
    """The camera pose of a vehicle state (pure function); ``pitch_rad`` the mount's pitch."""
    world_from_body = rotation_matrix_from_quat_wxyz(state.quat_enu_flu_wxyz)
    position = np.asarray(state.position_enu_m, dtype=np.float64) + world_from_body @ np.asarray(
        offset_flu_m, dtype=np.float64
    )
    if mount == "body":
        world_from_mount = world_from_body
    elif mount == "gimbal":
        _, _, yaw_enu_rad = euler_rpy_from_quat_wxyz(state.quat_enu_flu_wxyz)
        c, s = math.cos(yaw_enu_rad), math.sin(yaw_enu_rad)
        world_from_mount = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    else:
        raise SimError(f"unknown camera mount {mount!r}; choose 'body' or 'gimbal'")
    mounted = BODY_FROM_CAMERA if pitch_rad == math.radians(NADIR_PITCH_DEG) else body_from_camera(pitch_rad)
    return CameraPose(position, world_from_mount @ mounted)


def view_matrix_gl(pose: CameraPose) -> list[float]:
    """OpenGL view matrix (world -> eye), flattened column-major for PyBullet."""
    gl_from_world = _GL_FROM_CV @ pose.world_from_camera.T
    view = np.eye(4)
    view[:3, :3] = gl_from_world
    view[:3, 3] = -gl_from_world @ pose.position_enu_m
    return [float(v) for v in view.T.reshape(-1)]


def projection_matrix_gl(intrinsics: CameraIntrinsics, near_m: float, far_m: float) -> list[float]:
    """OpenGL projection matrix of the intrinsics (symmetric frustum), flattened column-major."""
    if not (0.0 < near_m < far_m):
        raise SimError(f"need 0 < near_m < far_m, got near_m={near_m!r}, far_m={far_m!r}")
    proj = np.zeros((4, 4))
    proj[0, 0] = 2.0 * intrinsics.focal_px / intrinsics.width_px
    proj[1, 1] = 2.0 * intrinsics.focal_px / intrinsics.height_px
    proj[2, 2] = -(far_m + near_m) / (far_m - near_m)
    proj[2, 3] = -2.0 * far_m * near_m / (far_m - near_m)
    proj[3, 2] = -1.0
    return [float(v) for v in proj.T.reshape(-1)]


def project_ground_point(
    point_enu_m: ArrayLike, pose: CameraPose, intrinsics: CameraIntrinsics
) -> tuple[float, float] | None:
    """Expected pixel ``(col, row)`` of an ENU point, or ``None`` when it is behind the camera."""
    point_cam = pose.world_from_camera.T @ (np.asarray(point_enu_m, dtype=np.float64) - pose.position_enu_m)
    if point_cam[2] <= 1e-9:
        return None
    f = intrinsics.focal_px
    return (
        float(f * point_cam[0] / point_cam[2] + intrinsics.cx_px),
        float(f * point_cam[1] / point_cam[2] + intrinsics.cy_px),
    )


def image_from_ground_homography(pose: CameraPose, intrinsics: CameraIntrinsics) -> FloatArray:
    """3x3 ``H`` with ``pixel ~ H @ (east_m, north_m, 1)`` for points on the ground z = 0."""
    c = pose.position_enu_m
    ground_to_offset = np.array([[1.0, 0.0, -c[0]], [0.0, 1.0, -c[1]], [0.0, 0.0, -c[2]]])
    return intrinsics.matrix @ pose.world_from_camera.T @ ground_to_offset


def warp_ground_view(
    texture: GroundTexture,
    pose: CameraPose,
    intrinsics: CameraIntrinsics,
    *,
    background_rgb: tuple[int, int, int] = pybullet_scene.BACKGROUND_RGB,
) -> NDArray[np.uint8]:
    """Exact render of flat textured ground: ``uint8 [H, W, 3]`` RGB (bilinear texture sampling).

    Pixels whose ray misses the ground (above the horizon, or a camera below z = 0) and pixels
    outside the texture get ``background_rgb``, as PyBullet's clear colour.
    """
    width, height = intrinsics.width_px, intrinsics.height_px
    if pose.position_enu_m[2] <= 0.0:
        return np.full((height, width, 3), background_rgb, dtype=np.uint8)
    gsd = texture.gsd_m
    # ENU of texture pixel centres: (e, n, 1) = A (c, r, 1).
    enu_from_texture = np.array(
        [
            [gsd, 0.0, texture.top_left_east_m + 0.5 * gsd],
            [0.0, -gsd, texture.top_left_north_m - 0.5 * gsd],
            [0.0, 0.0, 1.0],
        ]
    )
    image_from_texture = image_from_ground_homography(pose, intrinsics) @ enu_from_texture
    image: NDArray[np.uint8] = np.asarray(
        cv2.warpPerspective(
            texture.image_rgb,
            image_from_texture,
            (width, height),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=tuple(int(v) for v in background_rgb),
        ),
        dtype=np.uint8,
    )
    # The ray of pixel (u, v) points down iff its world z < 0; that z is linear in (u, v).
    ray_z = (pose.world_from_camera @ np.linalg.inv(intrinsics.matrix))[2]
    corners = np.array([[0, 0, 1], [width - 1, 0, 1], [0, height - 1, 1], [width - 1, height - 1, 1]], float)
    if np.any(corners @ ray_z >= -1e-9):
        u = np.arange(width, dtype=np.float64)[None, :]
        v = np.arange(height, dtype=np.float64)[:, None]
        misses = ray_z[0] * u + ray_z[1] * v + ray_z[2] >= -1e-9
        image[misses] = background_rgb
    return image


def image_motion(
    state: VehicleState,
    pose: CameraPose,
    intrinsics: CameraIntrinsics,
    *,
    mount: CameraMount,
    exposure_time_s: float,
) -> ImageMotion:
    """Image motion during the exposure from the body rates and velocity (pure function).

    A gimbal cancels roll and pitch rates, so only the yaw rate rotates its image.
    """
    world_from_body = rotation_matrix_from_quat_wxyz(state.quat_enu_flu_wxyz)
    omega_world = world_from_body @ np.asarray(state.angular_velocity_flu_rad_s, dtype=np.float64)
    if mount == "gimbal":
        omega_world = np.array([0.0, 0.0, omega_world[2]])
    omega_cam = pose.world_from_camera.T @ omega_world
    velocity_cam = pose.world_from_camera.T @ np.asarray(state.velocity_enu_m_s, dtype=np.float64)
    # Depth of the ground along the optical axis (flat ground): altitude / cos(tilt).
    axis_z = pose.world_from_camera[2, 2]
    depth_m = pose.position_enu_m[2] / -axis_z if axis_z < -1e-6 and pose.position_enu_m[2] > 0 else math.inf
    return image_motion_from_rates(
        omega_cam,
        intrinsics.focal_px,
        exposure_time_s,
        velocity_cam_m_s=velocity_cam,
        depth_m=depth_m,
        center_px=(intrinsics.cx_px, intrinsics.cy_px),
    )


class DownwardCamera:
    """Renders :class:`Frame` s of the ground below a vehicle state, with image effects applied.

    ``scene`` decides the renderer (``egl``, ``tiny`` or ``warp``). ``ground`` is the texture the
    ``warp`` renderer samples (PyBullet renderers draw the meshes loaded into the scene, see
    :func:`uasnav.sim.pybullet_scene.load_ground`). ``ground_by_warp`` with a PyBullet renderer:
    the ground is ``ground``'s exact homography and the renderer draws only the bodies in the
    scene over it (the 3D scene's objects, whose ground is not loaded as meshes): the flat
    ground costs the rasteriser nothing. Randomness (noise, rain, snow) comes from a generator
    seeded by ``seed``, so a run is reproducible frame for frame.
    """

    def __init__(
        self,
        scene: pybullet_scene.PyBulletScene,
        config: CameraConfig | None = None,
        *,
        ground: GroundTexture | None = None,
        effects: ImageEffects | None = None,
        seed: int | np.random.SeedSequence = 0,
        ground_by_warp: bool = False,
    ) -> None:
        self.scene = scene
        self.config = config if config is not None else CameraConfig()
        self.intrinsics = self.config.intrinsics
        self.effects = effects if effects is not None else ImageEffects()
        if (scene.renderer == "warp" or ground_by_warp) and ground is None:
            raise SimError(
                "warping the ground needs the ground texture: pass ground=GroundTexture.from_mosaic(...)"
            )
        self.ground = ground
        self.ground_by_warp = ground_by_warp and scene.renderer != "warp"
        seed_seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        self._rng = np.random.default_rng(seed_seq)
        self._projection = projection_matrix_gl(self.intrinsics, self.config.near_m, self.config.far_m)

    @property
    def renderer(self) -> str:
        return self.scene.renderer

    def pose(self, state: VehicleState) -> CameraPose:
        return camera_pose(
            state,
            mount=self.config.mount,
            offset_flu_m=self.config.offset_flu_m,
            pitch_rad=math.radians(self.config.pitch_deg),
        )

    def render_rgb(self, state: VehicleState) -> NDArray[np.uint8]:
        """The clean rendered view, ``uint8 [H, W, 3]`` RGB, before image effects."""
        pose = self.pose(state)
        if self.scene.renderer == "warp":
            if self.ground is None:  # only if someone cleared it after construction
                raise SimError("the 'warp' renderer needs the ground texture (DownwardCamera.ground)")
            return warp_ground_view(self.ground, pose, self.intrinsics)
        if self.ground_by_warp:
            if self.ground is None:
                raise SimError("the ground is warped from DownwardCamera.ground, which is gone")
            under = warp_ground_view(self.ground, pose, self.intrinsics)
            return pybullet_scene.render_rgb_over(self.scene, under, view_matrix_gl(pose), self._projection)
        return pybullet_scene.render_rgb(
            self.scene,
            self.intrinsics.width_px,
            self.intrinsics.height_px,
            view_matrix_gl(pose),
            self._projection,
        )

    def render(self, state: VehicleState) -> Frame:
        """A frame of ``state``: BGR uint8 ``[H, W, 3]`` with effects, stamped ``state.time_s``."""
        pose = self.pose(state)
        rgb = self.render_rgb(state)
        motion = None
        if self.effects.motion_blur and self.config.exposure_time_s > 0:
            motion = image_motion(
                state,
                pose,
                self.intrinsics,
                mount=self.config.mount,
                exposure_time_s=self.config.exposure_time_s,
            )
        readout = None
        if self.effects.rolling_shutter_s > 0:
            # The image motion over the sensor's readout: the rows see it at different moments.
            readout = image_motion(
                state,
                pose,
                self.intrinsics,
                mount=self.config.mount,
                exposure_time_s=self.effects.rolling_shutter_s,
            )
        image_bgr = np.asarray(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), dtype=np.uint8)  # 25x a ::-1 copy
        image_bgr = apply_image_effects(
            image_bgr, self.effects, self._rng, motion=motion, readout_motion=readout, order="bgr"
        )
        return Frame(timestamp_s=state.time_s, image_bgr=image_bgr)


__all__ = [
    "BODY_FROM_CAMERA",
    "DEFAULT_ALTITUDE_M",
    "DEFAULT_HFOV_DEG",
    "DEFAULT_HFOV_RAD",
    "NADIR_PITCH_DEG",
    "CameraConfig",
    "CameraIntrinsics",
    "CameraMount",
    "CameraPose",
    "DownwardCamera",
    "body_from_camera",
    "camera_pose",
    "image_from_ground_homography",
    "image_motion",
    "project_ground_point",
    "projection_matrix_gl",
    "view_matrix_gl",
    "warp_ground_view",
]
