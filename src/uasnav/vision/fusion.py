"""Landmark evidence fused over frames: a Bayes filter over the vehicle's position on the grid.

One frame's recognition can be missing (refused) or, rarely, wrong; a landmark decision that
rests on several frames is both more available and more reliable. Between frames the vehicle
moves by its velocity (commanded, or estimated by the navigator) times the frame interval, so
the frames can be linked by a motion model and fused by a histogram (point-mass) Bayes filter:

* **state** — the vehicle's horizontal position, as a probability raster over the landmark
  grid's area with ``subdivisions`` raster cells per grid spacing (the landmark cells are
  blocks of it);
* **predict** — shift the raster by ``velocity x dt`` and blur it by the motion noise (a
  fraction of the displacement for the velocity error, plus a floor per frame), and mix in a
  small uniform part (``jump_probability``: the belief may be wrong altogether, e.g. after a
  wrong first recognition; without it, many agreeing frames drive every other place to exactly
  zero and no evidence could move the belief there again);
* **update** — a recognition places the vehicle at the landmark's centre plus the measured
  offset; its likelihood is a Gaussian around that position (``position_sigma_fraction`` of
  the spacing) mixed with a uniform part (``1 - hit_probability``): a wrong recognition then
  costs the other frames' evidence one factor, instead of overruling it. An accepted
  recognition of the calibrated decision says how likely it is right (its posterior): that is
  its hit probability, capped at ``max_hit_probability``; the thresholds rule's, which measures
  none, is ``hit_probability``;
* **decide** — the most probable position (the belief's mean near its mode, or the latest
  recognition's position where the belief agrees with it: the raster is coarser than a
  recognition) and the landmark whose cell holds it; accepted when ``accept_probability`` of the
  belief lies within ``accept_radius_fraction`` of the spacing around it.

Every length is a fraction of the grid spacing (principle 17), so the filter means the same on
a 40 m grid and on a 533 m grid of real 5 m/px imagery. The functions are pure (belief in,
belief out); :class:`LandmarkFilter` holds one belief for a caller such as the navigator.

What the navigator feeds it, per processed frame: the time since the previous frame and the
velocity over that interval (east, north in m/s: the commanded velocity, or the estimator's),
and the frame's :class:`~uasnav.vision.records.Recognition` (or None when it was refused). It
returns a :class:`FusedDecision`: the landmark the vehicle is over, the probability of the
position estimate, whether it is accepted, and the position (ENU metres) itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pydantic import Field
from scipy import ndimage

from uasnav.config import FrozenModel
from uasnav.errors import VisionError
from uasnav.world.grid import LandmarkGrid


class FusionConfig(FrozenModel):
    """The filter's noise model and decision threshold; lengths as fractions of the grid spacing."""

    subdivisions: int = Field(default=16, ge=1, le=64, description="raster cells per grid spacing")
    position_sigma_fraction: float = Field(
        default=0.02, gt=0.0, le=1.0, description="std of a recognised position, x the spacing"
    )
    hit_probability: float = Field(
        default=0.9,
        gt=0.0,
        lt=1.0,
        description="probability that an accepted recognition is right, where it carries no posterior "
        "of its own (the thresholds rule)",
    )
    max_hit_probability: float = Field(
        default=0.98,
        gt=0.0,
        lt=1.0,
        description="the most an accepted recognition's posterior counts for: the calibrated decision "
        "accepts at a posterior >= 0.95 and was measured right in 99-100 % of its accepts at 640 px, "
        "about 92 % at 256 px; a wrong frame at the cap is still outvoted by a belief that is sure",
    )
    motion_sigma_fraction: float = Field(
        default=0.02, ge=0.0, le=1.0, description="motion noise per frame, x the spacing"
    )
    velocity_error_fraction: float = Field(
        default=0.2, ge=0.0, le=2.0, description="error of the velocity, x the displacement"
    )
    jump_probability: float = Field(
        default=1e-3,
        ge=0.0,
        lt=1.0,
        description="per predicted frame, that the belief is wrong altogether (a uniform floor): without "
        "it a sharp belief that is wrong could never be overturned by evidence elsewhere; with 1e-3, "
        "two or three consistent frames overturn it while one wrong frame is still outvoted",
    )
    accept_probability: float = Field(
        default=0.9,
        gt=0.0,
        le=1.0,
        description="probability within accept_radius_fraction of the estimate at which it is accepted",
    )
    accept_radius_fraction: float = Field(
        default=0.1, gt=0.0, le=1.0, description="how close the estimate must be, x the spacing"
    )
    max_weak_likelihood_ratio: float = Field(
        default=1e4,
        gt=1.0,
        description="a refused frame's placement weighs at most this much (accepted recognitions weigh "
        "by hit_probability): several weak frames must agree before the belief is accepted",
    )


