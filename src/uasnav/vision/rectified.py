"""Recognition of a photo through its rectification, with the matches placed at the camera.

:class:`RectifyingRecognizer` puts :mod:`uasnav.vision.rectify` in front of a recogniser (a
:class:`~uasnav.vision.recognizer.LandmarkRecognizer` or a cascade, used through their public
API as they are): a photo and its :class:`CameraView` become the level, heading-up view at the
tiles' GSD, the recogniser matches that view with its heading and GSD as priors, every verified
match is re-pointed from the view's centre to the camera's nadir point (:func:`placed_at_camera`),
and the recogniser's own decision rule (``decide``) judges those matches: ``offset_east_m`` /
``offset_north_m`` say where the *camera* is relative to the landmark, whatever its tilt, and the
answer is the candidate whose cell holds the camera (a camera tilted 20 deg at 60 m sees a view
centred 25-35 m ahead of it: a cell further on; at a map's edge that view may lie beyond every
cell while the camera is over one). When the camera stands in no candidate's cell but the view
does (a camera tilted 30 deg or more, whose view lies a cell or two ahead), the answer is the
recogniser's own about the view, with the matches still placing the camera. Either way the
evidence (verified matches, margins) is the recogniser's, unchanged. The navigator
(``uasnav.agent.vision_link``), ``uasnav locate`` and ``uasnav replay`` all recognise through it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import VisionError
from uasnav.vision.geometry import apply_affine
from uasnav.vision.records import MatchResult, Recognition
from uasnav.vision.rectify import (
    DEFAULT_MAX_OFF_NADIR_RAD,
    PinholeCamera,
    Rectification,
    plan_rectification,
    rectify,
)


@dataclass(frozen=True)
class CameraView:
    """One photo's camera: intrinsics (for the photo's pixel size), ``ned_from_camera`` (OpenCV
    camera axes, :mod:`uasnav.frames`) and the height above the ground under it, in metres.

    ``heading_known``: whether the attitude's yaw is measured (a compass, a gimbal's yaw); without
    it the view's rotation is left for the recogniser to find (features only: no dense method).
    """

    camera: PinholeCamera
    ned_from_camera: NDArray[np.float64]
    height_m: float
    heading_known: bool = True


@dataclass(frozen=True)
class RectifiedRecognition:
    """The outcome for one photo: the recognition (matches placed at the camera) or None and why,
    every candidate's match, the rectification used (None when the photo could not be
    rectified), and the seconds spent rectifying and recognising."""

    recognition: Recognition | None
    reason: str
    results: tuple[MatchResult, ...]
    plan: Rectification | None
    rectify_s: float = 0.0
    recognise_s: float = 0.0
    #: the best placement whether accepted or not (a refused Recognition with its likelihood
    #: ratio; recognisers with decision "calibrated"), for the fusion over frames
    evidence: Recognition | None = None


def placed_at_camera(
    result: MatchResult, nadir_px: tuple[float, float], tile_size_px: tuple[int, int], tile_gsd_m: float
) -> MatchResult:
    """``result`` with the camera's nadir point (a view pixel) as the located point.

    The match's ``tile_from_live`` places every view pixel in the tile; the recogniser reported
    the view's centre, which for a tilted camera lies tens of metres ahead of it.
    """
    if result.tile_from_live is None:
        return result
    in_tile = apply_affine(result.tile_from_live, np.asarray(nadir_px, dtype=np.float64))
    tile_w, tile_h = tile_size_px
    d_col = float(in_tile[0]) - (tile_w - 1) / 2.0
    d_row = float(in_tile[1]) - (tile_h - 1) / 2.0
    return dataclasses.replace(
        result,
        live_center_in_tile_px=(float(in_tile[0]), float(in_tile[1])),
        offset_east_m=d_col * tile_gsd_m,
        # Tile rows grow southwards.
        offset_north_m=-d_row * tile_gsd_m,
    )


def _stages(recognizer: Any) -> tuple[Any, ...]:
    return tuple(getattr(recognizer, "stages", (recognizer,)))


class RectifyingRecognizer:
    """A recogniser (and its global relocalisers) behind the rectification (module docstring).

    ``max_extent_m``: the largest view, (across, along the heading) in metres; by default the
    tiles' footprint, so that a nadir frame of the tile's size passes through unchanged.
    """

    def __init__(
        self,
        recognizer: Any,
        *,
        max_extent_m: tuple[float, float] | None = None,
        max_off_nadir_rad: float = DEFAULT_MAX_OFF_NADIR_RAD,
        relocalisers: Sequence[Any] | None = None,
    ) -> None:
        self.recognizer = recognizer
        first = _stages(recognizer)[0]
        reference = next(iter(first.references.values()))
        self.tile_gsd_m = float(reference.gsd_m)
        self.tile_size_px: tuple[int, int] = (int(reference.size_px[0]), int(reference.size_px[1]))
        footprint = (self.tile_size_px[0] * self.tile_gsd_m, self.tile_size_px[1] * self.tile_gsd_m)
        self.max_extent_m = max_extent_m if max_extent_m is not None else footprint
        self.max_off_nadir_rad = max_off_nadir_rad
        self._relocalisers = list(relocalisers) if relocalisers is not None else None

    @property
    def landmark_ids(self) -> tuple[str, ...]:
        return tuple(self.recognizer.landmark_ids)

    def plan(self, view: CameraView) -> Rectification:
        """Where the level view of ``view``'s photo lies (raises VisionError when it shows no ground)."""
        return plan_rectification(
            view.camera,
            view.ned_from_camera,
            view.height_m,
            gsd_m=self.tile_gsd_m,
            max_extent_m=self.max_extent_m,
            max_off_nadir_rad=self.max_off_nadir_rad,
        )

    def _rectified(
        self, image_bgr: NDArray[np.uint8], view: CameraView
    ) -> tuple[NDArray[np.uint8], Rectification]:
        plan = self.plan(view)
        return rectify(image_bgr, plan), plan

    def recognise(
        self, image_bgr: NDArray[np.uint8], candidates: Sequence[str], view: CameraView
    ) -> RectifiedRecognition:
        """The photo among ``candidates`` (landmark ids); the matches place the camera."""
        return self._run(image_bgr, view, candidates)

    def relocalise(self, image_bgr: NDArray[np.uint8], view: CameraView) -> RectifiedRecognition:
        """The photo among all landmarks (retrieval, then verification)."""
        return self._run(image_bgr, view, None)

    def _run(
        self, image_bgr: NDArray[np.uint8], view: CameraView, candidates: Sequence[str] | None
    ) -> RectifiedRecognition:
        started = time.perf_counter()
        try:
            rectified, plan = self._rectified(image_bgr, view)
        except VisionError as error:
            return RectifiedRecognition(
                None, f"not rectified: {error}", (), None, time.perf_counter() - started
            )
        rectified_s = time.perf_counter() - started
        heading = plan.heading_ned_rad if view.heading_known else None
        if min(rectified.shape[:2]) < 64:
            return RectifiedRecognition(
                None,
                f"the usable view is {plan.size_px[0]}x{plan.size_px[1]} px: too small",
                (),
                plan,
                rectified_s,
            )
        recognition, reason, results, evidence = self._decide(rectified, plan, heading, candidates)
        return RectifiedRecognition(
            recognition,
            reason,
            results,
            plan,
            rectified_s,
            time.perf_counter() - started - rectified_s,
            evidence=recognition if recognition is not None else evidence,
        )

    def _decide(
        self,
        rectified: NDArray[np.uint8],
        plan: Rectification,
        heading: float | None,
        candidates: Sequence[str] | None,
    ) -> tuple[Recognition | None, str, tuple[MatchResult, ...], Recognition | None]:
        """Each stage (of a cascade) in turn: its matches of the view, re-pointed at the camera,
        judged by its own decision rule (``decide``): the candidate whose cell holds the
        *camera* answers, as the rule means by "the vehicle's position". For a nadir view the
        camera is the view's centre and this is the recogniser's own answer. Also the strongest
        refused placement of any stage (its likelihood ratio), for the fusion over frames."""
        gsd_m = self.tile_gsd_m
        stages = _stages(self.recognizer)
        if candidates is None and self._relocalisers is None:
            from uasnav.vision.relocalise import Relocaliser

            self._relocalisers = [Relocaliser(stage) for stage in stages]
        reasons = []
        first_results: tuple[MatchResult, ...] = ()
        strongest: Recognition | None = None
        for index, stage in enumerate(stages):
            if candidates is not None:
                ids = list(dict.fromkeys(candidates))
                evaluation = stage.evaluate(rectified, ids, heading_ned_rad=heading, gsd_m=gsd_m)
            else:
                assert self._relocalisers is not None
                relocaliser = self._relocalisers[index]
                evaluation = relocaliser.relocalise(
                    rectified, heading_ned_rad=heading, gsd_m=gsd_m
                ).evaluation
            placed = tuple(
                placed_at_camera(r, plan.nadir_px, self.tile_size_px, self.tile_gsd_m)
                for r in evaluation.results
            )
            first_results = first_results or placed
            if not placed:
                reasons.append(evaluation.reason)
                continue
            recognition, reason, evidence = stage.decide_with_evidence(
                placed, heading_ned_rad=heading, gsd_m=gsd_m
            )
            if evidence is not None and (
                strongest is None or evidence.likelihood_ratio > strongest.likelihood_ratio
            ):
                strongest = evidence
            # The camera well away from the view's centre (a tilted camera): the cells that hold
            # the camera and the view differ, and each may answer. At the centre both are one.
            off_centre = _off_centre(plan) > 0.25
            if recognition is None and candidates is None and off_centre:
                # Retrieval short-lists the landmarks the view shows; a tilted camera stands in
                # another cell, behind the view: verify the landmarks around where it stands too.
                around = self._around_camera(stage, placed)
                if around:
                    nearby = stage.evaluate(rectified, around, heading_ned_rad=heading, gsd_m=gsd_m)
                    nearby_placed = tuple(
                        placed_at_camera(r, plan.nadir_px, self.tile_size_px, self.tile_gsd_m)
                        for r in nearby.results
                    )
                    recognition, _ = stage.decide(nearby_placed, heading_ned_rad=heading, gsd_m=gsd_m)
                    if recognition is not None or nearby.recognition is not None:
                        evaluation, placed = nearby, nearby_placed
            if recognition is None and off_centre and evaluation.recognition is not None:
                # The camera stands in no candidate's cell, but the view lies in one: the
                # recogniser's own answer about the view, its matches placing the camera.
                native = evaluation.recognition
                recognition = dataclasses.replace(
                    native,
                    best=placed_at_camera(native.best, plan.nadir_px, self.tile_size_px, self.tile_gsd_m),
                    results=placed,
                )
            if recognition is not None:
                return recognition, "", placed, recognition
            reasons.append(reason)
        return None, "; ".join(r for r in reasons if r) or "not recognised", first_results, strongest

    def _around_camera(self, stage: Any, placed: Sequence[MatchResult], count: int = 9) -> list[str]:
        """The ``count`` landmarks nearest to where the strongest verified match puts the camera,
        with that match's own landmark (empty without landmark centres or a verified match)."""
        verified = [r for r in placed if r.verified and math.isfinite(r.offset_east_m)]
        if not verified:
            return []
        best = max(verified, key=lambda r: r.evidence)
        centre = stage.references[best.landmark_id].center_enu_m
        if centre is None:
            return []
        east, north = centre[0] + best.offset_east_m, centre[1] + best.offset_north_m
        centres = {
            lid: ref.center_enu_m for lid, ref in stage.references.items() if ref.center_enu_m is not None
        }
        nearest = sorted(centres, key=lambda lid: math.hypot(centres[lid][0] - east, centres[lid][1] - north))
        return list(dict.fromkeys([*nearest[:count], best.landmark_id]))


def _off_centre(plan: Rectification) -> float:
    """How far the camera stands from the view's centre, as a fraction of the view's width."""
    width, height = plan.size_px
    dx = plan.nadir_px[0] - (width - 1) / 2.0
    dy = plan.nadir_px[1] - (height - 1) / 2.0
    return math.hypot(dx, dy) / max(width, 1)


def camera_position_en_m(
    recognition: Recognition, landmark_center_en_m: tuple[float, float]
) -> tuple[float, float]:
    """The camera's (east, north) in the world of a camera-placed recognition."""
    best = recognition.best
    if not (math.isfinite(best.offset_east_m) and math.isfinite(best.offset_north_m)):
        raise VisionError(f"the recognition of {best.landmark_id} gave no position")
    return landmark_center_en_m[0] + best.offset_east_m, landmark_center_en_m[1] + best.offset_north_m


__all__ = [
    "CameraView",
    "RectifiedRecognition",
    "RectifyingRecognizer",
    "camera_position_en_m",
    "placed_at_camera",
]
