"""Shared helpers of the camera tests: synthetic ground textures and scenes per renderer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uasnav.errors import SimError
from uasnav.frames import quat_wxyz_from_euler_rpy
from uasnav.sim import pybullet_scene
from uasnav.sim.ground_mesh import GroundMesh, GroundTexture
from uasnav.sim.state import VehicleState

GSD_M = 0.1
TOP_LEFT = (-120.0, 90.0)  # 240 m x 180 m of ground: 2400 x 1800 px, 3 x 2 tiles of 1024
SIZE_PX = (2400, 1800)
MARKERS_ENU = ((0.0, 0.0), (15.0, 10.0), (-25.0, -12.0), (30.0, -20.0), (-10.0, 20.0), (8.0, -9.0))
MARKER_SIZE_M = 1.0


def state_at(
    position_enu_m: tuple[float, float, float],
    *,
    roll_rad: float = 0.0,
    pitch_rad: float = 0.0,
    yaw_enu_rad: float = math.pi / 2,
    time_s: float = 0.0,
    angular_velocity_flu_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
    velocity_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> VehicleState:
    q = quat_wxyz_from_euler_rpy(roll_rad, pitch_rad, yaw_enu_rad)
    return VehicleState(
        time_s=time_s,
        position_enu_m=position_enu_m,
        velocity_enu_m_s=velocity_enu_m_s,
        quat_enu_flu_wxyz=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
        angular_velocity_flu_rad_s=angular_velocity_flu_rad_s,
        on_ground=False,
    )


def marker_texture() -> GroundTexture:
    """Dark ground with bright 1 m squares centred on MARKERS_ENU (texel-aligned)."""
    width, height = SIZE_PX
    image = np.full((height, width, 3), 20, dtype=np.uint8)
    texture = GroundTexture(image, GSD_M, *TOP_LEFT)
    half_px = round(MARKER_SIZE_M / GSD_M / 2)
    for east, north in MARKERS_ENU:
        col, row = texture.pixel_from_enu(east, north)
        # The marker centre sits on a texel corner: (col + 0.5, row + 0.5) is an integer.
        c0, r0 = round(col + 0.5) - half_px, round(row + 0.5) - half_px
        image[r0 : r0 + 2 * half_px, c0 : c0 + 2 * half_px] = 255
    return texture


def smooth_texture(seed: int = 0) -> GroundTexture:
    """Colourful, smooth ground (features of a few metres) for renderer comparisons."""
    import cv2

    rng = np.random.default_rng(seed)
    width, height = SIZE_PX
    coarse = rng.integers(0, 256, (height // 40, width // 40, 3)).astype(np.uint8)
    image = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC)
    image = cv2.GaussianBlur(image, (0, 0), 8)
    return GroundTexture(np.ascontiguousarray(image), GSD_M, *TOP_LEFT)


def patch_texture() -> GroundTexture:
    """Uniform 6 m colour patches (a fixed palette) for the colour-fidelity test."""
    width, height = SIZE_PX
    palette = np.array(
        [
            [255, 0, 0],
            [0, 255, 0],
            [0, 0, 255],
            [128, 128, 128],
            [250, 250, 250],
            [30, 60, 90],
            [200, 150, 100],
            [5, 5, 5],
        ],
        dtype=np.uint8,
    )
    patch_px = 60
    rows = np.arange(height) // patch_px
    cols = np.arange(width) // patch_px
    index = (rows[:, None] * 3 + cols[None, :]) % len(palette)
    return GroundTexture(np.ascontiguousarray(palette[index]), GSD_M, *TOP_LEFT)


def connect_or_skip(renderer: str, mesh: GroundMesh | None) -> pybullet_scene.PyBulletScene:
    try:
        scene = pybullet_scene.connect(renderer)
    except SimError as error:
        pytest.skip(f"renderer {renderer!r} unavailable here: {error}")
    if mesh is not None:
        pybullet_scene.load_ground(scene, mesh)
    return scene


def refine_corner(gray: np.ndarray, expected_px: np.ndarray) -> np.ndarray:
    """The image corner nearest ``expected_px`` (col, row), refined to sub-pixel by ``cv2.cornerSubPix``."""
    import cv2

    start = np.asarray(expected_px, dtype=np.float32).reshape(1, 1, 2)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 0.01)
    return np.asarray(
        cv2.cornerSubPix(np.asarray(gray, np.float32), start, (4, 4), (-1, -1), criteria)
    ).reshape(2)
