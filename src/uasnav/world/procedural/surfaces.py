"""The state of living surfaces on the day of an acquisition: lawns, bare patches, crowns, fallen leaves.

What a season does beyond the palette (``appearance``), drawn for each condition (its season,
day and years seed the draws, ``render._condition_rng``) with the rates of
:class:`~uasnav.world.procedural.epoch_model.SeasonModel`:

* **dry and green lawns**: a lot's lawn is watered or dormant. A smooth field of a lot's size
  (``lawn_dry_wavelength_m``), half of it kept from one acquisition to the next (the owners who
  water) and half the day's, decides where lawns read straw-coloured: ``lawn_dry_fraction`` of
  the lawn area in that season, with soft edges;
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
        threshold = -128 if values.size == 0 or gap_fraction <= 0.0 else int(np.quantile(values, gap_fraction))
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


def _lot_field(shape: tuple[int, int], gsd_m: float, wavelength_m: float, rng: np.random.Generator) -> np.ndarray:
    """float32 [H/8, W/8] unit-std smooth noise of ``wavelength_m`` features, at an eighth of the resolution."""
    small = (shape[0] // 8 + 1, shape[1] // 8 + 1)
    field = value_noise(small, wavelength_m / (8.0 * gsd_m), rng)
    return (field - field.mean()) / max(float(field.std()), 1e-6)


def _upsampled_u8(small: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    return np.asarray(cv2.resize(small, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR), dtype=np.uint8)


def _blend_where(albedo: np.ndarray, weight_u8: np.ndarray, colour: np.ndarray) -> None:
    """``albedo = albedo * (1 - w) + colour * w`` with ``w = weight_u8 / 255``, in place."""
    inverse = cv2.subtract(np.full_like(weight_u8, 255), weight_u8)
    w3 = cv2.merge([weight_u8, weight_u8, weight_u8])
    i3 = cv2.merge([inverse, inverse, inverse])
    tint = np.empty_like(albedo)
    tint[:] = np.clip(np.round(colour), 0, 255).astype(np.uint8)
    kept = cv2.multiply(albedo, i3, scale=1.0 / 255.0)
    added = cv2.multiply(tint, w3, scale=1.0 / 255.0)
    cv2.add(kept, added, dst=albedo)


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
    persistent = _lot_field(shape, g, model.lawn_dry_wavelength_m, np.random.default_rng([layout.spec.seed, 34]))
    field = math.sqrt(0.5) * persistent + math.sqrt(0.5) * _lot_field(shape, g, model.lawn_dry_wavelength_m, day_rng)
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
        cv2.resize(np.round(patch * 255.0).astype(np.uint8), (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR),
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
            _deciduous_canopy(layout).astype(np.float32), (w // 4 + 1, h // 4 + 1), interpolation=cv2.INTER_AREA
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
    ground_lut = np.zeros(256, dtype=np.uint8)
    ground_lut[np.isin(SEMANTIC_OF_MATERIAL, [int(c) for c in _GROUND_LIKE])] = 1
    cv2.multiply(leaf, cv2.LUT(mat_vis, ground_lut), dst=leaf)
    idx = np.flatnonzero(leaf)
    if idx.size == 0:
        return
    colours = _LEAVES[day_rng.integers(0, len(_LEAVES), idx.size)]
    albedo.reshape(-1, 3)[idx] = colours


__all__ = [
    "LeafState",
    "bare_patches",
    "crown_gap_threshold",
    "dry_lawns",
    "leaf_litter",
    "leaf_state",
    "visible_canopy",
]
