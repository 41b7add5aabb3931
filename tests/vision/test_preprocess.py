"""Image transforms before extraction: despeckling (falling snow), CLAHE, gradient magnitude."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from uasnav.vision.features import FeatureConfig, despeckle, make_backend, preprocess_gray
from uasnav.vision.reference_cache import cache_key


def _ground(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    image = np.full((240, 320), 90, np.uint8)
    image[100:140, :] = 60  # a dark road across
    image[20:70, 30:110] = 200  # a bright roof, much larger than a speck
    noise = rng.normal(0.0, 4.0, image.shape)
    return np.clip(image + noise, 0, 255).astype(np.uint8)


def test_despeckle_removes_small_bright_specks_and_keeps_large_structures() -> None:
    ground = _ground()
    rng = np.random.default_rng(1)
    snowy = ground.copy()
    centres = rng.integers(10, [310, 230], size=(60, 2))
    for x, y in centres:
        cv2.circle(snowy, (int(x), int(y)), 1, 255, -1)  # 3 px flakes
    cleaned = despeckle(snowy, 5)
    flake_pixels = snowy != ground
    assert flake_pixels.sum() > 200
    # Flakes are gone: within 20 grey levels of the clean ground.
    assert np.abs(cleaned.astype(np.int16) - ground.astype(np.int16))[flake_pixels].mean() < 20
    # The roof (80 x 50 px) and road stay exactly as they were away from flakes.
    roof = np.zeros_like(flake_pixels)
    roof[25:65, 35:105] = True
    untouched = roof & ~cv2.dilate(flake_pixels.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    assert np.array_equal(cleaned[untouched], snowy[untouched])
    assert despeckle(snowy, 0) is snowy


def test_clahe_raises_local_contrast_and_keeps_size_and_dtype() -> None:
    flat = (_ground() // 4 + 100).astype(np.uint8)  # a dim, low-contrast frame
    out = preprocess_gray(flat, "clahe", clahe_clip_limit=3.0, clahe_tiles=4)
    assert out.shape == flat.shape and out.dtype == np.uint8
    assert out.std() > 1.5 * flat.std()
    assert preprocess_gray(flat, "none") is flat


def test_gradient_preprocess_is_polarity_invariant() -> None:
    ground = _ground().astype(np.int16)
    inverted = (255 - ground).astype(np.uint8)
    a = preprocess_gray(ground.astype(np.uint8), "gradient")
    b = preprocess_gray(inverted, "gradient")
    difference = np.abs(a.astype(np.int16) - b.astype(np.int16))
    assert difference.max() <= 3 and difference.mean() < 0.1  # float rounding only


def test_preprocessing_is_part_of_the_reference_cache_key() -> None:
    plain = FeatureConfig(backend="sift")
    assert cache_key("w", plain) != cache_key("w", plain.replaced(preprocess="clahe"))
    assert cache_key("w", plain) != cache_key("w", plain.replaced(despeckle_fraction=5 / 320))


@pytest.mark.parametrize("mode", ["none", "clahe", "gradient"])
def test_sift_keypoints_stay_in_original_pixels_with_preprocessing(mode: str) -> None:
    rng = np.random.default_rng(2)
    image = cv2.resize(
        rng.integers(0, 255, (24, 32)).astype(np.uint8), (320, 240), interpolation=cv2.INTER_NEAREST
    )
    backend = make_backend(
        FeatureConfig(backend="sift", scale=0.5, preprocess=mode, despeckle_fraction=5 / 320)
    )
    features = backend.extract(image)
    assert len(features) > 10
    assert features.image_size_px == (320, 240)
    assert features.keypoints_xy[:, 0].max() < 320 and features.keypoints_xy[:, 1].max() < 240
