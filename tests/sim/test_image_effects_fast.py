"""The frame-rate image effects match the stage-by-stage reference in their output statistics.

``uasnav.image_effects.apply_image_effects`` (fused gains, reused buffers, noise and particle
fields drawn once and cropped per frame) against ``uasnav.image_effects.reference`` (the plain
composition of the stage functions, what the simulator ran before issue 14).

Tolerances, and why:

* deterministic stages (no noise, rain or snow): the same image to within the encoding's one
  level (256 square-root levels instead of a 4096-entry table) plus replicated instead of
  reflected borders in the blurs, so mean |diff| <= 0.35 levels and max <= 3 away from a
  border of the blur's reach;
* random stages: the two draw different noise and particle realisations, so the comparison is
  against the reference's own frame-to-frame spread: per-channel mean and std, a 64-bin
  histogram and the radially averaged power spectrum of luminance must lie within twice the
  spread between two reference frames of different seeds, plus a small floor (0.3 levels of
  mean, 1.5 % of std, 0.3 levels of histogram Wasserstein-1 distance, 6 % per spectral band).
"""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest

from uasnav.image_effects import ImageMotion, apply_image_effects, encode_fast, to_linear, to_uint8
from uasnav.image_effects.reference import apply_image_effects_reference
from uasnav.perturbation import CONDITIONS, ImageEffects

MOTION = ImageMotion(3.0, 1.0, 0.004, (319.5, 239.5))


def _scene() -> np.ndarray:
    """A 640x480 BGR frame with structure at every scale (blobs, edges, fine grain)."""
    rng = np.random.default_rng(3)
    coarse = rng.integers(20, 235, (12, 16, 3)).astype(np.uint8)
    image = cv2.resize(coarse, (640, 480), interpolation=cv2.INTER_CUBIC).astype(np.int16)
    for _ in range(40):
        x, y = (int(v) for v in rng.integers(0, 600, 2))
        cv2.rectangle(
            image, (x, y % 440), (x + 30, y % 440 + 20), tuple(int(c) for c in rng.integers(0, 255, 3)), -1
        )
    image += rng.integers(-12, 13, image.shape).astype(np.int16)
    return np.clip(image, 0, 255).astype(np.uint8)


def _distinct_effects() -> dict[str, ImageEffects]:
    seen: dict[str, ImageEffects] = {}
    for name, condition in CONDITIONS.items():
        key = condition.image.model_dump_json()
        if key not in {e.model_dump_json() for e in seen.values()}:
            seen[name] = condition.image
    seen["extra-gamma-dark-blur"] = ImageEffects(
        gamma=1.8, exposure_ev=-1.0, blur_px=4.0, white_balance_k=4000.0
    )
    seen["extra-noise-rain-vignette"] = ImageEffects(noise_std=0.02, rain=0.8, vignetting=0.6, haze=0.2)
    return seen


EFFECTS = _distinct_effects()


def _random(effects: ImageEffects) -> bool:
    return effects.noise_std > 0 or effects.rain > 0 or effects.snowfall > 0


def _luma(image: np.ndarray) -> np.ndarray:
    return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), dtype=np.float64)


def _spectrum_bands(image: np.ndarray) -> np.ndarray:
    """Radially averaged power spectrum of luminance in 8 octave-ish bands."""
    luma = _luma(image)
    power = np.abs(np.fft.rfft2(luma - luma.mean())) ** 2
    fy = np.fft.fftfreq(luma.shape[0])[:, None]
    fx = np.fft.rfftfreq(luma.shape[1])[None, :]
    radius = np.hypot(fx, fy)
    edges = np.array([0.004, 0.008, 0.016, 0.032, 0.064, 0.128, 0.25, 0.36, 0.5])
    return np.array([power[(radius >= lo) & (radius < hi)].mean() for lo, hi in itertools.pairwise(edges)])


