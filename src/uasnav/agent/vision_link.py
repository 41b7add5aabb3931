"""Connects :mod:`uasnav.vision` to the navigator's :class:`LandmarkRecogniser` protocol.

The navigator asks with grid landmarks; the recogniser works with landmark ids and wants the
vehicle heading (from telemetry: a compass heading is attitude, not position) to de-rotate
frames. Global relocalisation uses the vision package's retrieval index over all landmarks.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from uasnav.world.grid import Landmark


class VisionRecogniser:
    """``recognise``/``relocalise`` over a :class:`uasnav.vision.recognizer.LandmarkRecognizer`."""

    def __init__(
        self, recognizer: Any, *, heading_ned_rad: Callable[[], float] | None = None, relocaliser: Any = None
    ) -> None:
        self.recognizer = recognizer
        self._heading = heading_ned_rad
        self._relocaliser = relocaliser

    def _heading_rad(self) -> float | None:
        if self._heading is None:
            return None
        value = self._heading()
        return value if math.isfinite(value) else None

    def recognise(self, image_bgr: np.ndarray, candidates: Sequence[Landmark]) -> Any:
        ids = list(dict.fromkeys(lm.id for lm in candidates))
        return self.recognizer.recognise(image_bgr, ids, heading_ned_rad=self._heading_rad())

    def relocalise(self, image_bgr: np.ndarray) -> Any:
        if self._relocaliser is None:
            from uasnav.vision.relocalise import Relocaliser

            self._relocaliser = Relocaliser(self.recognizer)
        return self._relocaliser.relocalise(image_bgr, heading_ned_rad=self._heading_rad()).recognition


def build_recogniser(
    world: Any, backend: str, *, heading_ned_rad: Callable[[], float] | None = None
) -> VisionRecogniser:
    """A recogniser for ``world`` with the named vision preset (``sift``, ``orb``, ``xfeat`` ...)."""
    from uasnav.errors import ConfigError
    from uasnav.vision.recognizer import PRESETS, LandmarkRecognizer

    if backend not in PRESETS:
        raise ConfigError(f"vision backend {backend!r} is not a preset; known: {', '.join(sorted(PRESETS))}")
    recognizer = LandmarkRecognizer.from_world(world, PRESETS[backend])
    return VisionRecogniser(recognizer, heading_ned_rad=heading_ned_rad)


__all__ = ["VisionRecogniser", "build_recogniser"]
