"""The state of living surfaces on the day of an acquisition: lawns, bare patches, crowns, fallen leaves.

What a season does beyond the palette (``appearance``), drawn for each condition (its season,
day and years seed the draws, ``render._condition_rng``) with the rates of
:class:`~uasnav.world.procedural.epoch_model.SeasonModel`:

* **dry and green lawns**: a lot's lawn is watered or dormant. A smooth field of a lot's size
  (``lawn_dry_wavelength_m``), half of it kept from one acquisition to the next (the owners who
  water) and half the day's, decides where lawns read straw-coloured: ``lawn_dry_fraction`` of
  the lawn area in that season, with soft edges;
* **patterns of metres on lawns**: patchy grass of the season's own kind, drawn for the day
  (``lawn_pattern_amplitude``: small in summer, large in autumn);
* **ragged edges**: grass grown over the edges of paths, drives and patios
  (``edge_overgrowth_m``), as a lawn is edged one week and not the next;
* **worn markings**: road paint as old as the day makes it (``marking_repaint_years``);
* **bare patches**: worn soil where lawns are trodden and mown short (``bare_patch_fraction``),
  drawn afresh for every acquisition;
* **autumn crowns**: deciduous crowns keep ``autumn_leaf_fraction`` of their leaves; the gaps
  open first between the clumps and at the crown's rim (the crown's own texture decides), and
  the ground and limbs show through them (:func:`crown_gap_threshold`, used by the
  renderer's composite and by the shadows);
* **fallen leaves**: under and downwind of deciduous crowns (within ``leaf_litter_reach_m``),
  in clumps of leaves on lawns, beds, paving and gutters, raked off some lots and not others,
  covering up to ``leaf_litter_cover`` of the ground.

Everything works on uint8 rasters through cv2, in place, and is computed on grids coarser than
the layout (fields of metres) where it can be.
"""

from __future__ import annotations

import math
from typing import Literal

import cv2
import numpy as np

from uasnav.world.procedural.classes import DECIDUOUS, SEMANTIC_OF_MATERIAL, Material, SemanticClass
from uasnav.world.procedural.epoch_model import SeasonModel
from uasnav.world.procedural.layout import Layout
from uasnav.world.procedural.noise import value_noise

LeafState = Literal["on", "partial", "off"]
_LEAF_OFF = frozenset({"winter-bare", "winter-snow"})
#: Colours (sRGB albedo) of a dormant lawn, worn soil and fallen leaves (oranges, browns, yellows).
_STRAW = np.array([152, 140, 96], dtype=np.float32)
_SOIL = np.array([126, 104, 80], dtype=np.float32)
_LEAVES = np.array([[176, 98, 40], [150, 80, 40], [196, 150, 60], [120, 78, 48], [164, 120, 52]], np.uint8)
_GROUND_LIKE = (
    SemanticClass.LAWN,
    SemanticClass.GRASS,
    SemanticClass.SIDEWALK,
    SemanticClass.DRIVEWAY,
    SemanticClass.GARDEN_BED,
    SemanticClass.CURB,
    SemanticClass.ROAD,
    SemanticClass.POOL_DECK,
    SemanticClass.COURT,
    SemanticClass.BARE_SOIL,
)


def leaf_state(season: str) -> LeafState:
    """Deciduous crowns in leaf, thinning (autumn) or bare (winter)."""
    if season in _LEAF_OFF:
        return "off"
    return "partial" if season == "autumn" else "on"


def _deciduous_canopy(layout: Layout) -> np.ndarray:
    return (layout.canopy > 0) & (layout.canopy < int(Material.TREE_SPRUCE_0))


def crown_gap_threshold(layout: Layout, gap_fraction: float) -> int:
    """The crown detail below which a deciduous crown pixel is a gap, for ``gap_fraction`` of them."""
    key = f"crown-gaps:{gap_fraction:.4f}"
    if key not in layout._cache:
        sub = layout.canopy[::3, ::3]
        deciduous = (sub > 0) & (sub < int(Material.TREE_SPRUCE_0))
        values = layout.canopy_detail[::3, ::3][deciduous]
        threshold = (
            -128 if values.size == 0 or gap_fraction <= 0.0 else int(np.quantile(values, gap_fraction))
        )
        layout._cache[key] = threshold
    return int(layout._cache[key])


