"""Connects :mod:`uasnav.vision` to the navigator's :class:`~uasnav.agent.sighting.SightingRecognizer` protocol.

The navigator asks with grid landmarks; the recogniser works with landmark ids and wants the
vehicle heading (from telemetry: a compass heading is attitude, not position) to de-rotate
frames. Global relocalisation uses the vision package's retrieval index over all landmarks.
:class:`FrameFusion` gives the navigator the vision package's evidence filter.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from uasnav.world.grid import Landmark, LandmarkGrid

if TYPE_CHECKING:
    from uasnav.vision.fusion import FusedDecision
    from uasnav.vision.records import Recognition


class VisionRecognizer:
    """``recognise``/``relocalise`` over a :class:`uasnav.vision.recognizer.LandmarkRecognizer`
    (or a :class:`~uasnav.vision.recognizer.CascadeRecognizer`): a
    :class:`~uasnav.agent.sighting.SightingRecognizer` whose sightings are vision ``Recognition``s."""

    def __init__(
        self,
        recognizer: Any,
        *,
        heading_ned_rad: Callable[[], float] | None = None,
        altitude_m: Callable[[], float] | None = None,
        camera_hfov_rad: float | None = None,
        relocaliser: Any = None,
    ) -> None:
        self.recognizer = recognizer
        self._heading = heading_ned_rad
        self._altitude = altitude_m
        self._hfov_rad = camera_hfov_rad
        self._relocaliser = relocaliser

    def _gsd_m(self, image_bgr: np.ndarray) -> float | None:
        """Metres per pixel of a nadir frame: altitude (height above the take-off point, i.e. above
        flat ground) x the calibrated camera's pixel angle; None without both."""
        if self._altitude is None or self._hfov_rad is None:
            return None
        altitude = self._altitude()
        if not (math.isfinite(altitude) and altitude > 1.0):
            return None
        width_px = image_bgr.shape[1]
        return 2.0 * altitude * math.tan(self._hfov_rad / 2.0) / width_px

    def _heading_rad(self) -> float | None:
        if self._heading is None:
            return None
        value = self._heading()
        return value if math.isfinite(value) else None

    def recognise(self, image_bgr: np.ndarray, candidates: Sequence[Landmark]) -> Recognition | None:
        ids = list(dict.fromkeys(lm.id for lm in candidates))
        return self.recognizer.recognise(
            image_bgr, ids, heading_ned_rad=self._heading_rad(), gsd_m=self._gsd_m(image_bgr)
        )

    def recognise_evidence(self, image_bgr: np.ndarray, candidates: Sequence[Landmark]) -> Recognition | None:
        """The accepted recognition, or a refused frame's best placement (``accepted`` False, with its
        likelihood ratio; recognisers with decision "calibrated"), or None."""
        ids = list(dict.fromkeys(lm.id for lm in candidates))
        evaluation = self.recognizer.evaluate(
            image_bgr, ids, heading_ned_rad=self._heading_rad(), gsd_m=self._gsd_m(image_bgr)
        )
        if evaluation.recognition is not None:
            return evaluation.recognition
        evidence = evaluation.evidence
        return evidence if evidence is not None and math.isfinite(evidence.likelihood_ratio) else None

    def relocalise(self, image_bgr: np.ndarray) -> Recognition | None:
        if self._relocaliser is None:
            from uasnav.vision.relocalise import Relocaliser

            # A cascade relocalises stage by stage too: the first stage that recognises wins.
            stages = getattr(self.recognizer, "stages", (self.recognizer,))
            self._relocaliser = [Relocaliser(stage) for stage in stages]
        heading = self._heading_rad()
        gsd_m = self._gsd_m(image_bgr)
        for relocaliser in self._relocaliser:
            recognition = relocaliser.relocalise(image_bgr, heading_ned_rad=heading, gsd_m=gsd_m).recognition
            if recognition is not None:
                return recognition
        return None


class FrameFusion:
    """The navigator's :class:`~uasnav.agent.sighting.EvidenceFusion` over
    :class:`uasnav.vision.fusion.LandmarkFilter` (a Bayes filter over the grid's area)."""

    def __init__(self, grid: LandmarkGrid, config: Any = None) -> None:
        from uasnav.vision.fusion import LandmarkFilter

        self.filter = LandmarkFilter(grid, config)
        self.grid = grid

    @property
    def config(self) -> Any:
        return self.filter.config

    def reset(self) -> None:
        self.filter.reset()

    def covers(self, position_en_m: tuple[float, float]) -> bool:
        """Inside the grid's outer cell edges (the filter's raster)."""
        width_m, height_m = self.grid.extent_m
        return (
            abs(position_en_m[0] - self.grid.center_east_m) < width_m / 2.0
            and abs(position_en_m[1] - self.grid.center_north_m) < height_m / 2.0
        )

    def step(
        self,
        dt_s: float,
        velocity_en_m_s: tuple[float, float],
        position_en_m: tuple[float, float] | None,
        landmark_id: str = "",
        *,
        likelihood_ratio: float = math.inf,
    ) -> FusedDecision:
        from uasnav.vision.fusion import Evidence

        evidence = (
            Evidence(position_en_m, landmark_id, likelihood_ratio)
            if position_en_m is not None
            else Evidence.none()
        )
        return self.filter.step(dt_s, velocity_en_m_s, evidence=evidence)


def build_recognizer(
    world: Any,
    preset: str,
    *,
    heading_ned_rad: Callable[[], float] | None = None,
    altitude_m: Callable[[], float] | None = None,
    camera_hfov_rad: float | None = None,
) -> VisionRecognizer:
    """A recognizer for ``world`` with the named vision preset (``sift``, ``orb``, ``xfeat`` ...).

    ``a>b`` (e.g. ``sift>xfeat``) is a cascade: ``b`` only sees the frames ``a`` did not recognise.
    With ``altitude_m`` and the camera's horizontal field of view, every frame's ground sample
    distance is known and fits of the wrong scale are refused.
    """
    from uasnav.vision.recognizer import CascadeRecognizer, LandmarkRecognizer, preset_chain

    stages = [LandmarkRecognizer.from_world(world, config) for config in preset_chain(preset)]
    recognizer = stages[0] if len(stages) == 1 else CascadeRecognizer(stages)
    return VisionRecognizer(
        recognizer, heading_ned_rad=heading_ned_rad, altitude_m=altitude_m, camera_hfov_rad=camera_hfov_rad
    )


__all__ = ["FrameFusion", "VisionRecognizer", "build_recognizer"]
