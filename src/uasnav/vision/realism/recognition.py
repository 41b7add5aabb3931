"""The recognition column: how often a recogniser preset names the right landmark, frame by frame.

Beside the inlier ratios (what a matcher keeps of the evidence), the benchmark reports what the
agent would make of the same frames: the recogniser of a preset (``uasnav.vision.recognizer``,
through its public API: ``LandmarkRecognizer.from_tiles`` and ``recognise``) is built from the
benchmark's own reference tiles and asked, for every frame, which of the frame's landmark and
its neighbours it shows, with the navigator's priors (the frame's heading and metres per pixel,
as the compass and the altimeter give them). The rate is the fraction of frames answered with
the right landmark; a refusal and a wrong answer both count as not recognised.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class RecognitionFrame:
    """One frame to recognise: BGR pixels, the landmark it shows, the candidates, the priors."""

    image_bgr: NDArray[np.uint8]
    truth_id: str
    candidates: tuple[str, ...]
    heading_ned_rad: float
    gsd_m: float


class RecognitionProbe:
    """A preset's recogniser over the benchmark's tiles (built once, asked per frame)."""

    def __init__(
        self,
        preset_name: str,
        load_tile_rgb: Callable[[str], NDArray[np.uint8]],
        landmark_ids: Sequence[str],
        *,
        gsd_m: float,
        centers_enu_m: Mapping[str, tuple[float, float]] | None = None,
        cell_half_extent_m: tuple[float, float] | None = None,
    ) -> None:
        from uasnav.vision.recognizer import LandmarkRecognizer, preset

        config = preset(preset_name)
        if cell_half_extent_m is not None and config.cell_half_extent_m is None:
            config = config.replaced(cell_half_extent_m=cell_half_extent_m)
        self.preset_name = preset_name
        self.recogniser = LandmarkRecognizer.from_tiles(
            load_tile_rgb, list(landmark_ids), gsd_m=gsd_m, config=config, centers_enu_m=centers_enu_m
        )

    def recognised(self, frame: RecognitionFrame) -> bool:
        """Whether the recogniser names the frame's own landmark."""
        result = self.recogniser.recognise(
            frame.image_bgr, list(frame.candidates), heading_ned_rad=frame.heading_ned_rad, gsd_m=frame.gsd_m
        )
        return result is not None and result.landmark_id == frame.truth_id

    def rate(self, frames: Sequence[RecognitionFrame]) -> float:
        """The fraction of ``frames`` recognised as their own landmark (NaN of none)."""
        if not frames:
            return float("nan")
        return sum(self.recognised(f) for f in frames) / len(frames)


__all__ = ["RecognitionFrame", "RecognitionProbe"]
