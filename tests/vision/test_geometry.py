"""Robust similarity estimation recovers known transforms."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from uasnav.vision.features import FeatureConfig, make_backend
from uasnav.vision.geometry import apply_affine, compose_affine, estimate_similarity, similarity_matrix
from uasnav.vision.matching import match_features


def test_similarity_from_points_with_outliers() -> None:
    rng = np.random.default_rng(3)
    truth = similarity_matrix(1.17, 0.61, (35.0, -12.5))
    live = rng.uniform(0, 640, (300, 2))
    tile = apply_affine(truth, live) + rng.normal(0, 0.3, (300, 2))
    tile[:120] = rng.uniform(0, 640, (120, 2))  # 40 % gross outliers
    fit = estimate_similarity(live, tile)
    assert fit is not None
    assert fit.scale == pytest.approx(1.17, abs=0.005)
    assert fit.rotation_rad == pytest.approx(0.61, abs=0.005)
    assert np.allclose(fit.tile_from_live[:, 2], (35.0, -12.5), atol=1.0)
    assert fit.inlier_mask[120:].mean() > 0.97 and fit.inlier_mask[:120].mean() < 0.1


def test_degenerate_inputs_give_no_fit() -> None:
    assert estimate_similarity(np.zeros((2, 2)), np.zeros((2, 2))) is None
    # Every point on one spot: a collapsed scale is rejected, not returned.
    live = np.random.default_rng(0).uniform(0, 100, (50, 2))
    assert estimate_similarity(live, np.full((50, 2), 10.0)) is None


def test_compose_is_matrix_product() -> None:
    a = similarity_matrix(2.0, 0.3, (1.0, 2.0))
    b = similarity_matrix(0.5, -0.1, (-4.0, 7.0))
    p = np.array([[3.0, 4.0], [10.0, -2.0]])
    assert np.allclose(apply_affine(compose_affine(a, b), p), apply_affine(a, apply_affine(b, p)))


@pytest.mark.parametrize("backend", ["sift", "orb"])
def test_image_similarity_recovered(small_world, backend: str) -> None:
    """Warp a tile by a known similarity; features + RANSAC recover it (px, rad, scale)."""
    tile_rgb = small_world.tile("r1c1")
    gray = cv2.cvtColor(tile_rgb, cv2.COLOR_RGB2GRAY)
    angle_rad, scale, shift = 0.4, 1.1, (14.0, -9.0)
    # live = M @ tile about the centre; we then recover tile_from_live = inverse(M).
    center = ((640 - 1) / 2.0, (480 - 1) / 2.0)
    live_from_tile = cv2.getRotationMatrix2D(center, -math.degrees(angle_rad), 1.0 / scale)
    live_from_tile[:, 2] += shift
    live = cv2.warpAffine(gray, live_from_tile, (640, 480))
    features_backend = make_backend(FeatureConfig(backend=backend, max_keypoints=1500))  # type: ignore[arg-type]
    live_f, tile_f = features_backend.extract(live), features_backend.extract(gray)
    pairs = match_features(live_f, tile_f)
    fit = estimate_similarity(live_f.keypoints_xy[pairs[:, 0]], tile_f.keypoints_xy[pairs[:, 1]])
    assert fit is not None and fit.num_inliers > 50
    truth = cv2.invertAffineTransform(live_from_tile)
    assert fit.scale == pytest.approx(scale, rel=0.01)
    # live_from_tile turns by +angle (y-down image, clockwise on screen), so tile_from_live by -angle.
    assert math.atan2(truth[1, 0], truth[0, 0]) == pytest.approx(-angle_rad, abs=1e-9)
    assert fit.rotation_rad == pytest.approx(-angle_rad, abs=0.01)
    probe = np.array([[0.0, 0.0], [639.0, 479.0], [320.0, 240.0]])
    assert np.abs(apply_affine(fit.tile_from_live, probe) - apply_affine(truth, probe)).max() < 1.5