@dataclass(frozen=True)
class Belief:
    """``probabilities`` float64 ``[rows * k, cols * k]`` (row 0 north, col 0 west), summing to 1."""

    probabilities: NDArray[np.float64]
    subdivisions: int

    def cell_probabilities(self) -> NDArray[np.float64]:
        """``[rows, cols]``: the probability that the vehicle is in each landmark's cell."""
        k = self.subdivisions
        rows, cols = self.probabilities.shape[0] // k, self.probabilities.shape[1] // k
        return self.probabilities.reshape(rows, k, cols, k).sum(axis=(1, 3))


@dataclass(frozen=True)
class Evidence:
    """One frame's evidence: the vehicle position a recognition implies (ENU metres), or none.

    ``likelihood_ratio``: inf for an accepted recognition (right with ``hit_probability``); finite
    for a placement the frame's own decision refused, weighed by how much more likely the frame is
    with the vehicle there than by chance (:mod:`uasnav.vision.evidence`): the likelihood is then
    ``1 + (LR - 1) x`` a Gaussian bump of peak 1 around the position, so a frame at chance level
    (LR 1) changes nothing and several weak frames that agree, linked by the motion, add up.
    """

    position_en_m: tuple[float, float] | None
    landmark_id: str = ""
    likelihood_ratio: float = math.inf
    #: an accepted recognition's probability of being right (its posterior); NaN: the config's
    hit_probability: float = math.nan

    @staticmethod
    def none() -> Evidence:
        return Evidence(None)


@dataclass(frozen=True)
class FusedDecision:
    """The fused landmark and position estimate; ``probability`` of the belief lies near it.

    ``evidence_agrees``: whether the latest frame's evidence lies where the belief is (within
    ``accept_radius_fraction``; the position is then that frame's own); None without evidence.
    A frame whose evidence does not agree is an outlier the belief outvoted.
    """

    landmark_id: str
    probability: float
    accepted: bool
    position_en_m: tuple[float, float]
    frames: int
    evidence_agrees: bool | None = None


def evidence_from_recognition(recognition: object, grid: LandmarkGrid) -> Evidence:
    """The position a :class:`~uasnav.vision.records.Recognition` implies, or no evidence for None.

    A refused Recognition (``accepted`` False) is weighed by its likelihood ratio; an accepted one
    is right with its posterior (NaN for the thresholds rule: the config's ``hit_probability``).
    """
    if recognition is None:
        return Evidence.none()
    best = recognition.best  # type: ignore[attr-defined]
    lm = grid.landmark(best.landmark_id)
    accepted = bool(getattr(recognition, "accepted", True))
    return Evidence(
        (lm.center_east_m + float(best.offset_east_m), lm.center_north_m + float(best.offset_north_m)),
        best.landmark_id,
        math.inf if accepted else float(recognition.likelihood_ratio),  # type: ignore[attr-defined]
        float(getattr(recognition, "posterior", math.nan)) if accepted else math.nan,
    )


def _raster_origin(grid: LandmarkGrid) -> tuple[float, float]:
    """ENU of the raster's north-west corner (the grid's outer cell edges)."""
    width, height = grid.extent_m
    return (grid.center_east_m - width / 2.0, grid.center_north_m + height / 2.0)


def _raster_step_m(grid: LandmarkGrid, k: int) -> tuple[float, float]:
    return (grid.spacing_east_m / k, grid.spacing_north_m / k)


