"""Season palettes: the colour and texture strength of every material, per season.

Colours are sRGB (0..255) albedo as an aerial camera records a sunlit flat surface at a high
sun (the renderer then applies facet shading, shadows and exposure). Values are set by eye
against Ohio-suburb orthophotos: summer lawns yellow-green, asphalt mid grey, shingle roofs
from charcoal to brown, autumn maples red/orange, dormant lawns tan, snow off-white.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from uasnav.errors import ConfigError
from uasnav.perturbation import SEASONS
from uasnav.world.procedural.classes import (
    N_CAR_PAINTS,
    N_LAWN_VARIANTS,
    N_ROOF_COLOURS,
    Material,
    car_material,
    lawn_material,
    roof_material,
    roof_repair_material,
    tree_material,
)

RGB = tuple[int, int, int]

_LAWNS: dict[str, tuple[RGB, ...]] = {
    "summer": ((98, 122, 60), (90, 116, 56), (108, 128, 68), (100, 121, 54), (116, 128, 76), (86, 110, 60)),
    "spring": ((96, 134, 52), (90, 128, 50), (104, 138, 58), (98, 130, 48), (110, 134, 64), (86, 124, 54)),
    "autumn": ((104, 118, 62), (96, 112, 58), (112, 122, 70), (106, 116, 56), (122, 124, 78), (94, 108, 62)),
    "winter-bare": (
        (142, 132, 98),
        (134, 126, 92),
        (150, 138, 104),
        (138, 128, 90),
        (156, 144, 110),
        (128, 122, 92),
    ),
}
_ROOFS: tuple[RGB, ...] = (
    (74, 74, 76),  # charcoal shingle
    (106, 104, 101),  # weathered grey
    (96, 82, 70),  # brown
    (136, 133, 127),  # light grey
    (52, 52, 55),  # black
    (118, 74, 60),  # red-brown
    (78, 65, 55),  # dark brown
    (88, 95, 106),  # slate blue-grey
    (150, 136, 112),  # tan
    (72, 98, 82),  # green metal
)
_CARS: tuple[RGB, ...] = (
    (226, 226, 223),
    (30, 31, 34),
    (176, 178, 181),
    (104, 106, 110),
    (152, 32, 30),
    (40, 62, 124),
    (40, 72, 52),
    (190, 176, 146),
)
_TREES: dict[str, dict[str, tuple[RGB, RGB, RGB]]] = {
    "summer": {
        "maple": ((62, 96, 46), (56, 90, 42), (70, 102, 50)),
        "oak": ((50, 78, 38), (46, 74, 40), (58, 86, 42)),
        "birch": ((84, 114, 56), (78, 108, 52), (92, 118, 60)),
        "ornamental": ((76, 92, 50), (92, 58, 62), (70, 96, 48)),
        "spruce": ((36, 60, 46), (40, 66, 50), (31, 55, 41)),
    },
    "spring": {
        "maple": ((108, 138, 60), (98, 130, 56), (118, 144, 66)),
        "oak": ((120, 132, 62), (110, 124, 58), (128, 138, 70)),
        "birch": ((124, 150, 66), (116, 144, 62), (132, 154, 72)),
        "ornamental": ((236, 190, 206), (240, 234, 230), (220, 160, 192)),
        "spruce": ((38, 64, 48), (44, 70, 52), (33, 58, 43)),
    },
    "autumn": {
        "maple": ((186, 66, 32), (214, 118, 32), (198, 158, 44)),
        "oak": ((130, 86, 42), (110, 72, 36), (98, 82, 42)),
        "birch": ((206, 170, 52), (190, 160, 60), (172, 150, 62)),
        "ornamental": ((168, 58, 42), (190, 110, 50), (150, 70, 62)),
        "spruce": ((36, 60, 46), (40, 66, 50), (31, 55, 41)),
    },
    "winter-bare": {
        "spruce": ((34, 54, 44), (38, 58, 48), (30, 50, 40)),
    },
    "winter-snow": {
        "spruce": ((92, 110, 102), (110, 126, 120), (84, 100, 94)),
    },
}
_BASE: dict[int, RGB] = {
    Material.GRASS: (100, 118, 64),
    Material.GRASS_ROUGH: (116, 120, 76),
    Material.ASPHALT: (94, 96, 98),
    Material.ASPHALT_EDGE: (104, 104, 104),
    Material.ASPHALT_PATCH: (80, 82, 85),
    Material.ASPHALT_MINOR: (94, 96, 98),
    Material.ASPHALT_PATCH_MINOR: (80, 82, 85),
    Material.MARKING_YELLOW: (206, 176, 72),
    Material.MARKING_WHITE: (226, 226, 220),
    Material.CURB: (178, 175, 168),
    Material.SIDEWALK: (186, 183, 176),
    Material.DRIVEWAY_CONCRETE: (182, 178, 170),
    Material.DRIVEWAY_ASPHALT: (76, 76, 79),
    Material.DRIVEWAY_UNCLEARED: (176, 172, 165),
    Material.PATIO: (166, 160, 150),
    Material.PAVERS: (150, 122, 102),
    Material.POOL_WATER: (70, 176, 196),
    Material.POOL_DECK: (204, 198, 188),
    Material.GARDEN_MULCH: (92, 64, 46),
    Material.BARE_SOIL: (142, 118, 88),
    Material.FENCE_WOOD: (142, 118, 88),
    Material.FENCE_VINYL: (226, 223, 216),
    Material.HEDGE: (54, 84, 40),
    Material.SHRUB: (62, 92, 46),
    Material.SHRUB_DECIDUOUS: (80, 106, 54),
    Material.SHED_ROOF: (120, 102, 88),
    Material.ROOF_VENT: (52, 52, 54),
    Material.SOLAR_PANEL: (34, 40, 56),
    Material.CAR_GLASS: (32, 36, 42),
    Material.TRAMPOLINE_MAT: (28, 29, 31),
    Material.TARP: (40, 92, 168),
    Material.COURT_LINE: (228, 228, 222),
}
#: Colours of the clutter families (index 0.. of each family's materials).
_PADS: tuple[RGB, ...] = ((34, 92, 170), (46, 120, 64), (92, 94, 98))
_FURNITURE: tuple[RGB, ...] = ((222, 220, 212), (58, 50, 44), (150, 108, 70), (120, 122, 124))
_UMBRELLAS: tuple[RGB, ...] = ((206, 190, 156), (176, 44, 38), (48, 106, 70), (36, 48, 86))
_BINS: tuple[RGB, ...] = ((40, 88, 52), (34, 35, 38), (40, 74, 140), (118, 120, 122))
_PLAY: tuple[RGB, ...] = ((196, 52, 40), (150, 112, 74))
_COURTS: tuple[RGB, ...] = ((62, 110, 78), (52, 92, 142), (160, 88, 64))
#: Texture strength (relative brightness change per unit of detail noise std).
_AMPLITUDE: dict[int, float] = {
    Material.GRASS: 0.13,
    Material.GRASS_ROUGH: 0.16,
    Material.ASPHALT: 0.07,
    Material.ASPHALT_EDGE: 0.07,
    Material.ASPHALT_PATCH: 0.05,
    Material.ASPHALT_MINOR: 0.07,
    Material.ASPHALT_PATCH_MINOR: 0.05,
    Material.SIDEWALK: 0.04,
    Material.CURB: 0.03,
    Material.DRIVEWAY_CONCRETE: 0.045,
    Material.DRIVEWAY_ASPHALT: 0.06,
    Material.DRIVEWAY_UNCLEARED: 0.045,
    Material.PATIO: 0.05,
    Material.PAVERS: 0.09,
    Material.POOL_WATER: 0.03,
    Material.POOL_DECK: 0.03,
    Material.GARDEN_MULCH: 0.16,
    Material.BARE_SOIL: 0.14,
    Material.HEDGE: 0.22,
    Material.SHRUB: 0.22,
    Material.SHRUB_DECIDUOUS: 0.25,
    Material.SHED_ROOF: 0.05,
}
_SNOW: RGB = (204, 208, 214)  # lit by sun + snow-bright sky this reads near white
_SNOW_DIRTY: RGB = (170, 170, 168)
_SLUSH: RGB = (112, 112, 114)


def _check_season(season: str) -> None:
    if season not in SEASONS:
        raise ConfigError(f"unknown season {season!r}; seasons are: {', '.join(SEASONS)}")


@lru_cache(maxsize=8)
def palette(season: str) -> np.ndarray:
    """uint8 [256, 3] RGB albedo of every material in ``season``."""
    _check_season(season)
    table = np.full((256, 3), 255, dtype=np.uint8)
    table[:] = (255, 0, 255)  # unassigned ids show up loudly
    for material, rgb in _BASE.items():
        table[material] = rgb
    lawns = _LAWNS.get(season, _LAWNS["summer"])
    for i in range(N_LAWN_VARIANTS):
        table[lawn_material(i)] = lawns[i]
    for i in range(N_ROOF_COLOURS):
        roof = np.array(_ROOFS[i], dtype=np.float64)
        table[roof_material(i)] = roof
        # Ridge caps and eaves (gutters, fascia shadow) read darker than the field.
        table[roof_material(i, trim=True)] = np.clip(roof * 0.74 + 2, 0, 255)
    for i in range(N_CAR_PAINTS):
        table[car_material(i)] = _CARS[i]
    for base, colours in (
        (Material.TRAMPOLINE_PAD_0, _PADS),
        (Material.FURNITURE_0, _FURNITURE),
        (Material.UMBRELLA_0, _UMBRELLAS),
        (Material.BIN_0, _BINS),
        (Material.PLAY_0, _PLAY),
        (Material.COURT_0, _COURTS),
    ):
        for i, rgb in enumerate(colours):
            table[int(base) + i] = rgb
    for i in range(N_ROOF_COLOURS):
        # New shingles: the colour as laid, before years of sun and dirt fade it (darker, richer).
        roof = np.array(_ROOFS[i], dtype=np.float64)
        table[roof_repair_material(i)] = np.clip(roof.mean() + 1.25 * (roof - roof.mean()) - 14.0, 0, 255)
    trees = {**_TREES["summer"], **_TREES.get(season, {})}
    for species, variants in trees.items():
        for v, rgb in enumerate(variants):
            table[tree_material(species, v)] = rgb
    if season == "spring":
        table[Material.GRASS] = (98, 128, 56)
        table[Material.GRASS_ROUGH] = (112, 126, 70)
        table[Material.HEDGE] = (78, 110, 50)
        table[Material.SHRUB] = (84, 116, 54)
        table[Material.SHRUB_DECIDUOUS] = (118, 140, 70)
    elif season == "autumn":
        table[Material.GRASS] = (112, 116, 66)
        table[Material.GRASS_ROUGH] = (134, 122, 80)
        table[Material.SHRUB] = (58, 86, 44)  # evergreens stay green
        table[Material.SHRUB_DECIDUOUS] = (150, 82, 44)
    elif season == "winter-bare":
        table[Material.GRASS] = (138, 126, 92)
        table[Material.GRASS_ROUGH] = (146, 128, 94)
        table[Material.HEDGE] = (84, 88, 62)
        table[Material.SHRUB] = (60, 80, 50)
        table[Material.SHRUB_DECIDUOUS] = (104, 92, 76)  # bare twigs over mulch
        table[Material.POOL_WATER] = (58, 88, 96)  # covered for the winter
    elif season == "winter-snow":
        snow_covered = [
            Material.GRASS,
            Material.GRASS_ROUGH,
            Material.SIDEWALK,
            Material.CURB,
            Material.DRIVEWAY_UNCLEARED,
            Material.PATIO,
            Material.PAVERS,
            Material.POOL_DECK,
            Material.GARDEN_MULCH,
            Material.BARE_SOIL,
            Material.SHED_ROOF,
            Material.MARKING_YELLOW,
            Material.MARKING_WHITE,
            Material.TRAMPOLINE_MAT,
            Material.COURT_LINE,
            *range(int(Material.COURT_0), int(Material.COURT_2) + 1),
            *range(int(Material.FURNITURE_0), int(Material.FURNITURE_3) + 1),
        ]
        for m in snow_covered:
            table[m] = _SNOW
        for i in range(N_LAWN_VARIANTS):
            table[lawn_material(i)] = _SNOW
        for i in range(N_ROOF_COLOURS):
            table[roof_material(i)] = _SNOW
            table[roof_material(i, trim=True)] = (192, 196, 202)
            table[roof_repair_material(i)] = _SNOW
        # Ploughed streets: slushy lanes, the snow pushed into the parking strip.
        table[Material.ASPHALT] = _SLUSH
        table[Material.ASPHALT_PATCH] = _SLUSH
        table[Material.ASPHALT_PATCH_MINOR] = (172, 172, 174)
        table[Material.ASPHALT_MINOR] = (172, 172, 174)  # packed snow; tyre tracks show as slush
        table[Material.ASPHALT_EDGE] = _SNOW_DIRTY
        table[Material.DRIVEWAY_CONCRETE] = (150, 150, 150)
        table[Material.DRIVEWAY_ASPHALT] = (96, 96, 98)
        table[Material.POOL_WATER] = (186, 192, 198)
        table[Material.HEDGE] = (150, 160, 150)
        table[Material.SHRUB] = (176, 184, 178)
        table[Material.SHRUB_DECIDUOUS] = (186, 190, 186)
        table[Material.SOLAR_PANEL] = (120, 128, 140)
    # Lawns seen from above are less saturated than up close (dead blades, soil, thatch).
    for m in [Material.GRASS, Material.GRASS_ROUGH, *range(int(Material.LAWN_0), int(Material.LAWN_5) + 1)]:
        rgb = table[m].astype(np.float64)
        table[m] = np.clip(rgb.mean() + 0.8 * (rgb - rgb.mean()), 0, 255)
    return table


@lru_cache(maxsize=8)
def amplitude(season: str) -> np.ndarray:
    """float32 [256] texture strength of every material in ``season``."""
    _check_season(season)
    amp = np.full(256, 0.05, dtype=np.float32)
    for material, value in _AMPLITUDE.items():
        amp[material] = value
    lawn_amp = {"summer": 0.12, "spring": 0.12, "autumn": 0.13, "winter-bare": 0.1, "winter-snow": 0.025}[
        season
    ]
    for i in range(N_LAWN_VARIANTS):
        amp[lawn_material(i)] = lawn_amp
    for i in range(N_ROOF_COLOURS):
        amp[roof_material(i)] = 0.09
        amp[roof_material(i, trim=True)] = 0.05
        amp[roof_repair_material(i)] = 0.07
    amp[int(Material.TREE_MAPLE_0) : int(Material.TREE_LAST) + 1] = 0.3
    if season == "winter-snow":
        for m in (
            Material.GRASS,
            Material.GRASS_ROUGH,
            Material.SIDEWALK,
            Material.PATIO,
            Material.PAVERS,
            Material.GARDEN_MULCH,
        ):
            amp[m] = 0.03
        for i in range(N_ROOF_COLOURS):
            amp[roof_material(i)] = 0.02
            amp[roof_repair_material(i)] = 0.02
        amp[Material.ASPHALT] = 0.12
        amp[Material.ASPHALT_MINOR] = 0.08
        amp[Material.ASPHALT_EDGE] = 0.09
    return amp


__all__ = ["amplitude", "palette"]
