"""The procedural residential block: the built-in default world (issue 2).

One layout, many appearances: :func:`generate_layout` builds a seeded suburb (streets with
markings, curbs and sidewalks; lots with houses, garages, driveways, lawns, pools, sheds,
fences, hedges; trees of five species; parked cars) as typed objects plus rasters;
:func:`render_ground` renders it for a :class:`~uasnav.perturbation.GroundCondition`
(season, sun, cloud shadows, wet roads, change over time).

Module map: ``spec`` (LayoutSpec), ``classes`` (semantic classes, materials), ``objects``
(typed records), ``roads``, ``lots``, ``houses``, ``vegetation``, ``cars`` (generation and
rasters of each), ``noise``, ``layout`` (Layout, generation, save/load, change over time),
``appearance`` (season palettes), ``shadows``, ``render``; ``meshes`` and ``scene3d`` (the 3D
scene); years later: ``epochs`` (a package: the layout ``N`` years on), ``acquisition`` (another
year's orthophoto), ``epoch_model`` (their calibrated parameters).
"""

from uasnav.world.procedural.classes import Material, SemanticClass
from uasnav.world.procedural.ground import render_ground
from uasnav.world.procedural.layout import Layout, apply_change, generate_layout
from uasnav.world.procedural.objects import (
    Building,
    Car,
    Fence,
    Hedge,
    LayoutObjects,
    Lot,
    ParkingSlot,
    Paved,
    Pool,
    RoofPart,
    Street,
    Tree,
)
from uasnav.world.procedural.shadows import shadow_mask, shadow_vector_m
from uasnav.world.procedural.spec import LayoutSpec

__all__ = [
    "Building",
    "Car",
    "Fence",
    "Hedge",
    "Layout",
    "LayoutObjects",
    "LayoutSpec",
    "Lot",
    "Material",
    "ParkingSlot",
    "Paved",
    "Pool",
    "RoofPart",
    "SemanticClass",
    "Street",
    "Tree",
    "apply_change",
    "generate_layout",
    "render_ground",
    "shadow_mask",
    "shadow_vector_m",
]
