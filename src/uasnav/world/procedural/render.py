"""Render an appearance of a layout as it stands: season, sun, clouds, wetness, the state of the day.

:func:`render_layout` renders a layout as it is; what a ground condition's layout is (its
change, its epoch) and how it is imaged (an orthophoto or a drone) is
``uasnav.world.procedural.ground.render_ground``, which calls it.

Per pixel (vectorised over the whole raster, cv2 look-up tables, no pixel loops)::

    rgb = albedo[season, material] * (1 + amplitude[season, material] * detail)
          * (ambient * sky_tint + k * sun_tint * max(0, n . s) * (1 - cast_shadow) * (1 - cloud))
          * exposure(sun elevation)

``n`` is the surface normal (roof facets, crown domes, flat ground), ``s`` the unit vector to
the sun. The layout, its noise fields and the per-season composites are computed once and
cached, so each further condition costs only the shading pass.
"""

from __future__ import annotations

import hashlib
import logging
import math

import cv2
import numpy as np

from uasnav.errors import ConfigError
from uasnav.perturbation import SEASONS, GroundCondition
from uasnav.world.procedural.appearance import amplitude, palette
from uasnav.world.procedural.classes import SEMANTIC_OF_MATERIAL, Material, SemanticClass
from uasnav.world.procedural.epoch_model import DEFAULT_EPOCH_MODEL, EpochModel
from uasnav.world.procedural.layout import Layout
from uasnav.world.procedural.noise import value_noise
from uasnav.world.procedural.shadows import KEEP_LEAF_STATES, elevated_receivers, shadow_mask_u8
from uasnav.world.procedural.surfaces import (
    LeafState,
    bare_patches,
    dry_lawns,
    lawn_patterns,
    leaf_litter,
    leaf_state,
    ragged_edges,
    visible_canopy,
    worn_markings,
)
from uasnav.world.procedural.vegetation import draw_branches
from uasnav.world.sun import SunPosition, sun_position

LOGGER = logging.getLogger(__name__)

AMBIENT = 0.46  # sky light relative to the direct sun on a surface facing it
DIRECT = 0.86
SNOW_AMBIENT_GAIN = 1.6
_REFERENCE_ELEVATION_RAD = math.radians(60.0)
_DETAIL_SCALE = 3.0 / 127.0  # int8 detail back to units of noise std
_SHADE_SCALE = 180.0  # uint8 shade code per unit of n . s (1.4 fits)
_LIGHT_SCALE = 100.0  # uint8 light code per unit of light (2.5 fits)
_LEAF_OFF = frozenset({"winter-bare", "winter-snow"})


