"""What the navigator needs from recognition and from the policy, declared as typed protocols.

A **sighting** is one decision about one frame: which landmark the vehicle is over, where it is
relative to that landmark's centre (metres east and north), how sure the decision is, and the
evidence per candidate. :class:`uasnav.vision.records.Recognition` fits it as it is; so does a
fused decision over several frames or recognisers.

An **evidence fusion** (:class:`EvidenceFusion`) is the filter the navigator steps with every
frame: it links the frames by the vehicle's velocity and tells the navigator whether a frame's
sighting agrees with the evidence of the frames before it (an outlier does not).

A **sighting recognizer** answers for a frame against candidate landmarks (``recognise``) or
against all of them (``relocalise``); :class:`~uasnav.agent.vision_link.VisionRecognizer`
adapts :mod:`uasnav.vision`. Its name is not the vision package's ``LandmarkRecognizer``: that
class matches landmark ids, this protocol takes grid landmarks and telemetry-aware context.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from uasnav.link.vehicle import Telemetry
from uasnav.world.grid import Direction, Landmark


class CandidateMatch(Protocol):
    """One candidate landmark's evidence (``uasnav.vision.records.MatchResult`` fits).

    ``offset_east_m`` / ``offset_north_m``: where the vehicle (the image centre of a nadir camera)
    is relative to the landmark's centre, in metres; NaN when the match gave no position.
    ``confidence`` in [0, 1]: the score the decision ranked candidates by.
    """

    @property
    def landmark_id(self) -> str: ...

    @property
    def offset_east_m(self) -> float: ...

    @property
    def offset_north_m(self) -> float: ...

    @property
    def confidence(self) -> float: ...


class Sighting(Protocol):
    """A decision about one frame (``uasnav.vision.records.Recognition`` fits).

    ``best`` is the chosen landmark's match (the navigator's fix comes from its offsets);
    ``results`` every candidate's match in the order asked; ``confidence`` the decision's.
    """

    @property
    def landmark_id(self) -> str: ...

    @property
    def best(self) -> CandidateMatch: ...

    @property
    def results(self) -> Sequence[CandidateMatch]: ...

    @property
    def confidence(self) -> float: ...


class SightingRecognizer(Protocol):
    """Recognition against candidate landmarks, and global relocalisation over all of them.

    ``image_bgr`` is ``uint8 [H, W, 3]``. None means the frame was not recognised: the navigator
    then never commands motion from it.
    """

    def recognise(self, image_bgr: np.ndarray, candidates: Sequence[Landmark]) -> Sighting | None: ...

    def relocalise(self, image_bgr: np.ndarray) -> Sighting | None: ...


@runtime_checkable
class RectifyingSightingRecognizer(Protocol):
    """A recognizer that rectifies each frame by the attitude of the frame's moment
    (:class:`~uasnav.agent.vision_link.VisionRecognizer` with a known camera).

    When ``rectifies`` is true, the navigator calls ``recognise_at``/``relocalise_at`` with the
    frame's telemetry, and the sightings' offsets place the camera itself (not the image
    centre): no tilt correction applies to them.
    """

    @property
    def rectifies(self) -> bool: ...

    def recognise_at(
        self, image_bgr: np.ndarray, candidates: Sequence[Landmark], attitude: Telemetry
    ) -> Sighting | None: ...

    def relocalise_at(self, image_bgr: np.ndarray, attitude: Telemetry) -> Sighting | None: ...


class EvidenceSighting(Sighting, Protocol):
    """A sighting that says whether its frame was accepted alone, and how strong its placement is."""

    @property
    def accepted(self) -> bool: ...

    @property
    def likelihood_ratio(self) -> float: ...


@runtime_checkable
class EvidenceRecognizer(SightingRecognizer, Protocol):
    """A recogniser that also tells what a refused frame saw (``VisionRecognizer`` fits).

    ``recognise_evidence`` returns the accepted sighting, or for a refused frame its best
    placement with ``accepted`` False and its ``likelihood_ratio`` (how much more likely the frame
    is with the vehicle there than by chance), or None. The navigator weighs such a placement into
    its fused belief, and acts on it only when the belief, built with the motion from the frames
    before, is accepted and agrees with it. With ``attitude`` (a rectifying recogniser, see
    :class:`RectifyingSightingRecognizer`) the frame is rectified by it first and the placement is
    the camera's.
    """

    def recognise_evidence(
        self,
        image_bgr: np.ndarray,
        candidates: Sequence[Landmark],
        attitude: Telemetry | None = None,
    ) -> EvidenceSighting | None: ...


class FusedPosition(Protocol):
    """The evidence filter's decision after a frame (``uasnav.vision.fusion.FusedDecision`` fits).

    ``position_en_m`` is where the belief places the vehicle (ENU metres) and ``landmark_id`` the
    landmark whose cell holds it; ``accepted`` whether the belief is concentrated enough there;
    ``evidence_agrees`` whether the frame's own position lies where the belief is (None: the frame
    gave none).
    """

    @property
    def landmark_id(self) -> str: ...

    @property
    def probability(self) -> float: ...

    @property
    def accepted(self) -> bool: ...

    @property
    def position_en_m(self) -> tuple[float, float]: ...

    @property
    def evidence_agrees(self) -> bool | None: ...


class EvidenceFusion(Protocol):
    """Landmark evidence fused over consecutive frames (:class:`~uasnav.agent.vision_link.FrameFusion`).

    ``step`` per processed frame: ``dt_s`` since the previous one, the velocity over it (east,
    north m/s: commanded or estimated) and the position the frame's sighting implies (None: not
    recognised). ``covers`` tells whether a position lies where the filter can judge it.
    ``likelihood_ratio``: inf for an accepted sighting; finite for a refused frame's placement,
    which then weighs that much (:class:`EvidenceRecognizer`).
    """

    def reset(self) -> None: ...

    def covers(self, position_en_m: tuple[float, float]) -> bool: ...

    def step(
        self,
        dt_s: float,
        velocity_en_m_s: tuple[float, float],
        position_en_m: tuple[float, float] | None,
        landmark_id: str = "",
        *,
        likelihood_ratio: float = math.inf,
    ) -> FusedPosition: ...


class DirectionPolicy(Protocol):
    """The next move on the landmark grid (``uasnav.agent.policy.Policy`` fits)."""

    def act(self, landmark_index: int, goal_index: int) -> Direction: ...


__all__ = [
    "CandidateMatch",
    "DirectionPolicy",
    "EvidenceFusion",
    "EvidenceRecognizer",
    "EvidenceSighting",
    "FusedPosition",
    "RectifyingSightingRecognizer",
    "Sighting",
    "SightingRecognizer",
]
