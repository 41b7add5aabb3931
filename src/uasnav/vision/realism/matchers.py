"""The matchers of the realism benchmark: features, putative matching and RANSAC, counted as inliers.

``sift`` (full-resolution RootSIFT, 2000 keypoints) and ``xfeat`` (XFeat, 1000 keypoints) are
fixed here, or any recogniser preset of ``uasnav.vision.recognizer.PRESETS`` by name (its
features, matching and RANSAC, without the decision rule). The **chance level** of a matcher
(median inliers against a mirrored frame, which no similarity can align) says where its ratios
stop meaning anything.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from uasnav.config import FrozenModel
from uasnav.errors import ConfigError
from uasnav.vision.features import FeatureBackend, FeatureConfig, Features, gray_from_rgb, make_backend
from uasnav.vision.geometry import GeometryConfig, estimate_similarity
from uasnav.vision.matching import MatchConfig, match_features


class MatcherSpec(FrozenModel):
    """Features, putative matching and RANSAC of one matcher (no recogniser decision rule)."""

    features: FeatureConfig
    matching: MatchConfig = MatchConfig()
    geometry: GeometryConfig = GeometryConfig()


#: The two matchers of the issue, fixed here so that recogniser presets may change without
#: moving the calibration (docs/realism.md).
MATCHERS: dict[str, MatcherSpec] = {
    "sift": MatcherSpec(features=FeatureConfig(backend="sift", max_keypoints=2000, scale=1.0)),
    "xfeat": MatcherSpec(
        features=FeatureConfig(backend="xfeat", max_keypoints=1000, scale=1.0),
        matching=MatchConfig(ratio=0.95, max_distance=0.9),
    ),
}


def matcher_spec(name: str) -> MatcherSpec:
    """A matcher by name: one of :data:`MATCHERS`, else a recogniser preset's pipeline."""
    if name in MATCHERS:
        return MATCHERS[name]
    from uasnav.vision.recognizer import PRESETS

    if name in PRESETS:
        preset = PRESETS[name]
        return MatcherSpec(features=preset.features, matching=preset.matching, geometry=preset.geometry)
    raise ConfigError(
        f"unknown matcher {name!r}; choose from {', '.join(MATCHERS)} or a recogniser preset "
        f"({', '.join(PRESETS)})"
    )


class Matcher:
    """One matcher's extraction and verification (``inliers``: RANSAC-verified matches)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.spec = matcher_spec(name)
        self.backend: FeatureBackend = make_backend(self.spec.features)

    def extract(self, image_rgb: NDArray[np.uint8]) -> Features:
        return self.backend.extract(gray_from_rgb(image_rgb))

    def inliers(self, frame: Features, tile: Features) -> int:
        matches = match_features(frame, tile, self.spec.matching)
        if len(matches) < 3:
            return 0
        fit = estimate_similarity(
            frame.keypoints_xy[matches[:, 0]], tile.keypoints_xy[matches[:, 1]], self.spec.geometry
        )
        return 0 if fit is None else fit.num_inliers


def median(values: Sequence[float]) -> float:
    """The median; NaN of nothing."""
    return float(np.median(values)) if len(values) else math.nan


def ratio_to(value: float, baseline: float) -> float:
    """``value / baseline``; NaN where the baseline found nothing."""
    return value / baseline if baseline > 0 else math.nan


def chance_inliers(
    matcher: Matcher, tiles: Sequence[Features], frames_rgb: Sequence[NDArray[np.uint8]]
) -> float:
    """Median inliers of tiles against their frames mirrored left-right (no similarity aligns them)."""
    values = [
        matcher.inliers(matcher.extract(np.ascontiguousarray(frame[:, ::-1])), tile)
        for tile, frame in zip(tiles, frames_rgb, strict=True)
    ]
    return median(values)
