"""Descriptor matching: mutual nearest neighbours with Lowe's ratio test (brute force, OpenCV).

Brute force is exact and, for the ~1000 x 1000 descriptors of one frame against one tile, faster
on 2 cores than building a FLANN index per query (measured in ``benchmarks/vision.py``).
"""

from __future__ import annotations

from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from uasnav.config import FrozenModel
from uasnav.vision.features import Features


class MatchConfig(FrozenModel):
    """How putative correspondences are chosen."""

    algorithm: Literal["brute-force", "flann", "lightglue"] = Field(
        default="brute-force",
        description="lightglue: the learned matcher for ALIKED or XFeat descriptors (uasnav.vision.learned)",
    )
    lightglue_min_confidence: float = Field(default=0.1, gt=0.0, lt=1.0, description="LightGlue match filter")
    device: Literal["cpu", "cuda", "auto"] = Field(
        default="cpu", description="lightglue: where the network runs (auto: CUDA when available)"
    )
    flann_checks: int = Field(default=32, ge=1, le=1024, description="FLANN leaves visited (speed/recall)")
    ratio: float = Field(default=0.9, gt=0.0, le=1.0, description="Lowe ratio; 1.0 disables the test")
    mutual: bool = True
    max_distance: float | None = Field(
        default=None, gt=0.0, description="absolute descriptor distance cut (L2 or Hamming bits)"
    )


#: Frozen, so one shared default instance is safe.
DEFAULT_MATCHING = MatchConfig()


def match_features(
    query: Features, train: Features, config: MatchConfig = DEFAULT_MATCHING
) -> NDArray[np.int32]:
    """Putative matches ``[M, 2]`` of (query index, train index).

    A query descriptor's nearest train descriptor is kept when it passes the ratio test against
    the second nearest and (when ``mutual``) is also that train descriptor's nearest query.
    """
    if len(query) < 2 or len(train) < 2:
        return np.zeros((0, 2), np.int32)
    if config.algorithm == "lightglue":
        from uasnav.vision.learned import lightglue_match

        return lightglue_match(
            query.keypoints_xy,
            query.descriptors,
            query.image_size_px,
            train.keypoints_xy,
            train.descriptors,
            train.image_size_px,
            min_confidence=config.lightglue_min_confidence,
            device_name=config.device,
        )
    if config.algorithm == "brute-force" and query.kind != "binary":
        return _match_dense(query.descriptors, train.descriptors, config)
    matcher = _matcher(query.kind, config)
    knn = matcher.knnMatch(query.descriptors, train.descriptors, k=2)
    pairs = []
    distances = []
    for candidates in knn:
        if len(candidates) < 2:
            continue
        best, second = candidates
        if best.distance > config.ratio * second.distance:
            continue
        if config.max_distance is not None and best.distance > config.max_distance:
            continue
        pairs.append((best.queryIdx, best.trainIdx))
        distances.append(best.distance)
    if not pairs:
        return np.zeros((0, 2), np.int32)
    result = np.array(pairs, np.int32)
    if config.mutual:
        backward = matcher.match(train.descriptors, query.descriptors)
        backward = [m for m in backward if m.trainIdx >= 0]
        nearest_query = np.full(len(train), -1, np.int64)
        for m in backward:
            nearest_query[m.queryIdx] = m.trainIdx
        result = result[nearest_query[result[:, 1]] == result[:, 0]]
    return result


def _match_dense(query: NDArray[Any], train: NDArray[Any], config: MatchConfig) -> NDArray[np.int32]:
    """Exact L2 brute force from one distance matrix ``[Nq, Nt]`` (one BLAS product).

    Both directions of the mutual check read the same matrix, where OpenCV's matcher computes
    it twice; this halves the matching time of float descriptors (``benchmarks/vision.py``).
    """
    q = np.ascontiguousarray(query, np.float32)
    t = np.ascontiguousarray(train, np.float32)
    # |q|^2 + |t|^2 - 2 q.t, in place on the product: no [Nq, Nt] temporaries.
    squared = q @ t.T
    squared *= -2.0
    squared += (q * q).sum(axis=1)[:, None]
    squared += (t * t).sum(axis=1)[None, :]
    np.maximum(squared, 0.0, out=squared)
    rows = np.arange(q.shape[0])
    nearest_query = np.argmin(squared, axis=0)  # before the masking below
    best = np.argmin(squared, axis=1)
    best_d = np.sqrt(squared[rows, best])
    squared[rows, best] = np.inf
    second_d = np.sqrt(squared.min(axis=1))
    keep = best_d <= config.ratio * second_d
    if config.max_distance is not None:
        keep &= best_d <= config.max_distance
    if config.mutual:
        keep &= nearest_query[best] == rows
    return np.stack([rows[keep], best[keep]], axis=1).astype(np.int32)


def _matcher(kind: str, config: MatchConfig) -> Any:
    if config.algorithm == "brute-force":
        return cv2.BFMatcher(cv2.NORM_HAMMING if kind == "binary" else cv2.NORM_L2, crossCheck=False)
    index: dict[str, bool | int | float | str]
    if kind == "binary":
        index = {"algorithm": 6, "table_number": 6, "key_size": 12, "multi_probe_level": 1}  # LSH
    else:
        index = {"algorithm": 1, "trees": 4}  # randomised kd-trees
    return cv2.FlannBasedMatcher(index, {"checks": config.flann_checks})


__all__ = ["MatchConfig", "match_features"]
