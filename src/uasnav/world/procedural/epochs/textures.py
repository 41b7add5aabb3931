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


_PAVING = (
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
)
_ROOFS = (
    *range(int(Material.ROOF_0), int(Material.ROOF_TRIM_9) + 1),
    *range(int(Material.ROOF_REPAIR_0), int(Material.ROOF_REPAIR_9) + 1),
    Material.SHED_ROOF,
)
_LAWNS = (
    Material.GRASS,
    Material.GRASS_ROUGH,
    *range(int(Material.LAWN_0), int(Material.LAWN_5) + 1),
    Material.GARDEN_MULCH,
    Material.BARE_SOIL,
)


def _correlations(years: int, paving: float, roofs: float, lawns: float) -> np.ndarray:
    """float32 [256]: ``exp(-years / time)`` of each material's family (1 for the others)."""
    rho = np.ones(256, dtype=np.float32)
    for time_years, materials in ((paving, _PAVING), (roofs, _ROOFS), (lawns, _LAWNS)):
        for material in materials:
            rho[int(material)] = math.exp(-years / time_years)
    return rho


def weather_surfaces(
    layout: Layout,
    years: int,
    content: ContentChangeModel,
    rng: np.random.Generator,
    ground_noise: np.ndarray | None = None,
) -> None:
    """Decorrelate the grain (under 0.5 m) and the patterns (metres) of paving, roofs and lawns, in place.

    The fine grain of each surface keeps a correlation of ``exp(-years / its texture time)``
    with the reference's; with ``ground_noise`` (the layout's shared noise, int8 [H, W]) its
    patterns of metres keep ``exp(-years / its pattern time)``: the shared noise's part in them
    is replaced by fresh patterns of the same strength (the mowing stripes and shingle courses
    drawn on top of the noise stay).
    """
    rho = _correlations(
        years, content.paving_texture_years, content.roof_texture_years, content.lawn_texture_years
    )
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
    if ground_noise is not None:
        _renew_patterns(fine, layout, years, content, rng, ground_noise)
    np.clip(fine, -127, 127, out=fine)
    layout.ground_detail[...] = fine.astype(np.int8)


def _renew_patterns(
    detail: np.ndarray,
    layout: Layout,
    years: int,
    content: ContentChangeModel,
    rng: np.random.Generator,
    ground_noise: np.ndarray,
) -> None:
    """Replace ``1 - rho`` of the shared noise's patterns of metres by fresh ones, in place (float32 detail)."""
    rho = _correlations(
        years, content.paving_pattern_years, content.roof_pattern_years, content.lawn_pattern_years
    )
    # How much of the noise each surface carries (``layout.rasterize``: lawns 0.7 under their
    # mowing stripes, roofs 0.5 under their shingle courses).
    gain = np.ones(256, dtype=np.float32)
    gain[[int(m) for m in _LAWNS if Material.LAWN_0 <= m <= Material.LAWN_5]] = 0.7
    gain[[int(m) for m in _ROOFS]] = 0.5
    g = layout.gsd_m
    coarse = cv2.GaussianBlur(ground_noise.astype(np.float32), (0, 0), 0.25 / g)
    std = float(coarse[::7, ::7].std())
    fresh = value_noise(layout.shape, 1.5 / g, rng)
    cv2.scaleAdd(value_noise(layout.shape, 6.0 / g, rng), 0.85, fresh, dst=fresh)
    fresh *= np.float32(std / max(float(fresh[::7, ::7].std()), 1e-6))
    # detail += gain * ((rho - 1) * old + sqrt(1 - rho^2) * fresh); each factor is looked up
    # per material from its 256-entry table (the same values as computed per pixel, without
    # whole-mosaic float temporaries: 0.4 GB of them at 5200 x 4200 px).
    coarse *= (rho - np.float32(1.0))[layout.material]
    fresh *= np.sqrt(np.maximum(0.0, 1.0 - rho * rho))[layout.material]
    coarse += fresh
    del fresh
    coarse *= gain[layout.material]
    detail += coarse
