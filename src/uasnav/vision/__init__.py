"""Landmark recognition by image matching: features, matching, recognition, fusion, relocalisation.

Modules, one concept each: ``features`` (backends by name: sift / orb / xfeat), ``matching``
(mutual nearest neighbours + ratio test), ``geometry`` (RANSAC similarity), ``records`` (typed
results), ``reference_cache`` (tile features cached on disk), ``recognizer``
(:class:`LandmarkRecognizer`), ``relocalise`` (retrieval + verification over all landmarks),
``fusion`` (evidence over frames: a Bayes filter over the grid), ``threads`` (the agent's thread
counts), ``bench`` (``uasnav bench vision``), ``realism`` (``uasnav bench realism``: the simulator's
appearance gap against real years). The arrival rule is the agent's (``uasnav.agent.arrival``).

Public names are imported lazily so that ``import uasnav.vision`` (and the CLI) stay cheap.
"""

from __future__ import annotations

from uasnav._lazy import lazy_exports

_EXPORTS: dict[str, str] = {
    "LandmarkRecognizer": "uasnav.vision.recognizer",
    "RecognizerConfig": "uasnav.vision.recognizer",
    "FrameCheckConfig": "uasnav.vision.recognizer",
    "PRESETS": "uasnav.vision.recognizer",
    "DEFAULT_PRESET": "uasnav.vision.recognizer",
    "preset": "uasnav.vision.recognizer",
    "MatchResult": "uasnav.vision.records",
    "Recognition": "uasnav.vision.records",
    "Evaluation": "uasnav.vision.records",
    "Relocaliser": "uasnav.vision.relocalise",
    "RelocaliseConfig": "uasnav.vision.relocalise",
    "FeatureConfig": "uasnav.vision.features",
    "make_backend": "uasnav.vision.features",
    "MatchConfig": "uasnav.vision.matching",
    "GeometryConfig": "uasnav.vision.geometry",
}


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

__all__ = sorted(_EXPORTS)