def render_layout(
    lay: Layout,
    ground: GroundCondition,
    *,
    latitude_deg: float,
    longitude_deg: float,
    model: EpochModel = DEFAULT_EPOCH_MODEL,
) -> np.ndarray:
    """RGB uint8 [H, W, 3] of ``lay`` as it is under ``ground``'s season, sun and weather.

    Neither ``ground.change`` nor an epoch nor an acquisition is applied (``lay`` is what the
    flight sees, e.g. a changed or epoch layout with roofs stripped off,
    ``uasnav.world.procedural.scene3d``); the condition, change included, still seeds the
    per-condition grain and clouds, so the pixels match those of
    ``uasnav.world.procedural.ground.render_ground`` for the same condition.
    """
    season = ground.season
    if season not in SEASONS:
        raise ConfigError(f"unknown season {season!r}; seasons are: {', '.join(SEASONS)}")
    sun = sun_position(ground.sun, latitude_deg=latitude_deg, longitude_deg=longitude_deg)
    leaf_off = season in _LEAF_OFF
    state = leaf_state(season)
    gaps = _gap_fraction(state, model)
    mat_vis, tex_code, normal_code = _composite(lay, state, gaps)
    # Everything below is 8-bit fixed point through cv2 (LUTs, saturating multiplies): the
    # image is 22 Mpx and every float pass over it costs more than the maths.
    # Direct light: Lambert from a look-up over the quantised normals ...
    # (fancy indexing: a 64 Ki-entry table gather, faster than np.take's bounds-checked path)
    shade = lambert_table(sun)[normal_code]
    # ... times the lit fraction (1 - cast shadow) ...
    lit = 255 - shadow_mask_u8(lay, sun, leaf_off=leaf_off, partial_leaves=gaps)
    shade = cv2.multiply(shade, lit, scale=1.0 / 255.0)
    del lit
    sky = None
    if ground.cloud_cover > 0.0:
        # ... times the light let through by cloud shadows (which also dim the sky a little).
        cloud = cloud_shadow(lay.shape, lay.gsd_m, ground, lay.spec.seed)
        shade = cv2.multiply(
            shade, cv2.convertScaleAbs(cloud, alpha=-0.88 * 255, beta=255), scale=1.0 / 255.0
        )
        sky = cv2.convertScaleAbs(cloud, alpha=-0.12 * 255, beta=255)
        del cloud
    sun_tint, sky_tint, exposure = illumination(sun)
    # Snow all around fills shadows with light reflected from the ground: more ambient.
    ambient = AMBIENT * (SNOW_AMBIENT_GAIN if season == "winter-snow" else 1.0)
    # light[c](shade, sky) = exposure * (ambient * sky_tint[c] * sky + direct * sun_tint[c] * shade)
    levels = np.arange(256, dtype=np.float64) / _SHADE_SCALE
    light = np.empty((256, 1, 3), dtype=np.uint8)
    for c in range(3):
        value = exposure * (
            DIRECT * sun_tint[c] * levels + (0.0 if sky is not None else ambient * sky_tint[c])
        )
        light[:, 0, c] = np.clip(np.round(value * _LIGHT_SCALE), 0, 255)
    light_img = cv2.LUT(cv2.merge([shade, shade, shade]), light)
    del shade
    if sky is not None:
        sky_lut = np.empty((256, 1, 3), dtype=np.uint8)
        for c in range(3):
            sky_lut[:, 0, c] = np.clip(
                np.round(exposure * ambient * sky_tint[c] * np.arange(256) / 255.0 * _LIGHT_SCALE), 0, 255
            )
        light_img = cv2.add(light_img, cv2.LUT(cv2.merge([sky, sky, sky]), sky_lut))
        del sky
    # Texture factor per pixel: 1 + amplitude(material) * detail (128 = 1.0), one look-up.
    tex_u8 = _texture_table(season)[tex_code]
    lawn = _lawn_mask(lay, state, gaps, mat_vis)
    _epoch_grain(tex_u8, lawn, ground, lay.spec.seed)
    albedo = _albedo(lay, mat_vis, season, ground, state, gaps)
    # The day's living surfaces: dry or green lawns, worn patches, fallen leaves (``surfaces``).
    if season != "winter-snow":
        dry_lawns(albedo, lawn, season, lay, _condition_rng(ground, lay.spec.seed, 34), model.season)
        lawn_patterns(albedo, lawn, season, lay, _condition_rng(ground, lay.spec.seed, 39), model.season)
        ragged_edges(
            albedo, mat_vis, lawn, season, lay, _condition_rng(ground, lay.spec.seed, 40), model.season
        )
        bare_patches(albedo, lawn, lay, _condition_rng(ground, lay.spec.seed, 35), model.season)
    worn_markings(
        albedo,
        mat_vis,
        lay,
        lay.epoch_years,
        _condition_rng(ground, lay.spec.seed, 38),
        model.content.marking_repaint_years,
    )
    if season == "autumn":
        leaf_litter(albedo, mat_vis, lay, _condition_rng(ground, lay.spec.seed, 36), model.season)
    lit_albedo = cv2.multiply(albedo, light_img, scale=1.0 / _LIGHT_SCALE)
    del albedo, light_img
    return cv2.multiply(lit_albedo, cv2.merge([tex_u8, tex_u8, tex_u8]), scale=1.0 / 128.0)


def _texture_table(season: str) -> np.ndarray:
    """uint8 [65536]: 128 * (1 + amplitude[material] * detail) for code ``material * 256 + detail + 128``."""
    amp = amplitude(season).astype(np.float64)
    detail = (np.arange(256, dtype=np.float64) - 128.0) * _DETAIL_SCALE
    table = 128.0 * (1.0 + amp[:, None] * detail[None, :])
    return np.clip(np.round(table), 0, 255).astype(np.uint8).ravel()


