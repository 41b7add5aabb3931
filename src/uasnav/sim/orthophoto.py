"""Orthophotos of the 3D scene: "true ortho" and "perspective ortho" reference imagery (issue 14).

Which reference tiles a world has, and why: landmark tiles are cut from the world's reference
mosaic, which the procedural renderer draws straight down — every roof on its footprint, no
wall visible. That is a **true orthophoto** (what orthorectification on a surface model
gives), and it stays the default: a satellite basemap is an orthophoto or close to one.

Most real basemaps are orthorectified on the *bare-earth* terrain only, so whatever stands
above it keeps the lean of the oblique view: roofs are displaced away from the satellite by
``height * tan(off-nadir angle)`` and the walls facing the satellite show. That is a
**perspective ortho**; :func:`render_orthophoto` renders one from the 3D scene with a parallel
projection along the satellite's line of sight (an orthographic camera with a shear), and
:func:`perspective_ortho_world` writes a copy of a world whose reference mosaic and landmark
tiles are that image. Flight conditions are untouched; the copy shares their files (hard links).

Convention: ``lean_azimuth_deg`` is the compass bearing from the scene *to* the satellite,
``lean_deg`` its off-nadir angle; a point at height ``z`` lands ``z tan(lean)`` metres from its
footprint, away from the satellite.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import SimError
from uasnav.sim import pybullet_scene
from uasnav.sim.camera import camera_pose, view_matrix_gl
from uasnav.sim.world_scene import load_scene, nadir_state, prepare_scene

logger = logging.getLogger(__name__)

_EYE_HEIGHT_M = 300.0  # above every object; the parallel projection does not depend on it
_NEAR_M, _FAR_M = 1.0, 600.0
MAX_LEAN_DEG = 45.0


def lean_vector(lean_deg: float, lean_azimuth_deg: float) -> NDArray[np.float64]:
    """Ground displacement (east, north) per metre of height: ``tan(lean)`` away from the satellite."""
    if not (0.0 <= lean_deg <= MAX_LEAN_DEG):
        raise SimError(f"lean_deg must be in [0, {MAX_LEAN_DEG:g}] deg, got {lean_deg!r}")
    t = math.tan(math.radians(lean_deg))
    az = math.radians(lean_azimuth_deg)
    return np.array([-t * math.sin(az), -t * math.cos(az)])


def oblique_ortho_projection_gl(
    half_width_m: float, half_height_m: float, eye_height_m: float, lean_enu: NDArray[np.float64]
) -> list[float]:
    """Column-major 4x4: an orthographic box sheared so that ``(x, y, z)`` lands at ``(x, y) + z * lean``.

    For a view looking straight down from ``eye_height_m`` with image up = north: eye x = east,
    eye y = north, and height above ground = ``eye_z + eye_height_m``.
    """
    kx, ky = float(lean_enu[0]), float(lean_enu[1])
    proj = np.zeros((4, 4))
    proj[0, 0] = 1.0 / half_width_m
    proj[0, 2] = kx / half_width_m
    proj[0, 3] = kx * eye_height_m / half_width_m
    proj[1, 1] = 1.0 / half_height_m
    proj[1, 2] = ky / half_height_m
    proj[1, 3] = ky * eye_height_m / half_height_m
    proj[2, 2] = -2.0 / (_FAR_M - _NEAR_M)
    proj[2, 3] = -(_FAR_M + _NEAR_M) / (_FAR_M - _NEAR_M)
    proj[3, 3] = 1.0
    return [float(v) for v in proj.T.reshape(-1)]


def render_ortho_view(
    scene: pybullet_scene.PyBulletScene,
    bounds_enu_m: tuple[float, float, float, float],
    gsd_m: float,
    *,
    lean_deg: float = 0.0,
    lean_azimuth_deg: float = 0.0,
) -> NDArray[np.uint8]:
    """RGB ``uint8 [H, W, 3]`` parallel projection of a loaded scene onto ``(west, south, east, north)``.

    Pixel ``(c, r)`` sees the ground point ``(west + (c + 0.5) gsd, north - (r + 0.5) gsd)``
    (the mosaic convention), and an object point at height z the ground point it leans onto.
    """
    west, south, east, north = bounds_enu_m
    width_px, height_px = round((east - west) / gsd_m), round((north - south) / gsd_m)
    if width_px < 2 or height_px < 2:
        raise SimError(
            f"orthophoto of {east - west:g} m x {north - south:g} m at {gsd_m:g} m/px is too small"
        )
    cx, cy = 0.5 * (west + east), 0.5 * (south + north)
    pose = camera_pose(nadir_state(cx, cy, altitude_m=_EYE_HEIGHT_M))
    projection = oblique_ortho_projection_gl(
        0.5 * width_px * gsd_m,
        0.5 * height_px * gsd_m,
        _EYE_HEIGHT_M,
        lean_vector(lean_deg, lean_azimuth_deg),
    )
    return pybullet_scene.render_rgb(scene, width_px, height_px, view_matrix_gl(pose), projection)


def render_orthophoto(
    world: Any,
    condition: Any = None,
    *,
    lean_deg: float = 8.0,
    lean_azimuth_deg: float = 135.0,
    renderer: str = "auto",
    chunk_px: int = 1024,
) -> Any:
    """A ``Mosaic`` of ``world`` on the grid of its mosaic: true ortho at ``lean_deg`` 0, else perspective ortho.

    ``lean_deg`` 0 returns the world's own mosaic (already a true orthophoto). Otherwise the 3D
    scene is rendered in ``chunk_px`` squares.
    """
    mosaic = world.mosaic(condition)
    if lean_deg == 0.0:
        return mosaic
    lean_vector(lean_deg, lean_azimuth_deg)  # validates
    from uasnav.world.mosaic import Mosaic

    georef = mosaic.georef
    gsd = float(georef.gsd_m)
    rows, cols = mosaic.image_rgb.shape[:2]
    west0, north0 = float(georef.top_left_east_m), float(georef.top_left_north_m)
    out = np.empty_like(mosaic.image_rgb)
    scene = pybullet_scene.connect(renderer)
    try:
        prepared = prepare_scene(world, condition, scene="3d", renderer=scene.renderer)
        load_scene(scene, prepared, ground_meshes=True)  # a parallel projection: no warp
        for r0 in range(0, rows, chunk_px):
            for c0 in range(0, cols, chunk_px):
                r1, c1 = min(rows, r0 + chunk_px), min(cols, c0 + chunk_px)
                bounds = (west0 + c0 * gsd, north0 - r1 * gsd, west0 + c1 * gsd, north0 - r0 * gsd)
                out[r0:r1, c0:c1] = render_ortho_view(
                    scene, bounds, gsd, lean_deg=lean_deg, lean_azimuth_deg=lean_azimuth_deg
                )
    finally:
        pybullet_scene.disconnect(scene)
    return Mosaic(out, georef, attribution=getattr(mosaic, "attribution", None))


def perspective_ortho_world(
    world: Any,
    out_dir: str | Path,
    *,
    lean_deg: float = 8.0,
    lean_azimuth_deg: float = 135.0,
    renderer: str = "auto",
) -> Path:
    """A copy of ``world`` whose reference mosaic and landmark tiles are a perspective orthophoto.

    Every other file is a hard link to the original (or a copy across file systems); the files
    rewritten are unlinked first, so the original world is never modified.
    """
    from uasnav.world.builder import landmark_tiles
    from uasnav.world.mosaic_io import write_image_rgb

    out = Path(out_dir)
    if out.exists():
        raise SimError(f"{out} exists; choose a new folder for the perspective-ortho world")
    leaned = render_orthophoto(
        world, None, lean_deg=lean_deg, lean_azimuth_deg=lean_azimuth_deg, renderer=renderer
    )

    def link(src: str, dst: str) -> None:
        try:
            os.link(src, dst)
        except OSError:
            shutil.copy2(src, dst)

    shutil.copytree(world.root, out, copy_function=link)
    manifest = world.manifest
    reference = manifest.condition(manifest.reference_condition)
    quality = int(getattr(manifest.spec, "jpeg_quality", 95) or 95)

    def rewrite(relative: str, image: NDArray[np.uint8]) -> None:
        path = out / relative
        path.unlink()
        write_image_rgb(image, path, jpeg_quality=quality)

    rewrite(reference.mosaic, leaned.image_rgb)
    for landmark, record in zip(world.grid.landmarks, manifest.landmarks, strict=True):
        raw, match = landmark_tiles(leaned, landmark.center_enu_m, world.tile_spec)
        rewrite(record.raw_tile, raw)
        rewrite(record.match_tile, match)
    (out / "ORTHO.txt").write_text(
        f"Reference mosaic and tiles: perspective orthophoto of the 3D scene, lean {lean_deg:g} deg towards "
        f"a satellite at compass bearing {lean_azimuth_deg:g} deg (uasnav.sim.orthophoto).\n",
        encoding="utf-8",
    )
    logger.info("wrote a perspective-ortho copy of %s to %s (lean %.1f deg)", world.root, out, lean_deg)
    return out


__all__ = [
    "MAX_LEAN_DEG",
    "lean_vector",
    "oblique_ortho_projection_gl",
    "perspective_ortho_world",
    "render_ortho_view",
    "render_orthophoto",
]