def _stats(image: np.ndarray) -> dict[str, np.ndarray]:
    flat = image.reshape(-1, 3).astype(np.float64)
    hist = np.stack([np.bincount(image[..., c].ravel(), minlength=256) / flat.shape[0] for c in range(3)])
    return {
        "mean": flat.mean(0),
        "std": flat.std(0),
        "cdf": np.cumsum(hist, axis=1),
        "spectrum": _spectrum_bands(image),
    }


def _distance(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, float]:
    return {
        "mean": float(np.abs(a["mean"] - b["mean"]).max()),
        "std": float((np.abs(a["std"] - b["std"]) / b["std"]).max()),
        # Wasserstein-1 distance of the histograms, in levels: how far mass moved.
        "hist": float(np.abs(a["cdf"] - b["cdf"]).sum(axis=1).max()),
        "spectrum": float(np.abs(np.log(a["spectrum"] / b["spectrum"])).max()),
    }


FLOORS = {"mean": 0.3, "std": 0.015, "hist": 0.3, "spectrum": 0.06}


@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_fast_effects_match_the_reference_statistics(name: str) -> None:
    effects = EFFECTS[name]
    image = _scene()
    fast = apply_image_effects(image, effects, np.random.default_rng(1), motion=MOTION)
    reference = apply_image_effects_reference(image, effects, np.random.default_rng(1), motion=MOTION)
    if not _random(effects):
        diff = np.abs(fast.astype(int) - reference.astype(int))
        reach = (
            int(np.ceil(3 * effects.blur_px)) + 4
        )  # blur footprint + motion kernel: border handling differs
        inner = diff[reach:-reach, reach:-reach]
        assert inner.mean() <= 0.35 and inner.max() <= 3, (
            f"{name}: mean {inner.mean():.3f}, max {inner.max()}"
        )
    # Statistics, against the reference's own seed-to-seed spread.
    other = apply_image_effects_reference(image, effects, np.random.default_rng(2), motion=MOTION)
    spread = _distance(_stats(other), _stats(reference))
    got = _distance(_stats(fast), _stats(reference))
    for key, value in got.items():
        bound = 2.0 * spread[key] + FLOORS[key]
        assert value <= bound, (
            f"{name}: {key} distance {value:.4f} > {bound:.4f} (reference spread {spread[key]:.4f})"
        )


@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_fast_effects_are_byte_identical_per_seed(name: str) -> None:
    effects = EFFECTS[name]
    image = _scene()
    a = apply_image_effects(image, effects, np.random.default_rng(7), motion=MOTION)
    b = apply_image_effects(image, effects, np.random.default_rng(7), motion=MOTION)
    assert np.array_equal(a, b)
    if _random(effects):
        c = apply_image_effects(image, effects, np.random.default_rng(8), motion=MOTION)
        assert not np.array_equal(a, c), f"{name}: another seed drew the same frame"


def test_consecutive_frames_draw_fresh_noise_and_particles() -> None:
    """Noise is white in time too: two frames from one generator are uncorrelated."""
    image = np.full((480, 640, 3), 128, np.uint8)
    rng = np.random.default_rng(0)
    effects = ImageEffects(noise_std=0.03)
    first, second = (to_linear(apply_image_effects(image, effects, rng)) - to_linear(image) for _ in range(2))
    correlation = np.corrcoef(first.ravel(), second.ravel())[0, 1]
    assert abs(correlation) < 0.01
    assert first.std() == pytest.approx(0.03, rel=0.08)
    rain = [apply_image_effects(image, ImageEffects(rain=0.5), rng) for _ in range(2)]
    assert not np.array_equal(rain[0], rain[1])


def test_fast_encoding_is_within_one_level_of_the_table() -> None:
    linear = np.linspace(-0.05, 1.1, 300_000, dtype=np.float32).reshape(-1, 100, 3)
    for gamma in (0.6, 1.0, 1.3, 2.5):
        diff = np.abs(encode_fast(linear, gamma=gamma).astype(int) - to_uint8(linear, gamma=gamma))
        assert diff.max() <= 1, gamma
    values = np.arange(256, dtype=np.uint8).reshape(16, 16, 1).repeat(3, axis=2)
    assert np.abs(encode_fast(to_linear(values)).astype(int) - values).max() <= 1
