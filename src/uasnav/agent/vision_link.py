"""Connects :mod:`uasnav.vision` to the navigator's :class:`~uasnav.agent.sighting.SightingRecognizer` protocol.

The navigator asks with grid landmarks; the recogniser works with landmark ids and wants the
vehicle heading (from telemetry: a compass heading is attitude, not position) to de-rotate
frames. Global relocalisation uses the vision package's retrieval index over all landmarks.
:class:`FrameFusion` gives the navigator the vision package's evidence filter.

With the camera's field of view known, :class:`VisionRecognizer` **rectifies** every frame by
the attitude and altitude of the frame's moment (``recognise_at``/``relocalise_at``, through
:class:`uasnav.vision.rectified.RectifyingRecognizer`): the camera's mount pitch and roll, and
the body's attitude for a body-fixed mount, are taken out before recognition, and the sighting
places the camera (the vehicle) itself, so the navigator applies no tilt correction to it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from uasnav.link.vehicle import Telemetry
from uasnav.world.grid import Landmark, LandmarkGrid

if TYPE_CHECKING:
    from uasnav.vision.fusion import FusedDecision
    from uasnav.vision.records import Recognition
    from uasnav.vision.rectified import CameraView, RectifyingRecognizer

#: the default downward camera's mount pitch (gimbal convention: -90 deg looks straight down)
NADIR_PITCH_RAD = -math.pi / 2
CameraMount = Literal["body", "gimbal"]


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
        camera_pitch_rad: float = NADIR_PITCH_RAD,
        camera_mount: CameraMount = "body",
        rectify: bool = True,
    ) -> None:
        self.recognizer = recognizer
        self._heading = heading_ned_rad
        self._altitude = altitude_m
        self._hfov_rad = camera_hfov_rad
        self._relocaliser = relocaliser
        self.camera_pitch_rad = camera_pitch_rad
        self.camera_mount = camera_mount
        self._rectify = rectify and camera_hfov_rad is not None
        self._rectifier: RectifyingRecognizer | None = None

    @property
    def rectifies(self) -> bool:
        """Whether frames are rectified by attitude (``recognise_at``): the camera's field of view is known."""
        return self._rectify

    def _rectifying(self) -> RectifyingRecognizer:
        if self._rectifier is None:
            from uasnav.vision.rectified import RectifyingRecognizer

            self._rectifier = RectifyingRecognizer(self.recognizer)
        return self._rectifier

    def camera_view(self, image_bgr: np.ndarray, attitude: Telemetry) -> CameraView | None:
        """The frame's camera: intrinsics from the field of view, ``ned_from_camera`` from the
        attitude and the mount, the altitude as height above the (flat) ground; None without a
        field of view or an altitude. Unknown roll or pitch count as level; an unknown yaw as
        unknown heading."""
        if self._hfov_rad is None or not (math.isfinite(attitude.altitude_m) and attitude.altitude_m > 1.0):
            return None
        from uasnav.frames import (
            ned_from_body_camera,
            ned_from_level_frd,
            quat_wxyz_from_euler_rpy,
            rotation_from_gimbal_angles,
            rotation_matrix_from_quat_wxyz,
        )
        from uasnav.vision.rectified import CameraView
        from uasnav.vision.rectify import PinholeCamera

        yaw = attitude.yaw_ned_rad
        heading_known = math.isfinite(yaw)
        yaw = yaw if heading_known else 0.0
        if self.camera_mount == "gimbal":
            ned_from_frd = ned_from_level_frd(yaw)
        else:
            roll = attitude.roll_rad if math.isfinite(attitude.roll_rad) else 0.0
            pitch = attitude.pitch_rad if math.isfinite(attitude.pitch_rad) else 0.0
            ned_from_frd = rotation_matrix_from_quat_wxyz(quat_wxyz_from_euler_rpy(roll, pitch, yaw))
        mount = rotation_from_gimbal_angles(0.0, self.camera_pitch_rad, 0.0)
        height, width = image_bgr.shape[:2]
        return CameraView(
            PinholeCamera.from_hfov(width, height, self._hfov_rad),
            ned_from_body_camera(ned_from_frd, mount),
            float(attitude.altitude_m),
            heading_known=heading_known,
        )

    def recognise_at(
        self, image_bgr: np.ndarray, candidates: Sequence[Landmark], attitude: Telemetry
    ) -> Recognition | None:
        """The frame rectified by ``attitude`` (the frame's moment), among ``candidates``; the
        sighting places the camera. Without a view (no altitude yet) as :meth:`recognise`."""
        view = self.camera_view(image_bgr, attitude) if self._rectify else None
        if view is None:
            return self.recognise(image_bgr, candidates)
        ids = list(dict.fromkeys(lm.id for lm in candidates))
        return self._rectifying().recognise(image_bgr, ids, view).recognition

    def relocalise_at(self, image_bgr: np.ndarray, attitude: Telemetry) -> Recognition | None:
        """Global relocalisation of the frame rectified by ``attitude``."""
        view = self.camera_view(image_bgr, attitude) if self._rectify else None
        if view is None:
            return self.relocalise(image_bgr)
        return self._rectifying().relocalise(image_bgr, view).recognition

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

    def recognise_evidence(
        self, image_bgr: np.ndarray, candidates: Sequence[Landmark], attitude: Telemetry | None = None
    ) -> Recognition | None:
        """The accepted recognition, or a refused frame's best placement (``accepted`` False, with its
        likelihood ratio; recognisers with decision "calibrated"), or None. With ``attitude`` the
        frame is rectified by it first (as :meth:`recognise_at`)."""
        ids = list(dict.fromkeys(lm.id for lm in candidates))
        view = self.camera_view(image_bgr, attitude) if attitude is not None and self._rectify else None
        if view is not None:
            outcome = self._rectifying().recognise(image_bgr, ids, view)
            evidence = outcome.evidence
            if outcome.recognition is not None:
                return outcome.recognition
            return evidence if evidence is not None and math.isfinite(evidence.likelihood_ratio) else None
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
    camera_pitch_rad: float = NADIR_PITCH_RAD,
    camera_mount: CameraMount = "body",
    rectify: bool = True,
) -> VisionRecognizer:
    """A recognizer for ``world`` with the named vision preset (``sift``, ``orb``, ``xfeat`` ...).

    ``a>b`` (e.g. ``sift>xfeat``) is a cascade: ``b`` only sees the frames ``a`` did not recognise.
    With ``altitude_m`` and the camera's horizontal field of view, every frame's ground sample
    distance is known and fits of the wrong scale are refused; with the field of view, frames
    are rectified by attitude (``rectify``) for a camera at ``camera_pitch_rad`` on its mount.
    """
    from uasnav.vision.recognizer import CascadeRecognizer, LandmarkRecognizer, preset_chain

    stages = [LandmarkRecognizer.from_world(world, config) for config in preset_chain(preset)]
    recognizer = stages[0] if len(stages) == 1 else CascadeRecognizer(stages)
    return VisionRecognizer(
        recognizer,
        heading_ned_rad=heading_ned_rad,
        altitude_m=altitude_m,
        camera_hfov_rad=camera_hfov_rad,
        camera_pitch_rad=camera_pitch_rad,
        camera_mount=camera_mount,
        rectify=rectify,
    )


__all__ = ["NADIR_PITCH_RAD", "CameraMount", "FrameFusion", "VisionRecognizer", "build_recognizer"]
