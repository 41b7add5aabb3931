"""The calibrated decision: each candidate's evidence against its chance level, as a posterior.

A fixed inlier count or peak ratio means different things on different frames: a textured frame
gathers a dozen RANSAC inliers against any tile by chance, a bare one hardly three, and at a
drone's scale the right tile of another date and season often has fewer inliers than a fixed
threshold asks for, while still standing far above chance. So every candidate's evidence is read
against what the same matcher gives the same frame on a tile that cannot match it: the tile
mirrored left-right (no similarity aligns a frame with a mirrored tile;
:attr:`uasnav.vision.records.MatchResult.chance`).

For candidate ``j`` with evidence ``e_j`` (RANSAC inliers, or the dense correlation's peak ratio)
and chance draws ``c_1..c_n`` (one per candidate tile: the frame's own null sample):

1. **Transform** to a scale on which chance spreads evenly: ``x = 2 sqrt(k + 3/8)`` for an inlier
   count ``k`` (Anscombe: unit variance for a Poisson count), ``x = ln r`` for a peak ratio ``r``.
2. **Chance level** of the frame ``m = mean_j x(c_j)``, and the **excess**
   ``z_j = (x(e_j) - m - offset) / (spread + spread_per_level * m)``: how far the evidence stands
   above chance, in units of how far wrong placements spread. ``offset`` and the spread are those
   of *wrong placements* (plausible fits that put the vehicle a lot or a street away from the
   truth): repeated lots, roofs and street grids align more often than a mirrored tile does, so
   the mirror gives each frame its level and the wrong placements give the null its width.
3. **Likelihood ratio** ``LR_j = exp(slope * (z_j - even_excess))``: how much more often a right
   placement than a wrong one shows this excess. ``slope`` and ``even_excess`` (where the ratio is
   1) are a logistic fit of right against wrong placements over the simulator's conditions,
   epochs and scenes, divided by the prior odds of that sample (a density ratio). The excess, not
   the raw evidence, is what is fitted, so the ratio travels between textured and bare frames,
   tile sizes and ground sample distances.
4. **Placements.** Candidates are grouped, strongest first, with the first group whose fit puts
   the vehicle at the same place (neighbouring tiles overlap: the right placement is usually seen
   by two or three of them). A placement's ratio is its strongest candidate's times each other
   member's that exceeds 1 (``support_power``): ``LR_S = LR_head prod max(1, LR_j)``.
5. **Posterior.** With equal priors for "the vehicle is at placement ``S``" and for "at none of
   them" (weight ``none_weight``), and the evidence of different placements independent,
   ``P(S_best) = LR_best / (none_weight + LR_best + sum_rivals LR_r)``: the runner-up enters
   through its own likelihood ratio, chance through the ``none`` term.
6. **Accept** when ``P(S_best) >= accept_posterior`` (chosen on the simulator for the rate of
   wrong answers it allows); the answer is then the supporting candidate whose grid cell holds
   the vehicle (a frame between cells, or of a place that is no candidate's cell, is refused).

A frame refused alone still carries its placement's likelihood ratio (the rivals' counted
against it: ``LR_best none_weight / (none_weight + sum_rivals LR_r)``); the fusion over frames
(:mod:`uasnav.vision.fusion`) weighs it into the belief (``Evidence.likelihood_ratio``).

The parameters of :class:`EvidenceCalibration` are fitted by ``benchmarks/decision_calibration.py``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

from pydantic import Field

from uasnav.config import FrozenModel

EvidenceKind = Literal["inliers", "peak_ratio"]


class EvidenceModel(FrozenModel):
    """One kind of evidence: how wrong placements spread above the chance level, and the
    likelihood ratio of the excess (module docstring)."""

    offset: float = Field(default=0.0, description="wrong placements' median above the frame's chance level")
    spread: float = Field(gt=0.0, description="their robust spread at chance level 0 (transformed scale)")
    spread_per_level: float = Field(default=0.0, ge=0.0, description="growth of the spread with the level")
    slope: float = Field(gt=0.0, description="d ln(LR) / d excess: the logistic fit's slope")
    even_excess: float = Field(description="the excess at which a right and a wrong placement are as likely")


class EvidenceCalibration(FrozenModel):
    """The calibrated decision's parameters (module docstring), from benchmarks/decision_calibration.py."""

    # Fitted on the default world's flat frames at 640 x 480 and 256 x 192 px tiles (0.15 m/px), six
    # season-and-epoch conditions (docs/vision-benchmark.md, "The calibrated decision"); the 5 m NAIP
    # dates and the 3D scene were held out.
    peak_ratio: EvidenceModel = EvidenceModel(
        offset=-0.0069, spread=0.0452, spread_per_level=0.164, slope=0.735, even_excess=2.11
    )
    inliers: EvidenceModel = EvidenceModel(offset=0.0, spread=0.398, slope=1.017, even_excess=2.02)
    #: Matchers whose inliers were fitted on their own (``matcher_name``): with the compass and
    #: altimeter a wrong SIFT fit is rarely plausible, while XFeat's mutual matches gather more by
    #: chance; the pooled ``inliers`` model serves the others (ORB, ALIKED, LightGlue).
    inliers_by_matcher: dict[str, EvidenceModel] = Field(
        default_factory=lambda: {
            # 206 wrong placements; SIFT's 14 (with both priors its wrong fits are rarely plausible)
            # are too few to fit alone, so SIFT reads the pooled model.
            "xfeat": EvidenceModel(offset=0.0, spread=0.5115, slope=1.117, even_excess=1.74),
        }
    )
    accept_posterior: float = Field(
        default=0.95,
        gt=0.5,
        lt=1.0,
        description="posterior of the anchor's placement at which it is accepted",
    )
    none_weight: float = Field(
        default=1.0, gt=0.0, description="prior weight of 'the vehicle is at no candidate's placement'"
    )
    max_likelihood_ratio: float = Field(
        default=1e4,
        gt=1.0,
        description="a candidate's likelihood ratio is capped here: the calibration's ~2,300 wrong placements "
        "cannot show a larger one (the logistic fit beyond them is extrapolation); no decision measured "
        "changed between 1e4 and 1e12",
    )
    support_power: float = Field(
        default=1.0,
        ge=0.0,
        le=1.0,
        description="how a placement's other supporting candidates multiply its likelihood ratio (1: as "
        "independent evidence; 0: the strongest candidate alone)",
    )

    def model(self, kind: EvidenceKind, matcher: str | None = None) -> EvidenceModel:
        """The model of a kind of evidence; for inliers, the matcher's own where one was fitted."""
        if kind == "peak_ratio":
            return self.peak_ratio
        return self.inliers_by_matcher.get(matcher or "", self.inliers)


