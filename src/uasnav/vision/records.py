"""Typed results of matching a live frame against landmark tiles."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class MatchResult:
    """One live frame against one landmark tile.

    ``tile_from_live`` is the verified ``[2, 3]`` similarity (None when verification failed; the
    geometric fields are then NaN). The centre offset is where the *vehicle* (the live image
    centre, for a nadir camera) is relative to the landmark (the tile centre), in metres east and
    north, from the tile's ground sample distance. ``heading_ned_rad`` is the vehicle heading
    relative to the north-up tile; ``scale`` is tile pixels per live pixel (the altitude over the
    altitude at which the camera footprint equals the tile's). ``confidence`` in [0, 1] grows with
    the inlier count and ratio.
    """

    landmark_id: str
    num_matches: int
    num_inliers: int
    inlier_ratio: float
    tile_from_live: NDArray[np.float64] | None
    live_center_in_tile_px: tuple[float, float] | None
    offset_east_m: float
    offset_north_m: float
    heading_ned_rad: float
    scale: float
    confidence: float
    #: Evidence of a dense match (correlation peak ratio); NaN for feature matches, whose evidence
    #: is the inlier count.
    score: float = math.nan
    #: The chance level of this candidate: the same evidence (inliers, or peak ratio) of the frame
    #: against the candidate's tile mirrored left-right, which no similarity aligns; NaN when not
    #: measured (``RecognizerConfig.decision`` "thresholds").
    chance: float = math.nan

    @property
    def evidence(self) -> float:
        """What the decision rule ranks candidates by: the dense score, else the inlier count."""
        return self.score if math.isfinite(self.score) else float(self.num_inliers)

    @property
    def verified(self) -> bool:
        return self.tile_from_live is not None

    @property
    def offset_m(self) -> float:
        """Horizontal distance between the vehicle and the landmark (NaN when unverified)."""
        return math.hypot(self.offset_east_m, self.offset_north_m)

    @property
    def offset_ned_m(self) -> tuple[float, float]:
        """(north, east) of the vehicle from the landmark: the error a centring controller removes."""
        return (self.offset_north_m, self.offset_east_m)

    @staticmethod
    def unverified(landmark_id: str, num_matches: int, chance: float = math.nan) -> MatchResult:
        nan = float("nan")
        return MatchResult(
            landmark_id, num_matches, 0, 0.0, None, None, nan, nan, nan, nan, 0.0, chance=chance
        )


@dataclass(frozen=True)
class Recognition:
    """The landmark the vehicle is over, with the evidence.

    ``best`` is the chosen landmark's match; ``support_inliers`` the inliers of all candidates
    whose fits agree with it on where the vehicle is (neighbouring tiles overlap, so a frame
    between two landmarks verifies against both); ``rival_inliers`` the most inliers of any
    candidate that disagrees; ``margin`` = support / max(rival, 1). ``results`` holds every
    candidate's match in the order asked.
    """

    best: MatchResult
    support_inliers: int
    rival_inliers: int
    results: tuple[MatchResult, ...]
    confidence: float
    #: Whether the decision accepted it. A refused frame's best placement (decision "calibrated")
    #: is a Recognition with ``accepted`` False: evidence for the fusion over frames, never a fix.
    accepted: bool = True
    #: How much more likely the frame's evidence is with the vehicle at ``best``'s placement than by
    #: chance, the rivals' evidence counted against it (``uasnav.vision.evidence``); inf for the
    #: thresholds rule, which measures no chance level.
    likelihood_ratio: float = math.inf
    #: The placement's posterior against chance and the rivals (NaN for the thresholds rule).
    posterior: float = math.nan

    @property
    def landmark_id(self) -> str:
        return self.best.landmark_id

    @property
    def margin(self) -> float:
        return self.support_inliers / max(self.rival_inliers, 1)

    def result_for(self, landmark_id: str) -> MatchResult | None:
        for result in self.results:
            if result.landmark_id == landmark_id:
                return result
        return None


@dataclass(frozen=True)
class Timing:
    """Where the time of one decision went, in seconds."""

    extract_s: float
    match_s: float

    @property
    def total_s(self) -> float:
        return self.extract_s + self.match_s


@dataclass(frozen=True)
class Evaluation:
    """Everything one ``evaluate`` call learned: the decision (or None and why), and timing."""

    recognition: Recognition | None
    reason: str
    results: tuple[MatchResult, ...]
    timing: Timing
    #: The best placement's evidence whether accepted or not (the recognition itself when
    #: accepted; a refused Recognition with its likelihood ratio; None when nothing was placed).
    evidence: Recognition | None = None


__all__ = ["Evaluation", "MatchResult", "Recognition", "Timing"]