def lambert_table(sun: SunPosition) -> np.ndarray:
    """uint8 [65536]: max(0, n . s) * 180 for every int8 normal code ``(nx + 128) * 256 + (ny + 128)``."""
    sx = math.cos(sun.elevation_rad) * math.sin(sun.azimuth_rad)
    sy = -math.cos(sun.elevation_rad) * math.cos(sun.azimuth_rad)
    sz = math.sin(sun.elevation_rad)
    q = (np.arange(256, dtype=np.float64) - 128.0) / 127.0
    nx, ny = np.meshgrid(q, q, indexing="ij")
    nz = np.sqrt(np.clip(1.0 - nx * nx - ny * ny, 0.0, None))
    lam = np.maximum(nx * sx + ny * sy + nz * sz, 0.0)
    return np.clip(np.round(lam * _SHADE_SCALE), 0, 255).astype(np.uint8).ravel()


def normal_code(normal_xy: np.ndarray) -> np.ndarray:
    """uint16 [H, W] code of int8 normals [H, W, 2] for :func:`lambert_table`."""
    nx = (normal_xy[..., 0].astype(np.int16) + 128).astype(np.uint16)
    ny = (normal_xy[..., 1].astype(np.int16) + 128).astype(np.uint16)
    nx <<= 8
    nx |= ny
    return nx


def illumination(sun: SunPosition) -> tuple[np.ndarray, np.ndarray, float]:
    """(sun colour [3], sky colour [3], exposure) for a sun elevation: the light model the ground
    is rendered with, which the 3D scene's baked light (``mesh_tiles``) shares."""
    el = sun.elevation_rad
    warm = float(np.clip((math.radians(28.0) - el) / math.radians(24.0), 0.0, 1.0))
    sun_tint = np.array([1.0, 1.0 - 0.07 * warm, 1.0 - 0.2 * warm])
    sky_tint = np.array([0.88, 0.95, 1.1])
    ref = AMBIENT + DIRECT * math.sin(_REFERENCE_ELEVATION_RAD)
    now = AMBIENT + DIRECT * math.sin(el)
    # Auto-exposure makes up part of the lower light of a low sun.
    exposure = (1.0 / ref) * (ref / now) ** 0.6
    return sun_tint, sky_tint, exposure


def lambert_reference(normal_xy: np.ndarray, sun: SunPosition) -> np.ndarray:
    """float32 [H, W] max(0, n . s) with n from int8 (x, y) components."""
    sx = math.cos(sun.elevation_rad) * math.sin(sun.azimuth_rad)
    sy = -math.cos(sun.elevation_rad) * math.cos(sun.azimuth_rad)
    sz = math.sin(sun.elevation_rad)
    nx = normal_xy[..., 0].astype(np.float32)
    ny = normal_xy[..., 1].astype(np.float32)
    nx *= 1.0 / 127.0
    ny *= 1.0 / 127.0
    nz = 1.0 - nx * nx - ny * ny
    np.maximum(nz, 0.0, out=nz)
    np.sqrt(nz, out=nz)
    nz *= np.float32(sz)
    nx *= np.float32(sx)
    ny *= np.float32(sy)
    nz += nx
    nz += ny
    np.maximum(nz, 0.0, out=nz)
    return nz


def _gap_fraction(state: LeafState, model: EpochModel) -> float:
    """The share of a deciduous crown's pixels that are gaps in ``state`` (0 unless thinning)."""
    return round(1.0 - model.season.autumn_leaf_fraction, 4) if state == "partial" else 0.0


def _drop_other_states(layout: Layout, prefix: str, key: str) -> None:
    """Keep one leaf state's cache entry of ``prefix`` (conditions come grouped by season: memory is the limit)."""
    if layout._cache.get(KEEP_LEAF_STATES):
        return
    for other in [k for k in layout._cache if k.startswith(prefix) and k != key]:
        del layout._cache[other]


