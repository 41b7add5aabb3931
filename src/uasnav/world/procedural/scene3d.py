"""The 3D scene of a procedural layout: object meshes plus the ground that lies under them.

In the flat scene the camera sees the condition's mosaic, a true orthophoto: roofs and crowns
are painted on the ground. In the 3D scene they are geometry (:mod:`.meshes`), so the ground
texture must show what lies *under* them, or they would be drawn twice (a roof on the lawn next
to its leaning house, a crown on the grass beside its tree). :func:`ground_under_objects`
renders the layout without roofs and crowns, with the same shading, cast shadows and lawn
grain, and takes it where roofs and crowns were; everywhere else the ground mosaic is kept as it
is, so flat and 3D scenes agree on ground away from objects (tests/world/test_meshes.py).

A bare (leaf-off) deciduous crown is not solid: from above the ground shows between its twigs,
and the twigs are too fine for a mesh at these distances. So the ground under it is rendered
with its lace (the trees stay in the stripped layout; the render draws a bare crown's twigs and
their thin shadows from the tree, not from the canopy raster), and the mesh adds the trunk and
the main limbs, which lean with height as the geometry says. Limbs alone (the lace taken off
the ground, scene version 2) left five dark sticks per tree on a blank disc of snow, unlike any
aerial view of a winter tree; `dense` recognised 52 of 78 snow frames over it, 64 with the lace
(flat: 77; docs/camera.md).

A condition ``N`` years after the reference (``<condition>+Ny``) is its epoch in 3D as in the
flat mosaic: the epoch's layout (houses built and torn down, trees grown and felled, other
cars; ``uasnav.world.procedural.epochs.epoch_scene``) gives the meshes and the ground
(:func:`~uasnav.world.procedural.meshes.flight_layout`, :func:`scene_mosaic`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from uasnav.perturbation import GroundCondition
from uasnav.world.procedural.classes import Material
from uasnav.world.procedural.layout import Layout
from uasnav.world.procedural.meshes import (
    MeshOptions,
    SceneMeshes,
    build_meshes,
    flight_layout,
)
from uasnav.world.procedural.render import render_layout

#: Materials a roof is drawn with (the ground under them is never seen: walls enclose it).
_ROOF_MATERIALS = np.zeros(256, dtype=np.uint8)
_ROOF_MATERIALS[int(Material.ROOF_0) : int(Material.ROOF_TRIM_9) + 1] = 1
_ROOF_MATERIALS[int(Material.ROOF_REPAIR_0) : int(Material.ROOF_REPAIR_9) + 1] = 1
for _m in (Material.SHED_ROOF, Material.ROOF_VENT, Material.SOLAR_PANEL, Material.TARP):
    _ROOF_MATERIALS[int(_m)] = 1
del _m
_MASK_GROW_PX = 2  # beyond the drawn outline: anti-aliased rims and texture filtering


@dataclass(frozen=True)
class Scene3D:
    """What the simulator loads for a 3D scene: the ground under the objects, and the objects.

    ``ground_rgb`` uint8 [H, W, 3] has the grid of the mosaic it was made from.
    """

    ground_rgb: NDArray[np.uint8]
    meshes: SceneMeshes
    build_s: dict[str, float]


def covered_mask(layout: Layout) -> NDArray[np.uint8]:
    """uint8 [H, W] 1 where a roof or a crown is drawn in the mosaic (replaced by the render of what is under it)."""
    mask = cv2.LUT(layout.material, _ROOF_MATERIALS)
    mask[layout.canopy > 0] = 1
    kernel = np.ones((2 * _MASK_GROW_PX + 1, 2 * _MASK_GROW_PX + 1), np.uint8)
    return np.asarray(cv2.dilate(mask, kernel), dtype=np.uint8)


def _stripped(layout: Layout) -> Layout:
    """The layout without roofs and crowns (their shadows kept), for rendering what is under them."""
    roof = cv2.LUT(layout.material, _ROOF_MATERIALS) > 0
    material = layout.material.copy()
    material[roof] = Material.PATIO  # a floor slab: never seen, walls enclose it
    surface_cm = layout.surface_height_cm.copy()
    surface_cm[roof] = 0
    surface_n = layout.surface_normal_xy.copy()
    surface_n[roof] = 0
    objects = layout.objects
    zeros_u8 = np.zeros_like(layout.canopy)
    return Layout(
        spec=layout.spec,
        objects=objects,
        material=material,
        canopy=zeros_u8,
        surface_height_cm=surface_cm,
        canopy_height_cm=np.zeros_like(layout.canopy_height_cm),
        surface_normal_xy=surface_n,
        canopy_normal_xy=np.zeros_like(layout.canopy_normal_xy),
        ground_detail=layout.ground_detail,
        canopy_detail=np.zeros_like(layout.canopy_detail),
        epoch_years=layout.epoch_years,
    )


def ground_under_objects(
    layout: Layout,
    ground: GroundCondition,
    mosaic_rgb: NDArray[np.uint8],
    *,
    latitude_deg: float,
    longitude_deg: float,
) -> NDArray[np.uint8]:
    """``mosaic_rgb`` with roofs and crowns replaced by the ground under them (a bare crown's lace kept).

    ``mosaic_rgb`` is the ground mosaic of what a flight under ``ground`` sees
    (:func:`~uasnav.world.procedural.meshes.flight_layout`: the condition's mosaic, or for an
    epoch the epoch rendered without another year's acquisition, see :func:`scene_mosaic`).
    """
    lay, lit = flight_layout(layout, ground, latitude_deg=latitude_deg)
    # Rendered as it is: the change or epoch is in ``lay`` already (``lit`` still seeds the lawn
    # grain as the mosaic's render did, so the two match).
    under = render_layout(_stripped(lay), lit, latitude_deg=latitude_deg, longitude_deg=longitude_deg)
    out = np.array(mosaic_rgb, dtype=np.uint8, copy=True)
    cv2.copyTo(under, covered_mask(lay), out)
    return out


def scene_mosaic(
    layout: Layout,
    ground: GroundCondition,
    mosaic_rgb: NDArray[np.uint8],
    *,
    latitude_deg: float,
    longitude_deg: float,
) -> NDArray[np.uint8]:
    """The ground mosaic a 3D scene of ``ground`` is textured from: the condition's mosaic
    ``mosaic_rgb``, except for an epoch (``epoch_years > 0``) or an orthophoto's ground.

    Those mosaics are orthophotos: leaned, misregistered and with another camera response
    (``uasnav.world.procedural.acquisition``), so their roofs are not where the houses stand. The
    3D scene is what the drone's own camera sees: the layout rendered under its ground (the
    acquisition's sun), with no acquisition applied.
    """
    if ground.epoch_years <= 0 and ground.imagery == "drone":
        return mosaic_rgb
    lay, lit = flight_layout(layout, ground, latitude_deg=latitude_deg)
    return render_layout(lay, lit, latitude_deg=latitude_deg, longitude_deg=longitude_deg)


def build_scene_3d(
    layout: Layout,
    ground: GroundCondition,
    mosaic_rgb: NDArray[np.uint8],
    *,
    latitude_deg: float,
    longitude_deg: float,
    top_left_enu_m: tuple[float, float],
    options: MeshOptions | None = None,
) -> Scene3D:
    """The ground under the objects and the object meshes of ``layout`` under ``ground`` (deterministic).

    ``mosaic_rgb``: the condition's mosaic (the world's); for an epoch the scene's own ground
    replaces it (:func:`scene_mosaic`).
    """
    t0 = time.perf_counter()
    mosaic_rgb = scene_mosaic(
        layout, ground, mosaic_rgb, latitude_deg=latitude_deg, longitude_deg=longitude_deg
    )
    ground_rgb = ground_under_objects(
        layout, ground, mosaic_rgb, latitude_deg=latitude_deg, longitude_deg=longitude_deg
    )
    t1 = time.perf_counter()
    meshes = build_meshes(
        layout,
        ground,
        mosaic_rgb,
        latitude_deg=latitude_deg,
        longitude_deg=longitude_deg,
        top_left_enu_m=top_left_enu_m,
        options=options,
    )
    t2 = time.perf_counter()
    return Scene3D(ground_rgb, meshes, {"ground_under_objects": t1 - t0, "meshes": t2 - t1})


__all__ = ["Scene3D", "build_scene_3d", "covered_mask", "ground_under_objects", "scene_mosaic"]
