"""The dense float matcher agrees with OpenCV's brute force; contrast stretching of hazy frames."""

from __future__ import annotations

import cv2
import numpy as np

from uasnav.vision.features import Features
from uasnav.vision.matching import MatchConfig, match_features
from uasnav.vision.recognizer import stretch_contrast


def _features(descriptors: np.ndarray) -> Features:
    n = descriptors.shape[0]
    return Features(
        np.zeros((n, 2), np.float32),
        descriptors.astype(np.float32),
        np.ones(n, np.float32),
        (640, 480),
        "float",
    )


def _opencv_reference(query: np.ndarray, train: np.ndarray, ratio: float) -> set[tuple[int, int]]:
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    forward = {
        (a.queryIdx, a.trainIdx)
        for a, b in matcher.knnMatch(query, train, k=2)
        if a.distance <= ratio * b.distance
    }
    backward = {m.queryIdx: m.trainIdx for m in matcher.match(train, query)}
    return {(q, t) for q, t in forward if backward[t] == q}


def test_dense_matcher_equals_opencv_mutual_ratio() -> None:
    rng = np.random.default_rng(3)
    query = rng.random((300, 128), np.float32)
    query /= np.linalg.norm(query, axis=1, keepdims=True)
    # 200 noisy copies of query descriptors among 150 distractors, shuffled.
    copies = query[:200] + 0.02 * rng.standard_normal((200, 128)).astype(np.float32)
    train = np.concatenate([copies, rng.random((150, 128), np.float32)])
    train /= np.linalg.norm(train, axis=1, keepdims=True)
    order = rng.permutation(train.shape[0])
    train = np.ascontiguousarray(train[order])
    for ratio in (0.8, 0.9):
        pairs = match_features(_features(query), _features(train), MatchConfig(ratio=ratio))
        got = {(int(q), int(t)) for q, t in pairs}
        assert got == _opencv_reference(query, train, ratio)
    # The true correspondences are found: query i matches the train row holding its copy.
    pairs = match_features(_features(query), _features(train), MatchConfig())
    truth = {int(np.flatnonzero(order == i)[0]) for i in range(200)}
    assert sum(int(t) in truth for t in pairs[:, 1]) >= 190


def test_stretch_contrast_raises_low_std_and_keeps_high() -> None:
    rng = np.random.default_rng(0)
    hazy = np.clip(150 + 6.0 * rng.standard_normal((120, 160)), 0, 255).astype(np.uint8)
    stretched = stretch_contrast(hazy, 40.0)
    assert abs(float(stretched.std()) - 40.0) < 2.0
    assert abs(float(stretched.mean()) - float(hazy.mean())) < 2.0
    # Monotone: the order of grey levels (what gradients and descriptors see) is kept.
    flat_in, flat_out = hazy.ravel().astype(int), stretched.ravel().astype(int)
    assert np.all(np.diff(flat_out[np.argsort(flat_in, kind="stable")]) >= 0)
    sharp = rng.integers(0, 256, (120, 160), dtype=np.uint8)
    assert np.array_equal(stretch_contrast(sharp, 40.0), sharp)
    assert np.array_equal(stretch_contrast(np.full((8, 8), 9, np.uint8), 40.0), np.full((8, 8), 9, np.uint8))
