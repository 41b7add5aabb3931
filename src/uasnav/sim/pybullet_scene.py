"""PyBullet client creation, the ground bodies and camera rendering: the scene's PyBullet adapter.

A scene is one PyBullet DIRECT client plus the renderer chosen for its camera:

* ``egl``  — PyBullet's EGL plugin (a GPU, or Mesa llvmpipe on a CPU). The plugin must be
  loaded *before* any body is loaded, so :func:`connect` loads it first.
* ``tiny`` — PyBullet's built-in software TinyRenderer (always available, slower).
* ``warp`` — no PyBullet rendering at all: the camera warps the ground texture directly
  (exact for flat ground, see :mod:`uasnav.sim.camera`); the client still exists for physics.
* ``auto`` — EGL when the plugin loads and renders, else TinyRenderer; logs which.

Both PyBullet renderers are driven with lighting that leaves the texture colour unchanged
(ambient 1, diffuse 0, specular 0, no shadows): EGL ignores light colour and coefficients while
TinyRenderer honours them, so any lighting belongs in the textures or in image post-processing.
Every call passes ``physicsClientId`` so that several scenes can share a process. The EGL
plugin, however, keeps one GL context per *process*: with two EGL clients alive, the first
one's frames no longer show its own ground (measured). So at most one EGL scene exists at a time: ``auto``
falls back to TinyRenderer for the next one, and ``egl`` refuses with a :class:`SimError`.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pkgutil
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import cv2
import numpy as np
import pybullet as p
from numpy.typing import NDArray

from uasnav.errors import SimError
from uasnav.sim.ground_mesh import GroundMesh, ObjectMesh

logger = logging.getLogger(__name__)

RendererName = Literal["auto", "egl", "tiny", "warp"]
ResolvedRenderer = Literal["egl", "tiny", "warp"]
RENDERERS: tuple[str, ...] = get_args(RendererName)

#: The colour (RGB) where no body is drawn, in every renderer (EGL's own clear colour).
BACKGROUND_RGB: tuple[int, int, int] = (178, 178, 204)

_BACKGROUND = np.array(BACKGROUND_RGB, dtype=np.uint8)

# Flat shading: the rendered colour of a texel is the texel (checked by the tests, both renderers).
_FLAT_LIGHTING = {
    "lightDirection": [0.0, 0.0, 1.0],
    "lightColor": [1.0, 1.0, 1.0],
    "lightAmbientCoeff": 1.0,
    "lightDiffuseCoeff": 0.0,
    "lightSpecularCoeff": 0.0,
    "shadow": 0,
}


# Per client: the body count when collision-only planes were last hidden (TinyRenderer only).
_CHECKED_BODY_COUNT: dict[int, int] = {}

# Client ids of live EGL scenes (at most one; see the module docstring). The plugin's state is
# process-global, so this registry has to be too.
_EGL_CLIENTS: set[int] = set()


@dataclass(frozen=True)
class PyBulletScene:
    """A connected PyBullet client and the renderer its camera uses."""

    client_id: int
    renderer: ResolvedRenderer
    egl_plugin_id: int | None = None

    @property
    def is_connected(self) -> bool:
        return bool(p.isConnected(physicsClientId=self.client_id))


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level chatter on fd 1 (the EGL plugin prints GL vendor strings)."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "wb") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _egl_plugin_path() -> str | None:
    loader = pkgutil.get_loader("eglRenderer")
    if loader is None:
        return None
    get_filename = getattr(loader, "get_filename", None)
    return str(get_filename()) if get_filename is not None else None


def _try_load_egl(client_id: int) -> tuple[int | None, str]:
    """Load the EGL plugin into an empty client and check that it renders; (plugin id, why not)."""
    path = _egl_plugin_path()
    if path is None:
        return None, "the eglRenderer module of pybullet is not installed"
    with _quiet_stdout():
        plugin_id = p.loadPlugin(path, "_eglRendererPlugin", physicsClientId=client_id)
    if plugin_id < 0:
        return (
            None,
            f"p.loadPlugin({path!r}) failed (no EGL display: install libegl1, libegl-mesa0, libgl1-mesa-dri)",
        )
    try:
        with _quiet_stdout():
            probe = _camera_image(client_id, "egl", 8, 6, _identity16(), _probe_projection())
    except p.error as error:
        p.unloadPlugin(plugin_id, physicsClientId=client_id)
        return None, f"the EGL plugin loaded but rendering failed: {error}"
    if probe.shape != (6, 8, 3):
        p.unloadPlugin(plugin_id, physicsClientId=client_id)
        return None, f"the EGL plugin rendered an image of shape {probe.shape}, expected (6, 8, 3)"
    return plugin_id, ""


def _identity16() -> list[float]:
    return [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0]


def _probe_projection() -> list[float]:
    return [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, -1.0, -1.0, 0, 0, -0.2, 0]


def connect(renderer: RendererName | str = "auto") -> PyBulletScene:
    """A new PyBullet DIRECT client with ``renderer`` set up (EGL loaded before any body).

    Raises :class:`SimError` for an unknown renderer name, or for ``egl`` when the plugin
    cannot load or render (the message says why and to use ``tiny``/``auto``).
    """
    if renderer not in RENDERERS:
        raise SimError(f"unknown renderer {renderer!r}; choose one of {', '.join(RENDERERS)}")
    client_id = p.connect(p.DIRECT)
    if client_id < 0:
        raise SimError("could not create a PyBullet DIRECT client")
    if renderer in ("warp", "tiny"):
        logger.info("PyBullet client %d: renderer %s", client_id, renderer)
        return PyBulletScene(client_id, renderer)  # type: ignore[arg-type]
    live = {c for c in _EGL_CLIENTS if p.isConnected(physicsClientId=c)}
    _EGL_CLIENTS.intersection_update(live)
    if live:
        plugin_id, why_not = None, f"PyBullet client {min(live)} already renders with EGL in this process"
    else:
        plugin_id, why_not = _try_load_egl(client_id)
    if plugin_id is not None:
        _EGL_CLIENTS.add(client_id)
        # Workaround: with the EGL plugin loaded, a collision-only plane created as the *first*
        # body crashes PyBullet (SIGSEGV, measured). An invisible first body avoids it.
        p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=invisible_visual_shape(client_id),
            basePosition=[0.0, 0.0, 0.0],
            physicsClientId=client_id,
        )
        logger.info("PyBullet client %d: renderer egl (plugin %d)", client_id, plugin_id)
        return PyBulletScene(client_id, "egl", plugin_id)
    if renderer == "egl":
        p.disconnect(physicsClientId=client_id)
        raise SimError(f"renderer 'egl' is not available: {why_not}; use --renderer tiny or auto")
    logger.info("PyBullet client %d: EGL unavailable (%s); renderer tiny", client_id, why_not)
    return PyBulletScene(client_id, "tiny")


def egl_available() -> tuple[bool, str]:
    """Whether EGL loads and renders here (probes in a throw-away client); (ok, why not).

    Answers False while another EGL scene is alive in this process (only one can be).
    """
    live = [c for c in _EGL_CLIENTS if p.isConnected(physicsClientId=c)]
    if live:
        return False, f"PyBullet client {live[0]} already renders with EGL in this process"
    client_id = p.connect(p.DIRECT)
    try:
        plugin_id, why_not = _try_load_egl(client_id)
        if plugin_id is not None:
            p.unloadPlugin(plugin_id, physicsClientId=client_id)
        return plugin_id is not None, why_not
    finally:
        with _quiet_stdout():
            p.disconnect(physicsClientId=client_id)


def disconnect(scene: PyBulletScene) -> None:
    """Close the client (idempotent)."""
    if p.isConnected(physicsClientId=scene.client_id):
        with _quiet_stdout():
            p.disconnect(physicsClientId=scene.client_id)
    _EGL_CLIENTS.discard(scene.client_id)
    _CHECKED_BODY_COUNT.pop(scene.client_id, None)


def invisible_visual_shape(client_id: int) -> int:
    """A visual shape that draws nothing, for bodies that should only collide.

    Pass it as ``baseVisualShapeIndex`` instead of -1. A body *without* a visual shape is a trap
    in both renderers (measured here): both draw its collision shape (TinyRenderer's collision
    plane at z = 0 covers the textured ground; a second vehicle shows up in the frame), and with
    the EGL plugin loaded a collision-only plane created as the first body crashes the process
    (SIGSEGV; :func:`connect` adds an invisible first body to EGL scenes against that). The
    shape is a transparent 0.1 mm sphere 1 km below the body, outside every view of the ground.
    """
    shape = p.createVisualShape(
        p.GEOM_SPHERE,
        radius=1e-4,
        rgbaColor=[0.0, 0.0, 0.0, 0.0],
        visualFramePosition=[0.0, 0.0, -1000.0],
        physicsClientId=client_id,
    )
    if shape < 0:
        raise SimError(f"PyBullet client {client_id} could not create a visual shape (is it connected?)")
    return int(shape)


def load_ground(scene: PyBulletScene, mesh: GroundMesh | ObjectMesh) -> list[int]:
    """Load every tile of a baked ground (or of a 3D scene's objects) as a fixed, visual-only body.

    Returns the body ids. With the ``warp`` renderer nothing needs to be drawn by PyBullet, so
    no ground is loaded, and object meshes are refused: warp renders flat ground only.
    """
    if scene.renderer == "warp":
        if isinstance(mesh, ObjectMesh):
            raise SimError(
                "the 'warp' renderer draws flat ground only (an exact homography) and ignores 3D objects; "
                "render a 3D scene with renderer egl, tiny or auto"
            )
        return []
    body_ids = []
    for tile in mesh.tiles:
        try:
            body_id = p.loadURDF(
                str(tile.urdf_path),
                basePosition=[0.0, 0.0, 0.0],
                useFixedBase=True,
                physicsClientId=scene.client_id,
            )
        except p.error as error:
            raise SimError(f"PyBullet could not load ground tile {tile.urdf_path}: {error}") from None
        # Visual only: make sure nothing can collide with it even if a collision shape sneaks in.
        p.setCollisionFilterGroupMask(body_id, -1, 0, 0, physicsClientId=scene.client_id)
        body_ids.append(body_id)
    # EGL uploads textures on first draw (hundreds of ms); pay that here, not in the first frame.
    if body_ids:
        with _quiet_stdout():
            _camera_image(scene.client_id, scene.renderer, 16, 12, _identity16(), _probe_projection())
    logger.debug("loaded %d tiles of %s into client %d", len(body_ids), mesh.directory, scene.client_id)
    return body_ids


def _camera_image(
    client_id: int,
    renderer: ResolvedRenderer,
    width_px: int,
    height_px: int,
    view_matrix: Sequence[float],
    projection_matrix: Sequence[float],
    under_rgb: NDArray[np.uint8] | None = None,
) -> NDArray[np.uint8]:
    # With the EGL plugin loaded PyBullet renders through it; the flag only matters without it.
    flag = p.ER_BULLET_HARDWARE_OPENGL if renderer == "egl" else p.ER_TINY_RENDERER
    if renderer == "tiny":
        projection_matrix = tiny_renderer_projection(projection_matrix, width_px, height_px)
    _, _, rgba, depth, _ = p.getCameraImage(
        width_px,
        height_px,
        viewMatrix=list(view_matrix),
        projectionMatrix=list(projection_matrix),
        renderer=flag,
        flags=p.ER_NO_SEGMENTATION_MASK,
        physicsClientId=client_id,
        **_FLAT_LIGHTING,
    )
    rgba_image = np.asarray(rgba, dtype=np.uint8).reshape(height_px, width_px, 4)
    image = np.asarray(cv2.cvtColor(rgba_image, cv2.COLOR_RGBA2RGB), dtype=np.uint8)
    if under_rgb is not None:
        # Where nothing was drawn the depth buffer keeps its clear value 1: the image under it shows.
        drawn = np.asarray(np.asarray(depth, dtype=np.float32).reshape(height_px, width_px) < 1.0, np.uint8)
        out = np.array(under_rgb, dtype=np.uint8, copy=True)
        cv2.copyTo(image, drawn, out)
        return out
    if renderer == "tiny":
        # Where nothing was drawn the depth buffer keeps its clear value 1. TinyRenderer clears
        # to white, EGL to BACKGROUND_RGB: paint EGL's colour so both renderers agree.
        empty = np.asarray(depth, dtype=np.float32).reshape(height_px, width_px, 1) >= 1.0
        np.copyto(image, _BACKGROUND, where=empty)
    return image


def tiny_renderer_projection(
    projection_matrix: Sequence[float], width_px: int, height_px: int
) -> list[float]:
    """The projection TinyRenderer needs to put pixel centres where OpenGL puts them.

    TinyRenderer samples pixels at their corners, which shows as the image content sitting
    half a pixel right and up of the OpenGL result (measured with sub-pixel edges, see
    tests/sim/test_camera_geometry.py); shifting the frustum by half a pixel cancels it.
    """
    m = [float(v) for v in projection_matrix]
    if m[11] == 0.0:
        # An orthographic projection (w = 1, e.g. uasnav.sim.orthophoto): shift the translation.
        m[12] -= 1.0 / width_px
        m[13] -= 1.0 / height_px
        return m
    # Column-major: element (row 0, col 2) is m[8], (row 1, col 2) is m[9]; both offset NDC by -value
    # (a perspective projection divides by w = -z_eye).
    m[8] += 1.0 / width_px
    m[9] += 1.0 / height_px
    return m


def _hide_collision_planes(client_id: int) -> None:
    """Make TinyRenderer skip planes that only exist to collide (z-fighting the ground at z = 0).

    TinyRenderer draws a body without a visual shape through a visual made from its collision
    shape; for the vehicle's infinite ground plane that covers the textured ground. Such a plane
    (geometry GEOM_PLANE, no mesh file) is made transparent, once per new body. Bodies built with
    :func:`invisible_visual_shape` never need this.
    """
    count = p.getNumBodies(physicsClientId=client_id)
    if _CHECKED_BODY_COUNT.get(client_id) == count:
        return
    for index in range(count):
        body_id = p.getBodyUniqueId(index, physicsClientId=client_id)
        for shape in p.getVisualShapeData(body_id, physicsClientId=client_id):
            link, geometry, filename, rgba = shape[1], shape[2], shape[4], shape[7]
            if geometry == p.GEOM_PLANE and not filename and rgba[3] > 0:
                p.changeVisualShape(body_id, link, rgbaColor=[1.0, 1.0, 1.0, 0.0], physicsClientId=client_id)
                logger.info(
                    "client %d: collision plane body %d made invisible to TinyRenderer", client_id, body_id
                )
    _CHECKED_BODY_COUNT[client_id] = count


def render_rgb(
    scene: PyBulletScene,
    width_px: int,
    height_px: int,
    view_matrix: Sequence[float],
    projection_matrix: Sequence[float],
) -> NDArray[np.uint8]:
    """Render the scene: ``uint8 [height_px, width_px, 3]`` RGB, row 0 at the top.

    ``view_matrix`` and ``projection_matrix`` are OpenGL 4x4 matrices flattened column-major
    (PyBullet's layout), as built by :mod:`uasnav.sim.camera`.
    """
    if scene.renderer == "warp":
        raise SimError("a 'warp' scene has no PyBullet renderer; the camera renders it by warping the ground")
    if width_px <= 0 or height_px <= 0:
        raise SimError(f"image size must be positive, got {width_px}x{height_px}")
    if scene.renderer == "tiny":
        _hide_collision_planes(scene.client_id)
    return _camera_image(scene.client_id, scene.renderer, width_px, height_px, view_matrix, projection_matrix)


def render_rgb_over(
    scene: PyBulletScene,
    under_rgb: NDArray[np.uint8],
    view_matrix: Sequence[float],
    projection_matrix: Sequence[float],
) -> NDArray[np.uint8]:
    """Render the scene's bodies over ``under_rgb`` (``uint8 [H, W, 3]`` RGB): a new image where
    every pixel nothing was drawn on (depth buffer at its clear value) is ``under_rgb``'s.

    The 3D scene draws its objects this way over the exact homography of the ground under them
    (``uasnav.sim.camera``), so the rasteriser spends nothing on the ground.
    """
    if scene.renderer == "warp":
        raise SimError("a 'warp' scene has no PyBullet renderer to draw bodies with")
    height_px, width_px = under_rgb.shape[:2]
    if scene.renderer == "tiny":
        _hide_collision_planes(scene.client_id)
    return _camera_image(
        scene.client_id, scene.renderer, width_px, height_px, view_matrix, projection_matrix, under_rgb
    )


__all__ = [
    "BACKGROUND_RGB",
    "RENDERERS",
    "PyBulletScene",
    "RendererName",
    "ResolvedRenderer",
    "connect",
    "disconnect",
    "egl_available",
    "invisible_visual_shape",
    "load_ground",
    "render_rgb",
    "render_rgb_over",
    "tiny_renderer_projection",
]