def uniform_belief(grid: LandmarkGrid, config: FusionConfig) -> Belief:
    """Nothing known: every position on the grid equally likely."""
    k = config.subdivisions
    shape = (grid.rows * k, grid.cols * k)
    return Belief(np.full(shape, 1.0 / (shape[0] * shape[1])), k)


def _gaussian_raster(
    grid: LandmarkGrid, k: int, position_en_m: tuple[float, float], sigma_fraction: float
) -> NDArray[np.float64]:
    """Separable Gaussian mass per raster cell around a position (sigma in spacings per axis)."""
    east0, north0 = _raster_origin(grid)
    step_e, step_n = _raster_step_m(grid, k)
    sigma_e, sigma_n = sigma_fraction * grid.spacing_east_m, sigma_fraction * grid.spacing_north_m

    def mass(edges_m: NDArray[np.float64], centre_m: float, sigma_m: float) -> NDArray[np.float64]:
        cdf = 0.5 * (1.0 + _erf((edges_m - centre_m) / (math.sqrt(2.0) * sigma_m)))
        return np.abs(np.diff(cdf))

    east_edges = east0 + step_e * np.arange(grid.cols * k + 1, dtype=np.float64)
    north_edges = north0 - step_n * np.arange(grid.rows * k + 1, dtype=np.float64)
    return np.outer(mass(north_edges, position_en_m[1], sigma_n), mass(east_edges, position_en_m[0], sigma_e))


def _erf(x: NDArray[np.float64]) -> NDArray[np.float64]:
    from scipy.special import erf

    return np.asarray(erf(x), np.float64)


def _normalised(probabilities: NDArray[np.float64], k: int) -> Belief:
    total = float(probabilities.sum())
    if not (math.isfinite(total) and total > 0.0):
        raise VisionError("the fused belief lost all its probability; reset the filter")
    return Belief(probabilities / total, k)


def predict(
    belief: Belief,
    grid: LandmarkGrid,
    displacement_en_m: tuple[float, float],
    config: FusionConfig,
) -> Belief:
    """The belief after the vehicle moved by ``displacement_en_m`` (velocity x dt, east/north)."""
    k = belief.subdivisions
    step_e, step_n = _raster_step_m(grid, k)
    shift_rc = (-displacement_en_m[1] / step_n, displacement_en_m[0] / step_e)  # rows grow south
    moved = ndimage.shift(belief.probabilities, shift_rc, order=1, mode="constant", cval=0.0)
    # Motion noise: a floor per frame plus the velocity error over this displacement, per axis.
    sigma_rc = tuple(
        math.hypot(config.motion_sigma_fraction * k, config.velocity_error_fraction * abs(s))
        for s in shift_rc
    )
    blurred = ndimage.gaussian_filter(moved, sigma_rc, mode="constant", cval=0.0, truncate=3.0)
    total = float(blurred.sum())
    if total <= 1e-12:
        # Every position moved off the grid: the vehicle left it; start again from nothing.
        return uniform_belief(grid, config)
    jump = config.jump_probability
    return _normalised((1.0 - jump) * blurred / total + jump / blurred.size, k)


def update(belief: Belief, grid: LandmarkGrid, evidence: Evidence, config: FusionConfig) -> Belief:
    """The belief after one frame's evidence (no evidence leaves it as it is)."""
    if evidence.position_en_m is None:
        return belief
    k = belief.subdivisions
    hit = _gaussian_raster(grid, k, evidence.position_en_m, config.position_sigma_fraction)
    if math.isfinite(evidence.likelihood_ratio):
        peak = float(hit.max())
        if evidence.likelihood_ratio <= 1.0 or peak <= 0.0:
            return belief
        ratio = min(evidence.likelihood_ratio, config.max_weak_likelihood_ratio)
        return _normalised(belief.probabilities * (1.0 + (ratio - 1.0) * hit / peak), k)
    cells = belief.probabilities.size
    right = evidence.hit_probability  # NaN (no posterior) fails the test: the config's
    right = min(right, config.max_hit_probability) if 0.0 < right <= 1.0 else config.hit_probability
    likelihood = right * hit + (1.0 - right) / cells
    return _normalised(belief.probabilities * likelihood, k)


