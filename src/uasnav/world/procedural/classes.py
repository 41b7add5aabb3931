"""Semantic classes (what a pixel is) and materials (how it looks) of the procedural block.

The layout draws *materials* (uint8 ids, up to 256): a material is a class plus a look (one roof
colour, one tree species variant, one car paint). The semantic map is the material map through
:data:`SEMANTIC_OF_MATERIAL`, with tree canopies on top.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class SemanticClass(IntEnum):
    """Semantic class of a layout pixel (values are stable: they are saved in layout files)."""

    GRASS = 0  # open grass outside lots (parks, verges, greenbelt)
    LAWN = 1  # mowed lawns inside lots
    ROAD = 2  # asphalt carriageway
    LANE_MARKING = 3  # paint on the road: centre lines, stop bars, crosswalks
    CURB = 4
    SIDEWALK = 5
    DRIVEWAY = 6  # driveways, walkways, patios (paved, private)
    ROOF = 7  # roofs of houses and garages
    TREE = 8  # tree canopies (over whatever is below)
    HEDGE = 9  # hedges and shrubs
    CAR = 10
    POOL = 11  # pool water
    POOL_DECK = 12
    SHED = 13
    FENCE = 14
    GARDEN_BED = 15  # mulch / flower beds
    BARE_SOIL = 16  # construction sites, worn ground
    CLUTTER = 17  # what stands in a yard one day and not the next: furniture, bins, trampolines, toys
    COURT = 18  # sports courts (acrylic surface) and their painted lines


class Material(IntEnum):
    """Looks. Grouped families are contiguous so variants can be picked by offset."""

    GRASS = 0
    GRASS_ROUGH = 1
    LAWN_0 = 2  # ..LAWN_5: per-lot lawn variants
    LAWN_5 = 7
    ASPHALT = 8  # carriageway lanes
    ASPHALT_EDGE = 9  # parking strip next to the curb (where ploughed snow lands)
    ASPHALT_PATCH = 10  # resurfaced patches / crack sealant
    MARKING_YELLOW = 11
    MARKING_WHITE = 12
    CURB = 13
    SIDEWALK = 14
    DRIVEWAY_CONCRETE = 15
    DRIVEWAY_ASPHALT = 16
    DRIVEWAY_UNCLEARED = 17  # concrete driveway whose owner does not clear snow
    PATIO = 18
    PAVERS = 19
    POOL_WATER = 20
    POOL_DECK = 21
    GARDEN_MULCH = 22
    BARE_SOIL = 23
    FENCE_WOOD = 24
    FENCE_VINYL = 25
    HEDGE = 26
    SHRUB = 27
    SHED_ROOF = 28
    ROOF_VENT = 29
    SOLAR_PANEL = 30
    CAR_GLASS = 31
    ROOF_0 = 32  # ..ROOF_9: roof field, one per roof colour
    ROOF_9 = 41
    ROOF_TRIM_0 = 42  # ..ROOF_TRIM_9: ridge caps and eaves of the same roof colour
    ROOF_TRIM_9 = 51
    CAR_0 = 52  # ..CAR_7: car paints
    CAR_7 = 59
    TREE_MAPLE_0 = 60  # ..2
    TREE_OAK_0 = 63  # ..2
    TREE_BIRCH_0 = 66  # ..2
    TREE_ORNAMENTAL_0 = 69  # ..2 (crabapple / cherry: blossoms in spring)
    TREE_SPRUCE_0 = 72  # ..2 (evergreen conifer)
    TREE_LAST = 74
    ASPHALT_MINOR = 75  # lanes of local streets (ploughed last: packed snow in winter)
    ASPHALT_PATCH_MINOR = 76  # patches on local-street lanes (hidden under packed snow)
    TRAMPOLINE_MAT = 77  # the jumping mat (black polypropylene)
    TRAMPOLINE_PAD_0 = 78  # ..2: the spring pad ring (blue, green, grey)
    TRAMPOLINE_PAD_2 = 80
    FURNITURE_0 = 81  # ..3: patio tables, chairs and loungers (white resin, dark wicker, teak, grey)
    FURNITURE_3 = 84
    UMBRELLA_0 = 85  # ..3: patio umbrellas, open (beige, red, green, navy)
    UMBRELLA_3 = 88
    BIN_0 = 89  # ..3: wheelie bins (green, black, blue, grey)
    BIN_3 = 92
    PLAY_0 = 93  # ..1: play equipment (red and yellow plastic, wood)
    PLAY_1 = 94
    TARP = 95  # a blue tarp over a damaged roof
    COURT_0 = 96  # ..2: acrylic court surfaces (green, blue, terracotta)
    COURT_2 = 98
    COURT_LINE = 99  # painted court lines
    ROOF_REPAIR_0 = 100  # ..9: a patch of new shingles on a roof of colour 0..9 (unweathered)
    ROOF_REPAIR_9 = 109
    SHRUB_DECIDUOUS = 110  # a shrub that turns and drops its leaves in autumn (SHRUB: evergreen)


N_LAWN_VARIANTS = 6
N_ROOF_COLOURS = 10
N_CAR_PAINTS = 8
N_TREE_VARIANTS = 3
N_PAD_COLOURS = 3
N_FURNITURE_COLOURS = 4
N_UMBRELLA_COLOURS = 4
N_BIN_COLOURS = 4
N_PLAY_COLOURS = 2
N_COURT_COLOURS = 3

TREE_SPECIES: tuple[str, ...] = ("maple", "oak", "birch", "ornamental", "spruce")
_TREE_BASE = {
    "maple": Material.TREE_MAPLE_0,
    "oak": Material.TREE_OAK_0,
    "birch": Material.TREE_BIRCH_0,
    "ornamental": Material.TREE_ORNAMENTAL_0,
    "spruce": Material.TREE_SPRUCE_0,
}
DECIDUOUS: frozenset[str] = frozenset({"maple", "oak", "birch", "ornamental"})


def tree_material(species: str, variant: int) -> int:
    """Material id of a tree canopy of ``species`` and colour ``variant`` (0..2)."""
    return int(_TREE_BASE[species]) + variant % N_TREE_VARIANTS


def lawn_material(variant: int) -> int:
    return int(Material.LAWN_0) + variant % N_LAWN_VARIANTS


def roof_material(colour: int, *, trim: bool = False) -> int:
    base = Material.ROOF_TRIM_0 if trim else Material.ROOF_0
    return int(base) + colour % N_ROOF_COLOURS


def car_material(paint: int) -> int:
    return int(Material.CAR_0) + paint % N_CAR_PAINTS


def roof_repair_material(colour: int) -> int:
    return int(Material.ROOF_REPAIR_0) + colour % N_ROOF_COLOURS


def _semantic_table() -> np.ndarray:
    table = np.full(256, SemanticClass.GRASS, dtype=np.uint8)
    c, m = SemanticClass, Material
    simple = {
        m.GRASS: c.GRASS,
        m.GRASS_ROUGH: c.GRASS,
        m.ASPHALT: c.ROAD,
        m.ASPHALT_EDGE: c.ROAD,
        m.ASPHALT_PATCH: c.ROAD,
        m.ASPHALT_MINOR: c.ROAD,
        m.ASPHALT_PATCH_MINOR: c.ROAD,
        m.MARKING_YELLOW: c.LANE_MARKING,
        m.MARKING_WHITE: c.LANE_MARKING,
        m.CURB: c.CURB,
        m.SIDEWALK: c.SIDEWALK,
        m.DRIVEWAY_CONCRETE: c.DRIVEWAY,
        m.DRIVEWAY_ASPHALT: c.DRIVEWAY,
        m.DRIVEWAY_UNCLEARED: c.DRIVEWAY,
        m.PATIO: c.DRIVEWAY,
        m.PAVERS: c.DRIVEWAY,
        m.POOL_WATER: c.POOL,
        m.POOL_DECK: c.POOL_DECK,
        m.GARDEN_MULCH: c.GARDEN_BED,
        m.BARE_SOIL: c.BARE_SOIL,
        m.FENCE_WOOD: c.FENCE,
        m.FENCE_VINYL: c.FENCE,
        m.HEDGE: c.HEDGE,
        m.SHRUB: c.HEDGE,
        m.SHRUB_DECIDUOUS: c.HEDGE,
        m.SHED_ROOF: c.SHED,
        m.ROOF_VENT: c.ROOF,
        m.SOLAR_PANEL: c.ROOF,
        m.CAR_GLASS: c.CAR,
        m.TRAMPOLINE_MAT: c.CLUTTER,
        m.TARP: c.ROOF,
        m.COURT_LINE: c.COURT,
    }
    for material, cls in simple.items():
        table[material] = cls
    table[m.LAWN_0 : m.LAWN_5 + 1] = c.LAWN
    table[m.ROOF_0 : m.ROOF_TRIM_9 + 1] = c.ROOF
    table[m.CAR_0 : m.CAR_7 + 1] = c.CAR
    table[m.TREE_MAPLE_0 : m.TREE_LAST + 1] = c.TREE
    table[m.TRAMPOLINE_PAD_0 : m.PLAY_1 + 1] = c.CLUTTER
    table[m.COURT_0 : m.COURT_2 + 1] = c.COURT
    table[m.ROOF_REPAIR_0 : m.ROOF_REPAIR_9 + 1] = c.ROOF
    return table


#: uint8 [256]: semantic class of each material id.
SEMANTIC_OF_MATERIAL: np.ndarray = _semantic_table()

__all__ = [
    "DECIDUOUS",
    "N_BIN_COLOURS",
    "N_CAR_PAINTS",
    "N_COURT_COLOURS",
    "N_FURNITURE_COLOURS",
    "N_LAWN_VARIANTS",
    "N_PAD_COLOURS",
    "N_PLAY_COLOURS",
    "N_ROOF_COLOURS",
    "N_TREE_VARIANTS",
    "N_UMBRELLA_COLOURS",
    "SEMANTIC_OF_MATERIAL",
    "TREE_SPECIES",
    "Material",
    "SemanticClass",
    "car_material",
    "lawn_material",
    "roof_material",
    "roof_repair_material",
    "tree_material",
]