def transformed(value: float, kind: EvidenceKind) -> float:
    """The evidence on the scale where chance spreads evenly: ``ln r``, or ``2 sqrt(k + 3/8)``."""
    if kind == "peak_ratio":
        return math.log(max(value, 1.0)) if math.isfinite(value) else math.log(1e6)
    return 2.0 * math.sqrt(max(value, 0.0) + 0.375)


#: The fewest inliers a verified fit has (``geometry.estimate_similarity``): a mirrored tile that
#: gave no fit at all is read as this, so that chance and evidence are counted on one scale (a
#: 3-inlier fit is as little as any fit can be, not 3 above "nothing").
MIN_FIT_INLIERS = 3


def chance_level(chances: Sequence[float], kind: EvidenceKind) -> float:
    """The frame's chance level: the mean transformed chance draw (NaN draws skipped; NaN of none)."""
    floor = MIN_FIT_INLIERS if kind == "inliers" else 1.0
    values = [transformed(max(c, floor), kind) for c in chances if math.isfinite(c)]
    return sum(values) / len(values) if values else math.nan


def matcher_name(backend: str, algorithm: str) -> str:
    """The name an inlier model is fitted under: the feature backend, ``-lightglue`` for LightGlue."""
    return f"{backend}-lightglue" if algorithm == "lightglue" else backend


def excess(
    value: float,
    level: float,
    kind: EvidenceKind,
    calibration: EvidenceCalibration,
    matcher: str | None = None,
) -> float:
    """``z``: the transformed evidence above the frame's chance level, in wrong placements' spreads."""
    model = calibration.model(kind, matcher)
    spread = model.spread + model.spread_per_level * max(level, 0.0)
    return (transformed(value, kind) - level - model.offset) / spread


def likelihood_ratio(
    value: float,
    level: float,
    kind: EvidenceKind,
    calibration: EvidenceCalibration,
    matcher: str | None = None,
) -> float:
    """How much more likely this evidence is where the candidate places the vehicle than elsewhere."""
    if not (math.isfinite(level) and not math.isnan(value)):
        return 1.0
    model = calibration.model(kind, matcher)
    log_ratio = model.slope * (excess(value, level, kind, calibration, matcher) - model.even_excess)
    return min(calibration.max_likelihood_ratio, math.exp(min(log_ratio, 700.0)))


def placement_weight(head_lr: float, supporter_lrs: Sequence[float], support_power: float) -> float:
    """A placement's likelihood ratio: its strongest candidate's, times each other supporting
    candidate's that exceeds 1, to ``support_power`` (other tiles that see the same placement)."""
    weight = head_lr
    for ratio in supporter_lrs:
        weight *= max(1.0, ratio) ** support_power
    return weight


def placement_posterior(anchor_lr: float, rival_lrs: Sequence[float], none_weight: float) -> float:
    """``LR_a / (none_weight + LR_a + sum(rivals))``: the anchor's placement against chance and rivals."""
    return anchor_lr / (none_weight + anchor_lr + sum(rival_lrs))


__all__ = [
    "MIN_FIT_INLIERS",
    "EvidenceCalibration",
    "EvidenceKind",
    "EvidenceModel",
    "chance_level",
    "excess",
    "likelihood_ratio",
    "matcher_name",
    "placement_posterior",
    "placement_weight",
    "transformed",
]