def decide(
    belief: Belief,
    grid: LandmarkGrid,
    config: FusionConfig,
    frames: int = 0,
    latest: Evidence | None = None,
) -> FusedDecision:
    """Where the vehicle most probably is, how sure, and the landmark whose cell holds that place.

    The estimate is the belief's mean in a window of ``accept_radius_fraction`` around its mode;
    it is accepted when that window holds ``accept_probability``. The landmark follows from the
    position (the nearest one), so a vehicle on a cell edge is not refused for being split
    between two cells: the position, which is what the navigator steers by, is still known.
    """
    k = belief.subdivisions
    p = belief.probabilities
    row, col = np.unravel_index(int(np.argmax(p)), p.shape)
    radius = max(1, round(config.accept_radius_fraction * k))
    r0, r1 = max(0, int(row) - radius), min(p.shape[0], int(row) + radius + 1)
    c0, c1 = max(0, int(col) - radius), min(p.shape[1], int(col) + radius + 1)
    window = p[r0:r1, c0:c1]
    probability = float(window.sum())
    east0, north0 = _raster_origin(grid)
    step_e, step_n = _raster_step_m(grid, k)
    mass = max(probability, 1e-300)
    east = east0 + step_e * (c0 + float((window.sum(axis=0) * np.arange(c1 - c0)).sum()) / mass + 0.5)
    north = north0 - step_n * (r0 + float((window.sum(axis=1) * np.arange(r1 - r0)).sum()) / mass + 0.5)
    agrees: bool | None = None
    if latest is not None and latest.position_en_m is not None:
        # The raster is coarse (1/subdivisions of a spacing); the latest recognition, when the belief
        # agrees with it, is the finer position (a vehicle near a cell edge keeps its side).
        d_east, d_north = latest.position_en_m[0] - east, latest.position_en_m[1] - north
        agrees = (
            abs(d_east) <= config.accept_radius_fraction * grid.spacing_east_m
            and abs(d_north) <= config.accept_radius_fraction * grid.spacing_north_m
        )
        if agrees:
            east, north = latest.position_en_m
    return FusedDecision(
        landmark_id=grid.nearest(east, north).id,
        probability=probability,
        accepted=probability >= config.accept_probability,
        position_en_m=(east, north),
        frames=frames,
        evidence_agrees=agrees,
    )


class LandmarkFilter:
    """One fused belief, stepped frame by frame (the navigator's and the benchmark's handle).

    ``step(dt_s, velocity_en_m_s, recognition)``: predict by the velocity over ``dt_s`` (none
    on the first frame), update with the recognition (None: refused), and decide.
    """

    def __init__(self, grid: LandmarkGrid, config: FusionConfig | None = None) -> None:
        self.grid = grid
        self.config = config if config is not None else FusionConfig()
        self.reset()

    def reset(self, belief: Belief | None = None) -> None:
        """Forget everything (or start from ``belief``), e.g. after a relocalisation or a long gap."""
        self.belief = belief if belief is not None else uniform_belief(self.grid, self.config)
        self.frames = 0

    def step(
        self,
        dt_s: float,
        velocity_en_m_s: tuple[float, float],
        recognition: object = None,
        *,
        evidence: Evidence | None = None,
    ) -> FusedDecision:
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise VisionError(f"dt_s must be a finite, non-negative number of seconds, got {dt_s!r}")
        if not all(math.isfinite(v) for v in velocity_en_m_s):
            raise VisionError(f"velocity_en_m_s must be finite (east, north) m/s, got {velocity_en_m_s!r}")
        if self.frames > 0 and dt_s > 0.0:
            displacement = (velocity_en_m_s[0] * dt_s, velocity_en_m_s[1] * dt_s)
            self.belief = predict(self.belief, self.grid, displacement, self.config)
        if evidence is None:
            evidence = evidence_from_recognition(recognition, self.grid)
        self.belief = update(self.belief, self.grid, evidence, self.config)
        self.frames += 1
        return decide(self.belief, self.grid, self.config, self.frames, evidence)


__all__ = [
    "Belief",
    "Evidence",
    "FusedDecision",
    "FusionConfig",
    "LandmarkFilter",
    "decide",
    "evidence_from_recognition",
    "predict",
    "uniform_belief",
    "update",
]
