"""The benchmark's records and what is judged from them: rows, verdicts per epoch, real summaries and trend.

A :class:`RealismRow` is one measured ratio (a matcher, a synthetic condition and epoch or a
real pair of dates); a :class:`Verdict` sets a synthetic epoch against the median real ratio at
the same gap (inside or outside the tolerance); :func:`real_summary` and :func:`real_trend`
describe the real pairings per gap and as a log-linear trend over the years.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from uasnav.vision.realism.config import TOLERANCE

Kind = Literal["synthetic", "real"]


@dataclass(frozen=True)
class RealismRow:
    """One measured ratio (see the module docstring)."""

    matcher: str
    kind: Kind
    condition: str  # season-time-weather of a synthetic row; "reference" for years alone
    gap_years: int
    ratio: float
    median_inliers: float
    frames: int
    baseline_median_inliers: float
    reference: str = ""  # real: the reference date's file
    flight: str = ""  # real: the flight date's file
    scene: str = "flat"  # synthetic: "flat" (nadir views of the mosaic) or "3d" (the simulator's camera)
    recognition_rate: float | None = None  # the recogniser preset's correct recognitions per frame


@dataclass(frozen=True)
class Verdict:
    """A synthetic epoch against the real ratio at the same gap (median over real pairings)."""

    matcher: str
    gap_years: int
    synthetic_ratio: float
    real_ratio: float | None
    real_min: float | None
    real_max: float | None
    real_pairings: int
    relative_error: float | None
    inside: bool | None  # None: no real data at this gap

    @property
    def label(self) -> str:
        if self.inside is None:
            return "no real data"
        return "inside ±25 %" if self.inside else "OUTSIDE ±25 %"


@dataclass
class RealismResult:
    rows: list[RealismRow]
    verdicts: list[Verdict]
    metadata: dict[str, Any] = field(default_factory=dict)


def verdicts(rows: Sequence[RealismRow], tolerance: float = TOLERANCE) -> list[Verdict]:
    """Every synthetic ``reference`` epoch (> 0) against the median real ratio at its gap."""
    out = []
    for row in rows:
        if (
            row.kind != "synthetic"
            or row.condition != "reference"
            or row.gap_years == 0
            or row.scene != "flat"
        ):
            continue
        real = [
            r.ratio
            for r in rows
            if r.kind == "real" and r.matcher == row.matcher and r.gap_years == row.gap_years
        ]
        real = [v for v in real if math.isfinite(v)]
        if not real:
            out.append(Verdict(row.matcher, row.gap_years, row.ratio, None, None, None, 0, None, None))
            continue
        target = float(np.median(real))
        error = row.ratio / target - 1.0 if target > 0 else math.inf
        out.append(
            Verdict(
                row.matcher,
                row.gap_years,
                row.ratio,
                target,
                float(min(real)),
                float(max(real)),
                len(real),
                error,
                bool(abs(error) <= tolerance),
            )
        )
    return out


def real_summary(rows: Sequence[RealismRow]) -> list[dict[str, Any]]:
    """Per matcher and real gap: median, min and max ratio over the pairings."""
    groups: dict[tuple[str, int], list[float]] = {}
    for r in rows:
        if r.kind == "real":
            groups.setdefault((r.matcher, r.gap_years), []).append(r.ratio)
    return [
        {
            "matcher": matcher,
            "gap_years": gap,
            "median_ratio": float(np.median(values)),
            "min_ratio": float(min(values)),
            "max_ratio": float(max(values)),
            "pairings": len(values),
        }
        for (matcher, gap), values in sorted(groups.items())
    ]


def real_trend(rows: Sequence[RealismRow]) -> dict[str, tuple[float, float]]:
    """Per matcher: (log ratio at gap 0, log ratio per year) of a least-squares line through every real pairing.

    The effect of the year gap itself, as every pair of dates sees it: a particular pair of dates
    (a dry year, a camera change) moves its own gap's median, not the trend.
    """
    out = {}
    for matcher in dict.fromkeys(r.matcher for r in rows if r.kind == "real"):
        points = [
            (r.gap_years, math.log(r.ratio))
            for r in rows
            if r.kind == "real" and r.matcher == matcher and r.ratio > 0
        ]
        if len({g for g, _ in points}) < 2:
            continue
        gaps, logs = np.array(points, dtype=np.float64).T
        slope, intercept = np.polyfit(gaps, logs, 1)
        out[matcher] = (float(intercept), float(slope))
    return out


def chance_ratios(rows: Sequence[RealismRow], chance_inliers: dict[str, float]) -> dict[str, float]:
    """Per ``kind:matcher``: the chance level (mirrored frames) as a ratio to that kind's baseline."""
    out = {}
    for key, value in chance_inliers.items():
        kind, _, matcher = key.partition(":")
        baselines = [r.baseline_median_inliers for r in rows if r.kind == kind and r.matcher == matcher]
        if baselines and float(np.median(baselines)) > 0:
            out[key] = value / float(np.median(baselines))
    return out
