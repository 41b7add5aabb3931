"""Surfaces weathered over the years: the fine texture of paving, roofs, lawns and tree crowns renewed.

A surface that is not replaced still looks different years later (stains, moss, wear, a lawn
mown another way, a crown that grew new leaves): its fine grain keeps a correlation of
``exp(-years / texture time)`` with the reference's (``ContentChangeModel.*_texture_years``),
the rest being fresh grain of the same strength. The coarse texture (metres) stays.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from uasnav.world.procedural.classes import Material
from uasnav.world.procedural.epoch_model import ContentChangeModel
from uasnav.world.procedural.layout import Layout
from uasnav.world.procedural.noise import value_noise


def _fresh_grain(shape: tuple[int, int], scale_px: float, rng: np.random.Generator) -> np.ndarray:
    """float32 [H, W] unit-std grain: per-pixel noise plus an octave of ``scale_px``."""
    grain = value_noise(shape, scale_px, rng)
    cv2.scaleAdd(rng.standard_normal(shape, dtype=np.float32), 0.8, grain, dst=grain)
    grain *= np.float32(1.0 / math.sqrt(1.0 + 0.8**2))
    return grain


def decorrelated(field: np.ndarray, rho: float, scale_px: float, rng: np.random.Generator) -> np.ndarray:
    """int8 ``field`` (127 / 3 per std) mixed with fresh grain: correlation ``rho`` with the old one."""
    if rho >= 0.999:
        return field
    fresh = _fresh_grain(field.shape, scale_px, rng)
    fresh *= np.float32(math.sqrt(1.0 - rho * rho) * float(field[::7, ::7].std()))
    cv2.scaleAdd(field.astype(np.float32), rho, fresh, dst=fresh)
    np.clip(fresh, -127, 127, out=fresh)
    return fresh.astype(np.int8)


def weather_surfaces(
    layout: Layout, years: int, content: ContentChangeModel, rng: np.random.Generator
) -> None:
    """Decorrelate the fine grain (under 0.5 m) of paving, roofs and lawns, in place.

    The coarse texture (stains and patterns of metres) stays; the fine grain of each surface
    keeps a correlation of ``exp(-years / its texture time)`` with the reference's.
    """
    rho = np.ones(256, dtype=np.float32)
    families = {
        content.paving_texture_years: (
            Material.ASPHALT,
            Material.ASPHALT_EDGE,
            Material.ASPHALT_PATCH,
            Material.ASPHALT_MINOR,
            Material.ASPHALT_PATCH_MINOR,
            Material.CURB,
            Material.SIDEWALK,
            Material.DRIVEWAY_CONCRETE,
            Material.DRIVEWAY_ASPHALT,
            Material.DRIVEWAY_UNCLEARED,
            Material.PATIO,
            Material.PAVERS,
            Material.POOL_DECK,
        ),
        content.roof_texture_years: (
            *range(int(Material.ROOF_0), int(Material.ROOF_TRIM_9) + 1),
            Material.SHED_ROOF,
        ),
        content.lawn_texture_years: (
            Material.GRASS,
            Material.GRASS_ROUGH,
            *range(int(Material.LAWN_0), int(Material.LAWN_5) + 1),
            Material.GARDEN_MULCH,
            Material.BARE_SOIL,
        ),
    }
    for years_e, materials in families.items():
        for material in materials:
            rho[int(material)] = math.exp(-years / years_e)
    detail = layout.ground_detail.astype(np.float32)
    coarse = cv2.GaussianBlur(detail, (0, 0), 0.25 / layout.gsd_m)
    fine = detail - coarse
    del detail
    keep = rho[layout.material]
    fresh = _fresh_grain(layout.shape, 0.35 / layout.gsd_m, rng)
    fresh *= np.float32(float(fine[::7, ::7].std()))
    fresh *= np.sqrt(np.maximum(0.0, 1.0 - keep * keep))
    fine *= keep
    del keep
    fine += fresh
    del fresh
    fine += coarse
    del coarse
    np.clip(fine, -127, 127, out=fine)
    layout.ground_detail[...] = fine.astype(np.int8)
