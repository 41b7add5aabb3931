"""The calibrated decision: each candidate's evidence against its chance level, as a posterior.

A fixed inlier count or peak ratio means different things on different frames: a textured frame
gathers a dozen RANSAC inliers against any tile by chance, a bare one hardly three, and at a
drone's scale the right tile of another date and season often has fewer inliers than a fixed
threshold asks for, while still standing far above chance. So every candidate's evidence is read
against what the same matcher gives the same frame on a tile that cannot match it: the tile
mirrored left-right (no similarity aligns a frame with a mirrored tile;
:attr:`uasnav.vision.records.MatchResult.chance`).

For candidate ``j`` with evidence ``e_j`` (RANSAC inliers, or the dense correlation's peak ratio)
and chance draws ``c_1..c_n`` (one per candidate tile, the frame's own null sample):

1. **Transform** to a scale on which chance is homoscedastic: ``x = 2 sqrt(k + 3/8)`` for an
   inlier count ``k`` (Anscombe: unit variance for a Poisson count), ``x = ln r`` for a peak
   ratio ``r``.
2. **Chance level** of the frame: ``m = mean_j x(c_j)``; **excess** ``z_j = (x(e_j) - m) / s(m)``
   with the null's spread ``s(m) = spread + spread_per_level * m`` (the dense null widens with its
   level: frames of regular street grids correlate more by chance, and more variably).
3. **p-value** ``p_j = P0(Z >= z_j)`` under a Student-t null with ``tail_dof`` degrees of freedom
   (heavier than Gaussian: repeated structure - lots, roofs - makes the wrong-place tail fat).
4. **Likelihood ratio** from the p-value, by the calibration of Sellke, Bayarri and Berger (2001,
   "Calibration of p values for testing precise null hypotheses"): ``LR_j = 1 / (-e p_j ln p_j)``
   for ``p_j < 1/e``, else 1 - the largest Bayes factor against chance that a p-value can carry
   under any alternative whose p-values have a decreasing density. It needs no model of how the
   right tile's evidence is distributed, which is what changes with the season and the years;
   only chance, which is measured on every frame.
5. **Posterior over placements.** The candidate with the largest ``LR`` anchors; candidates whose
   fits place the vehicle where the anchor's does support it (one placement), the others are
   rivals. With equal priors for "the vehicle is where candidate ``j`` places it" and for "none
   of them" (weight ``none_weight``), and the candidates' evidences independent given the
   placement, ``P(anchor) = LR_a / (none_weight + LR_a + sum_rivals LR_r)``: the runner-up
   enters through its own likelihood ratio, chance through the ``none`` term.
6. **Accept** when ``P(anchor) >= accept_posterior``; the answer is then the supporting candidate
   whose grid cell holds the vehicle (a frame between cells, or of a place that is no candidate's
   cell, is refused as before).

A frame refused alone still carries its placements' likelihood ratios: the fusion over frames
(:mod:`uasnav.vision.fusion`) weighs them into the belief (``Evidence.likelihood_ratio``).

The parameters of :class:`EvidenceCalibration` come from ``benchmarks/decision_calibration.py``
(the null's spread and tail from chance draws and wrong placements of the simulator's conditions,
epochs and scenes; the acceptance level from the rate of wrong answers it allows).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

from pydantic import Field
from scipy import stats

from uasnav.config import FrozenModel

EvidenceKind = Literal["inliers", "peak_ratio"]


class NullModel(FrozenModel):
    """How one kind of evidence spreads by chance around the frame's chance level (transformed scale)."""

    spread: float = Field(gt=0.0, description="the null's spread at chance level 0")
    spread_per_level: float = Field(default=0.0, ge=0.0, description="growth of the spread with the level")
    tail_dof: float = Field(
        default=4.0, gt=0.5, description="Student-t degrees of freedom of the null's tail"
    )


class EvidenceCalibration(FrozenModel):
    """The calibrated decision's parameters (module docstring): null models and acceptance."""

    peak_ratio: NullModel = NullModel(spread=0.005, spread_per_level=0.8, tail_dof=4.0)
    inliers: NullModel = NullModel(spread=1.0, tail_dof=4.0)
    accept_posterior: float = Field(
        default=0.99,
        gt=0.5,
        lt=1.0,
        description="posterior of the anchor's placement at which it is accepted",
    )
    none_weight: float = Field(
        default=1.0, gt=0.0, description="prior weight of 'the vehicle is at no candidate's placement'"
    )
    max_likelihood_ratio: float = Field(
        default=1e12, gt=1.0, description="likelihood ratios are capped here (p-values underflow)"
    )

    def null(self, kind: EvidenceKind) -> NullModel:
        return self.peak_ratio if kind == "peak_ratio" else self.inliers


def transformed(value: float, kind: EvidenceKind) -> float:
    """The evidence on the scale where chance spreads evenly: ``ln r``, or ``2 sqrt(k + 3/8)``."""
    if kind == "peak_ratio":
        return math.log(max(value, 1.0)) if math.isfinite(value) else math.log(1e6)
    return 2.0 * math.sqrt(max(value, 0.0) + 0.375)


def chance_level(chances: Sequence[float], kind: EvidenceKind) -> float:
    """The frame's chance level: the mean transformed chance draw (NaN draws skipped; NaN of none)."""
    values = [transformed(c, kind) for c in chances if math.isfinite(c)]
    return sum(values) / len(values) if values else math.nan


def excess(value: float, level: float, kind: EvidenceKind, calibration: EvidenceCalibration) -> float:
    """``z``: the transformed evidence above the frame's chance level, in units of the null's spread."""
    model = calibration.null(kind)
    spread = model.spread + model.spread_per_level * max(level, 0.0)
    return (transformed(value, kind) - level) / spread


def null_p_value(z: float, kind: EvidenceKind, calibration: EvidenceCalibration) -> float:
    """``P0(Z >= z)``: how often chance reaches this excess."""
    return float(stats.t.sf(z, calibration.null(kind).tail_dof))


def likelihood_ratio_from_p(p: float, cap: float = 1e12) -> float:
    """The Sellke-Bayarri-Berger calibration ``1 / (-e p ln p)`` (1 for ``p >= 1/e``), capped."""
    if not p < 1.0 / math.e:
        return 1.0
    if p <= 0.0:
        return cap
    return min(cap, 1.0 / (-math.e * p * math.log(p)))


def likelihood_ratio(
    value: float, level: float, kind: EvidenceKind, calibration: EvidenceCalibration
) -> float:
    """How much more likely this evidence is where the candidate places the vehicle than by chance."""
    if not (math.isfinite(level) and not math.isnan(value)):
        return 1.0
    z = excess(value, level, kind, calibration)
    return likelihood_ratio_from_p(null_p_value(z, kind, calibration), calibration.max_likelihood_ratio)


def placement_posterior(anchor_lr: float, rival_lrs: Sequence[float], none_weight: float) -> float:
    """``LR_a / (none_weight + LR_a + sum(rivals))``: the anchor's placement against chance and rivals."""
    return anchor_lr / (none_weight + anchor_lr + sum(rival_lrs))


__all__ = [
    "EvidenceCalibration",
    "EvidenceKind",
    "NullModel",
    "chance_level",
    "excess",
    "likelihood_ratio",
    "likelihood_ratio_from_p",
    "null_p_value",
    "placement_posterior",
    "transformed",
]