def _composite(
    layout: Layout, state: LeafState, gaps: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(material, texture code, normal code) of the visible surface: crowns over the ground (cached).

    Texture code: uint16 ``material * 256 + detail + 128``; normal code: see :func:`normal_code`.
    """
    key = f"composite:{state}:{gaps}"
    if key not in layout._cache:
        _drop_other_states(layout, "composite:", key)
        _drop_other_states(layout, "lawn:", f"lawn:{state}:{gaps}")
        visible = visible_canopy(layout, state, gaps)
        mat = np.where(visible, layout.canopy, layout.material)
        detail = np.where(visible, layout.canopy_detail, layout.ground_detail)
        tex_code = mat.astype(np.uint16)
        tex_code <<= 8
        tex_code |= (detail.astype(np.int16) + 128).astype(np.uint16)
        del detail
        code = np.where(visible, normal_code(layout.canopy_normal_xy), normal_code(layout.surface_normal_xy))
        layout._cache[key] = (mat, tex_code, code)
    return layout._cache[key]  # type: ignore[no-any-return]


def _albedo(
    layout: Layout, mat_vis: np.ndarray, season: str, ground: GroundCondition, state: LeafState, gaps: float
) -> np.ndarray:
    """uint8 [H, W, 3] albedo with seasonal overlays (bare limbs) and wetness."""
    pal = palette(season)
    m3 = cv2.merge([mat_vis, mat_vis, mat_vis])
    albedo = cv2.LUT(m3, pal.reshape(256, 1, 3))
    del m3
    if state == "off":
        _overlay_branches(layout, albedo, snow=season == "winter-snow")
    elif state == "partial":
        # Limbs show through the gaps of a thinning crown (not over the leaves that are left).
        _overlay_branches(layout, albedo, snow=False, where=~visible_canopy(layout, state, gaps))
    if ground.wetness > 0.0:
        _wet(layout, albedo, mat_vis, ground.wetness)
    return albedo


def _overlay_branches(
    layout: Layout, albedo: np.ndarray, *, snow: bool, where: np.ndarray | None = None
) -> None:
    idx, values = _branch_cache(layout)
    if where is not None:
        keep = where.ravel()[idx]
        idx, values = idx[keep], values[keep]
    flat = albedo.reshape(-1, 3)
    alpha = (values.astype(np.float32) * ((0.6 if snow else 0.75) / 255.0))[:, None]
    bark = np.array([74, 66, 58] if not snow else [96, 90, 86], dtype=np.float32)
    flat[idx] = (flat[idx] * (1.0 - alpha) + bark * alpha).astype(np.uint8)


def _branch_cache(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """(flat pixel indices, densities) of the leaf-off branch overlay (cached)."""
    key = "branches"
    if key not in layout._cache:
        density = draw_branches(layout.objects.trees, layout.shape, layout.gsd_m, layout.spec.seed)
        idx = np.flatnonzero(density).astype(np.int32)
        layout._cache[key] = (idx, density.ravel()[idx])
    return layout._cache[key]  # type: ignore[no-any-return]


def _wet(layout: Layout, albedo: np.ndarray, mat_vis: np.ndarray, wetness: float) -> None:
    """Wet paving is darker and shows puddles of reflected sky; roofs and lawns darken a bit."""
    factor = np.ones(256, dtype=np.float32)
    paved_like = [
        Material.ASPHALT,
        Material.ASPHALT_EDGE,
        Material.ASPHALT_PATCH,
        Material.ASPHALT_MINOR,
        Material.ASPHALT_PATCH_MINOR,
        Material.DRIVEWAY_ASPHALT,
        Material.CURB,
        Material.SIDEWALK,
        Material.DRIVEWAY_CONCRETE,
        Material.DRIVEWAY_UNCLEARED,
        Material.PATIO,
        Material.PAVERS,
        Material.POOL_DECK,
        Material.MARKING_WHITE,
        Material.MARKING_YELLOW,
    ]
    for material in paved_like:
        factor[material] = 1.0 - 0.42 * wetness
    factor[int(Material.ROOF_0) : int(Material.ROOF_TRIM_9) + 1] = 1.0 - 0.18 * wetness
    factor[int(Material.ROOF_REPAIR_0) : int(Material.ROOF_REPAIR_9) + 1] = 1.0 - 0.18 * wetness
    factor[int(Material.LAWN_0) : int(Material.LAWN_5) + 1] = 1.0 - 0.1 * wetness
    factor[Material.GRASS] = factor[Material.GRASS_ROUGH] = 1.0 - 0.1 * wetness
    f = cv2.LUT(mat_vis, np.round(factor * 255.0).astype(np.uint8).reshape(1, 256))
    cv2.multiply(albedo, cv2.merge([f, f, f]), dst=albedo, scale=1.0 / 255.0)
    del f
    # Puddles on the carriageway where the coarse texture is low (the road surface dips).
    road = (
        (mat_vis == Material.ASPHALT)
        | (mat_vis == Material.ASPHALT_EDGE)
        | (mat_vis == Material.ASPHALT_MINOR)
    )
    puddles = road & (layout.ground_detail < -int(60 + 40 * (1.0 - wetness)))
    albedo[puddles] = (128, 136, 146)


def _condition_rng(ground: GroundCondition, seed: int, stream: int) -> np.random.Generator:
    """A generator seeded by the layout seed and the whole ground condition (stable hash)."""
    digest = hashlib.sha256(ground.model_dump_json().encode()).digest()
    return np.random.default_rng(np.random.SeedSequence([seed, stream, int.from_bytes(digest[:8], "little")]))


def _lawn_mask(layout: Layout, state: LeafState, gaps: float, mat_vis: np.ndarray) -> np.ndarray:
    """uint8 [H, W] 1 where the visible surface is lawn or open grass (cached per leaf state)."""
    key = f"lawn:{state}:{gaps}"
    if key not in layout._cache:
        lawn_lut = np.zeros(256, dtype=np.uint8)
        lawn_lut[np.isin(SEMANTIC_OF_MATERIAL, [SemanticClass.LAWN, SemanticClass.GRASS])] = 1
        layout._cache[key] = cv2.LUT(mat_vis, lawn_lut)
    return layout._cache[key]  # type: ignore[no-any-return]


def _epoch_grain(tex_u8: np.ndarray, lawn: np.ndarray, ground: GroundCondition, seed: int) -> None:
    """Per-condition grain on lawns and open grass (``lawn`` 1), in place (uint8 factor, 128 = 1).

    Blades and thatch at 0.1 m do not stay put between two dates, unlike streets and roofs:
    each condition gets its own +-8 % grain there, so matching has to rely on structure.
    """
    rng = _condition_rng(ground, seed, 33)
    grain = rng.integers(118, 139, tex_u8.shape, dtype=np.uint8)
    neutral = np.full_like(grain, 128)
    cv2.copyTo(grain, lawn, neutral)  # grain on lawns, 1.0 elsewhere
    del grain
    cv2.multiply(tex_u8, neutral, dst=tex_u8, scale=1.0 / 128.0)


def warm_caches(
    layout: Layout, seasons: tuple[str, ...] | list[str], model: EpochModel = DEFAULT_EPOCH_MODEL
) -> None:
    """Compute the per-layout render caches that ``seasons`` need, keeping both leaf states.

    For forked render workers: caches made in the parent are shared copy-on-write instead of
    being recomputed by every worker. Holds both leaf states' composites (about 130 MB more at
    the default size than the one-state cache); rendering results do not change.
    """
    layout._cache[KEEP_LEAF_STATES] = True
    for state in sorted({leaf_state(season) for season in seasons}):
        gaps = _gap_fraction(state, model)
        mat_vis, _, _ = _composite(layout, state, gaps)
        _lawn_mask(layout, state, gaps, mat_vis)
        elevated_receivers(layout, state == "off", partial_leaves=gaps)
    if any(leaf_state(season) != "on" for season in seasons) and "branches" not in layout._cache:
        _branch_cache(layout)


def cloud_shadow(shape: tuple[int, int], gsd_m: float, ground: GroundCondition, seed: int) -> np.ndarray:
    """float32 [H, W] cloud-shadow cover (0 clear .. 1 shadowed), ``cloud_cover`` of the area."""
    rng = _condition_rng(ground, seed, 31)
    rows, cols = shape
    # Build at 1/8 resolution (clouds have 50-200 m features), then upsample.
    small_shape = (rows // 8 + 1, cols // 8 + 1)
    small_gsd = gsd_m * 8
    field = value_noise(small_shape, 120.0 / small_gsd, rng) + 0.45 * value_noise(
        small_shape, 35.0 / small_gsd, rng
    )
    threshold = float(np.quantile(field, 1.0 - ground.cloud_cover))
    soft = np.clip((field - threshold) / 0.35 + 0.5, 0.0, 1.0).astype(np.float32)
    return cv2.resize(soft, (cols, rows), interpolation=cv2.INTER_LINEAR)


__all__ = [
    "AMBIENT",
    "DIRECT",
    "cloud_shadow",
    "illumination",
    "render_layout",
    "warm_caches",
]