def visible_canopy(layout: Layout, state: LeafState, gap_fraction: float) -> np.ndarray:
    """bool [H, W]: where a crown, not the ground under it, is seen from above."""
    if state == "off":
        return np.asarray(layout.canopy >= int(Material.TREE_SPRUCE_0))
    if state == "on" or gap_fraction <= 0.0:
        return np.asarray(layout.canopy > 0)
    threshold = crown_gap_threshold(layout, gap_fraction)
    evergreen = layout.canopy >= int(Material.TREE_SPRUCE_0)
    return np.asarray(evergreen | ((layout.canopy > 0) & (layout.canopy_detail > threshold)))


def _lot_field(
    shape: tuple[int, int], gsd_m: float, wavelength_m: float, rng: np.random.Generator
) -> np.ndarray:
    """float32 [H/8, W/8] unit-std smooth noise of ``wavelength_m`` features, at an eighth of the resolution."""
    small = (shape[0] // 8 + 1, shape[1] // 8 + 1)
    field = value_noise(small, wavelength_m / (8.0 * gsd_m), rng)
    return (field - field.mean()) / max(float(field.std()), 1e-6)


def _upsampled_u8(small: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    return np.asarray(cv2.resize(small, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR), dtype=np.uint8)


#: Rows worked on at a time where a whole-mosaic temporary is not needed: the per-pixel arithmetic
#: is the same, its temporaries a band's (the blend's were six mosaics', 0.35 GB at 5200 x 4200 px).
_BAND_ROWS = 512


def _blend_where(albedo: np.ndarray, weight_u8: np.ndarray, colour: np.ndarray) -> None:
    """``albedo = albedo * (1 - w) + colour * w`` with ``w = weight_u8 / 255``, in place."""
    tint_rgb = np.clip(np.round(colour), 0, 255).astype(np.uint8)
    for top in range(0, albedo.shape[0], _BAND_ROWS):
        rows = slice(top, top + _BAND_ROWS)
        weight = weight_u8[rows]
        inverse = cv2.subtract(np.full_like(weight, 255), weight)
        tint = np.empty_like(albedo[rows])
        tint[:] = tint_rgb
        kept = cv2.multiply(albedo[rows], cv2.merge([inverse, inverse, inverse]), scale=1.0 / 255.0)
        added = cv2.multiply(tint, cv2.merge([weight, weight, weight]), scale=1.0 / 255.0)
        albedo[rows] = cv2.add(kept, added)


def dry_lawns(
    albedo: np.ndarray,
    lawn: np.ndarray,
    season: str,
    layout: Layout,
    day_rng: np.random.Generator,
    model: SeasonModel,
) -> None:
    """Dormant, straw-coloured lawns where the season's share of them is dry (``lawn`` uint8 1), in place."""
    fraction = float(model.lawn_dry_fraction.get(season, 0.0))
    if fraction <= 0.0 or not lawn.any():
        return
    shape, g = layout.shape, layout.gsd_m
    persistent = _lot_field(
        shape, g, model.lawn_dry_wavelength_m, np.random.default_rng([layout.spec.seed, 34])
    )
    field = math.sqrt(0.5) * persistent + math.sqrt(0.5) * _lot_field(
        shape, g, model.lawn_dry_wavelength_m, day_rng
    )
    threshold = float(np.quantile(field, 1.0 - fraction))
    # Soft edges over a few metres: dryness ramps over 0.6 std of the field.
    dry = np.clip((field - threshold) / 0.6 + 0.5, 0.0, 1.0) * 0.85
    weight = _upsampled_u8(np.round(dry * 255.0).astype(np.uint8), shape)
    cv2.multiply(weight, lawn, dst=weight)
    _blend_where(albedo, weight, _STRAW)


def bare_patches(
    albedo: np.ndarray, lawn: np.ndarray, layout: Layout, day_rng: np.random.Generator, model: SeasonModel
) -> None:
    """Worn patches of soil on lawns (``lawn`` uint8 1), in place."""
    if model.bare_patch_fraction <= 0.0 or not lawn.any():
        return
    shape, g = layout.shape, layout.gsd_m
    small = (shape[0] // 4 + 1, shape[1] // 4 + 1)
    field = value_noise(small, 1.6 / (4.0 * g), day_rng) + 0.5 * value_noise(small, 0.5 / (4.0 * g), day_rng)
    threshold = float(np.quantile(field, 1.0 - model.bare_patch_fraction))
    patch = np.clip((field - threshold) / (0.25 * float(field.std()) + 1e-6), 0.0, 1.0) * 0.8
    weight = np.asarray(
        cv2.resize(
            np.round(patch * 255.0).astype(np.uint8), (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR
        ),
        dtype=np.uint8,
    )
    cv2.multiply(weight, lawn, dst=weight)
    _blend_where(albedo, weight, _SOIL)


def _litter_density(layout: Layout, model: SeasonModel) -> np.ndarray:
    """uint8 [H/4, W/4] nearness to deciduous crowns (255 under them), blown ``leaf_litter_reach_m`` out (cached)."""
    key = f"litter-density:{model.leaf_litter_reach_m:.3f}"
    if key not in layout._cache:
        h, w = layout.shape
        crowns = cv2.resize(
            _deciduous_canopy(layout).astype(np.float32),
            (w // 4 + 1, h // 4 + 1),
            interpolation=cv2.INTER_AREA,
        )
        sigma_px = 0.5 * model.leaf_litter_reach_m / (4.0 * layout.gsd_m)
        near = cv2.GaussianBlur(crowns, (0, 0), sigma_px)
        near = np.clip(np.maximum(near * 2.2, crowns), 0.0, 1.0)
        layout._cache[key] = np.round(near * 255.0).astype(np.uint8)
    return layout._cache[key]  # type: ignore[no-any-return]


def leaf_litter(
    albedo: np.ndarray,
    mat_vis: np.ndarray,
    layout: Layout,
    day_rng: np.random.Generator,
    model: SeasonModel,
) -> None:
    """Fallen leaves in clumps on the ground under and near deciduous crowns (autumn), in place."""
    if model.leaf_litter_cover <= 0.0 or not any(t.species in DECIDUOUS for t in layout.objects.trees):
        return
    h, w = layout.shape
    g = layout.gsd_m
    near = _litter_density(layout, model).astype(np.float32) / 255.0
    small = near.shape
    # Raked lots and unraked ones: a lot-sized field scales the cover between a fifth and all of it.
    raked = 0.6 + 0.4 * np.tanh(value_noise(small, 20.0 / (4.0 * g), day_rng) * 1.5)
    cover = near * raked * model.leaf_litter_cover
    # Drifts of leaves a metre or two across, clumps in them, single leaves at their edges
    # (at half resolution).
    half = (h // 2 + 1, w // 2 + 1)
    clumps = value_noise(half, 1.4 / (2.0 * g), day_rng)
    clumps += np.float32(0.55) * value_noise(half, 0.35 / (2.0 * g), day_rng)
    clumps += np.float32(0.35) * value_noise(half, 0.12 / (2.0 * g), day_rng)
    clumps = (clumps - clumps.mean()) / max(float(clumps.std()), 1e-6)
    cover_half = cv2.resize(cover.astype(np.float32), (half[1], half[0]), interpolation=cv2.INTER_LINEAR)
    # A pixel is leaf where the clump field exceeds the quantile its cover asks for (normal approx.).
    z = np.float32(1.2) - np.float32(2.4) * cover_half
    leaf_half = (clumps > z).astype(np.uint8)
    leaf = np.asarray(cv2.resize(leaf_half, (w, h), interpolation=cv2.INTER_NEAREST), dtype=np.uint8)
    # Where leaves stay: lawns, beds and paths; along the curb in the gutter; the lanes are swept
    # by traffic (a leaf in four stays).
    ground_lut = np.zeros(256, dtype=np.uint8)
    ground_lut[np.isin(SEMANTIC_OF_MATERIAL, [int(c) for c in _GROUND_LIKE])] = 4
    for lane in (
        Material.ASPHALT,
        Material.ASPHALT_MINOR,
        Material.ASPHALT_PATCH,
        Material.ASPHALT_PATCH_MINOR,
    ):
        ground_lut[int(lane)] = 1
    keep = cv2.LUT(mat_vis, ground_lut)
    swept = day_rng.integers(0, 4, size=leaf.shape, dtype=np.uint8) < keep
    leaf &= swept.view(np.uint8)
    idx = np.flatnonzero(leaf)
    if idx.size == 0:
        return
    colours = _LEAVES[day_rng.integers(0, len(_LEAVES), idx.size)]
    albedo.reshape(-1, 3)[idx] = colours


def worn_markings(
    albedo: np.ndarray,
    mat_vis: np.ndarray,
    layout: Layout,
    years: int,
    day_rng: np.random.Generator,
    repaint_years: float,
) -> None:
    """Road markings as worn as their paint is old on the day, in place (repainted every ``repaint_years``).

    Each stretch of street (a smooth field of about 60 m) was last repainted at its own phase of
    the cycle, so the paint's age on the day is ``(years + phase) mod repaint_years``: fresh lines
    are bright and whole, old ones faded towards the asphalt and broken where tyres wear them.
    """
    marking = (mat_vis == Material.MARKING_WHITE) | (mat_vis == Material.MARKING_YELLOW)
    if repaint_years <= 0.0 or not marking.any():
        return
    h, w = layout.shape
    g = layout.gsd_m
    small = (h // 16 + 1, w // 16 + 1)
    phase_rng = np.random.default_rng(np.random.SeedSequence([layout.spec.seed, 37]))
    phase = (value_noise(small, 60.0 / (16.0 * g), phase_rng) * 0.5 + 0.5) * repaint_years
    age = np.mod(phase + years, repaint_years) / repaint_years  # 0 fresh .. 1 due
    age_full = cv2.resize(age.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    rows, cols = np.nonzero(marking)
    wear = age_full[rows, cols]
    # Broken where worn through: a patchy field of decimetres against the wear.
    patches = value_noise((h // 2 + 1, w // 2 + 1), 0.25 / (2.0 * g), day_rng)[rows // 2, cols // 2]
    fade = np.clip(0.7 * wear + (patches < (2.0 * wear - 1.4)) * 0.3, 0.0, 1.0)[:, None]
    asphalt = np.array([94.0, 96.0, 98.0])
    pixels = albedo[rows, cols].astype(np.float32)
    albedo[rows, cols] = np.clip(pixels * (1.0 - fade) + asphalt * fade, 0, 255).astype(np.uint8)


def lawn_patterns(
    albedo: np.ndarray,
    lawn: np.ndarray,
    season: str,
    layout: Layout,
    day_rng: np.random.Generator,
    model: SeasonModel,
) -> None:
    """The day's patterns of metres on lawns (``lawn`` uint8 1), in place: brightness ``1 + A s``.

    Grass seen from above at a metre's scale is patchy with the state of the season: thin and
    stressed spots in a dry summer week, moss, leaf stain and uneven recovery in autumn, frost
    heave and dead patches after winter. ``s`` is a field of 1.5 m and 6 m features drawn for
    the day, ``A`` the season's amplitude (``lawn_pattern_amplitude``): two acquisitions of the
    same season differ a little, of different seasons a lot.
    """
    amp = float(model.lawn_pattern_amplitude.get(season, 0.0))
    if amp <= 0.0 or not lawn.any():
        return
    shape, g = layout.shape, layout.gsd_m
    small = (shape[0] // 4 + 1, shape[1] // 4 + 1)
    field = value_noise(small, 1.5 / (4.0 * g), day_rng)
    cv2.scaleAdd(value_noise(small, 6.0 / (4.0 * g), day_rng), 0.8, field, dst=field)
    field *= np.float32(amp / max(float(field[::5, ::5].std()), 1e-6))
    gain = np.clip(np.round((1.0 + field) * 128.0), 0, 255).astype(np.uint8)
    gain = np.asarray(cv2.resize(gain, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR), dtype=np.uint8)
    neutral = np.full_like(gain, 128)
    cv2.copyTo(gain, lawn, neutral)
    cv2.multiply(albedo, cv2.merge([neutral, neutral, neutral]), dst=albedo, scale=1.0 / 128.0)


_EDGED = (
    Material.SIDEWALK,
    Material.DRIVEWAY_CONCRETE,
    Material.DRIVEWAY_ASPHALT,
    Material.DRIVEWAY_UNCLEARED,
    Material.PATIO,
    Material.PAVERS,
    Material.CURB,
    Material.POOL_DECK,
)


def ragged_edges(
    albedo: np.ndarray,
    mat_vis: np.ndarray,
    lawn: np.ndarray,
    season: str,
    layout: Layout,
    day_rng: np.random.Generator,
    model: SeasonModel,
) -> None:
    """Grass grown over the edges of paths, drives and patios on the day, in place.

    A paved edge next to a lawn is edged one week and overgrown the next: the day's overgrowth
    reaches up to ``edge_overgrowth_m`` (by season) onto the paving, ragged along the edge (a
    field of decimetres), and takes the colour of the lawn beside it.
    """
    reach = float(model.edge_overgrowth_m.get(season, 0.0))
    if reach <= 0.0 or not lawn.any():
        return
    g = layout.gsd_m
    edged_lut = np.zeros(256, dtype=np.uint8)
    edged_lut[[int(m) for m in _EDGED]] = 1
    paved = cv2.LUT(mat_vis, edged_lut)
    near_lawn = cv2.dilate(lawn, np.ones((3, 3), np.uint8), iterations=max(1, math.ceil(reach / g)))
    band = cv2.multiply(paved, near_lawn)
    rows, cols = np.nonzero(band)
    if rows.size == 0:
        return
    distance = cv2.distanceTransform(1 - lawn, cv2.DIST_L2, 3)[rows, cols] * np.float32(g)
    h, w = layout.shape
    ragged = value_noise((h // 2 + 1, w // 2 + 1), 0.4 / (2.0 * g), day_rng)[rows // 2, cols // 2]
    grown = distance < np.float32(reach) * np.clip(ragged * 0.5 + 0.5, 0.0, 1.0)
    if not grown.any():
        return
    rows, cols = rows[grown], cols[grown]
    # The lawn's own colour beside it: the albedo a lawn-ward step away. One channel and one band
    # of rows at a time, read where grown (the same values): a whole-mosaic float RGB and its blur
    # were a world build's largest allocation (0.6 GB at 5200 x 4200 px).
    on_lawn = lawn > 0
    lawn_rgb = np.empty((rows.size, 3), np.float32)
    for channel in range(3):
        lawn_rgb[:, channel] = _box_mean_at(np.where(on_lawn, albedo[..., channel], 0), rows, cols)
    weight = _box_mean_at(lawn, rows, cols)[:, None]
    albedo[rows, cols] = np.clip(lawn_rgb / np.maximum(weight, 1e-3), 0, 255).astype(np.uint8)


def _box_mean_at(plane: np.ndarray, rows: np.ndarray, cols: np.ndarray, size: int = 7) -> np.ndarray:
    """``cv2.blur(plane.astype(float32), (size, size))[rows, cols]``, a band of rows at a time: a
    band with ``size // 2`` rows of halo holds every pixel its rows' windows see, so the values
    are the same without a whole-mosaic float copy and its blur."""
    halo, height = size // 2, plane.shape[0]
    out = np.empty(rows.size, np.float32)
    for top in range(0, height, _BAND_ROWS):
        bottom = min(height, top + _BAND_ROWS)
        inside = (rows >= top) & (rows < bottom)
        if inside.any():
            low, high = max(0, top - halo), min(height, bottom + halo)
            blurred = cv2.blur(plane[low:high].astype(np.float32), (size, size))
            out[inside] = blurred[rows[inside] - low, cols[inside]]
    return out


__all__ = [
    "LeafState",
    "bare_patches",
    "crown_gap_threshold",
    "dry_lawns",
    "lawn_patterns",
    "leaf_litter",
    "leaf_state",
    "ragged_edges",
    "visible_canopy",
    "worn_markings",
]
