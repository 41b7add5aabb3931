"""Image effects: each stage does what its physics says, seeded, and the identity is exact."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from uasnav.errors import VisionError
from uasnav.image_effects import (
    ImageMotion,
    apply_image_effects,
    apply_motion_blur,
    image_motion_from_rates,
    jpeg_roundtrip,
    linear_motion_kernel,
    to_linear,
    to_uint8,
    white_balance_gains,
)
from uasnav.perturbation import CONDITIONS, ImageEffects


def _scene(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    coarse = rng.integers(30, 220, (24, 32, 3)).astype(np.uint8)
    return np.ascontiguousarray(cv2.resize(coarse, (640, 480), interpolation=cv2.INTER_CUBIC))


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def test_identity_returns_the_input_unchanged() -> None:
    image = _scene()
    out = apply_image_effects(image, ImageEffects(), _rng(), motion=ImageMotion(0.2, 0.1, 0.0))
    assert np.array_equal(out, image)
    # The linear-light round trip itself is exact for every uint8 value.
    values = np.arange(256, dtype=np.uint8).reshape(16, 16, 1).repeat(3, axis=2)
    assert np.array_equal(to_uint8(to_linear(values)), values)


def test_exposure_scales_linear_light_by_two_to_the_ev() -> None:
    image = np.full((8, 8, 3), 100, np.uint8)
    brighter = apply_image_effects(image, ImageEffects(exposure_ev=1.0), _rng())
    ratio = to_linear(brighter).mean() / to_linear(image).mean()
    assert ratio == pytest.approx(2.0, rel=0.02)
    darker = apply_image_effects(image, ImageEffects(exposure_ev=-2.0), _rng())
    assert to_linear(darker).mean() / to_linear(image).mean() == pytest.approx(0.25, rel=0.05)
    saturated = apply_image_effects(image, ImageEffects(exposure_ev=4.0), _rng())
    assert (saturated == 255).all()


def test_gamma_above_one_brightens_midtones_and_keeps_black_and_white() -> None:
    image = np.array([[[0, 0, 0], [128, 128, 128], [255, 255, 255]]], np.uint8)
    out = apply_image_effects(image, ImageEffects(gamma=2.0), _rng())
    assert out[0, 0].tolist() == [0, 0, 0] and out[0, 2].tolist() == [255, 255, 255]
    assert out[0, 1, 0] == round(255 * (128 / 255) ** 0.5)


def test_white_balance_warm_and_cold_casts() -> None:
    red, green, blue = white_balance_gains(9000.0)
    assert green == 1.0 and blue > 1.05 and red < 0.95  # bluer light than the 6500 K balance
    red, _, blue = white_balance_gains(3000.0)
    assert red > 1.5 and blue < 0.6  # tungsten-like
    assert white_balance_gains(6500.0) == pytest.approx((1.0, 1.0, 1.0))
    gray_bgr = np.full((4, 4, 3), 120, np.uint8)
    warm = apply_image_effects(gray_bgr, ImageEffects(white_balance_k=3000.0), _rng(), order="bgr")
    assert warm[0, 0, 2] > warm[0, 0, 1] > warm[0, 0, 0]  # BGR: red highest, blue lowest
    warm_rgb = apply_image_effects(gray_bgr, ImageEffects(white_balance_k=3000.0), _rng(), order="rgb")
    assert np.array_equal(warm_rgb, warm[:, :, ::-1])


def test_haze_blends_towards_the_airlight() -> None:
    image = _scene()
    hazy = apply_image_effects(image, ImageEffects(haze=0.5), _rng())
    lin, lin_hazy = to_linear(image), to_linear(hazy)
    # Contrast (std of linear intensity) halves; the mean moves towards the airlight.
    assert lin_hazy.std() == pytest.approx(0.5 * lin.std(), rel=0.03)
    fog = apply_image_effects(image, ImageEffects(haze=1.0), _rng())
    assert fog.std(axis=(0, 1)).max() < 0.6  # opaque: a uniform colour
    assert fog[0, 0, 0] > fog[0, 0, 2]  # BGR: the airlight is blue-white


def test_noise_has_the_requested_std_and_is_seeded() -> None:
    image = np.full((200, 200, 3), 128, np.uint8)
    effects = ImageEffects(noise_std=0.02)
    a = apply_image_effects(image, effects, _rng(5))
    b = apply_image_effects(image, effects, _rng(5))
    c = apply_image_effects(image, effects, _rng(6))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    noise_linear = (to_linear(a) - to_linear(image)).std()
    assert noise_linear == pytest.approx(0.02, rel=0.1)


def test_rain_and_snow_add_bright_seeded_particles() -> None:
    image = np.full((480, 640, 3), 60, np.uint8)
    for effects in (ImageEffects(rain=0.5), ImageEffects(snowfall=0.5)):
        a = apply_image_effects(image, effects, _rng(1))
        b = apply_image_effects(image, effects, _rng(1))
        assert np.array_equal(a, b)
        brighter = (a.astype(int) > 70).any(axis=2).mean()
        assert 0.005 < brighter < 0.5, f"{effects}: {brighter:.3f} of the pixels changed"
        assert (a.astype(int) >= 60 - 1).all()  # particles only add light
    rain = apply_image_effects(image, ImageEffects(rain=0.5), _rng(1)).astype(float).mean(axis=2)
    # Streaks are elongated: more vertical than horizontal correlation.
    dy = np.abs(np.diff(rain, axis=0)).mean()
    dx = np.abs(np.diff(rain, axis=1)).mean()
    assert dx > dy


def test_defocus_blurs_with_the_requested_sigma() -> None:
    image = np.zeros((101, 101, 3), np.uint8)
    image[50, 50] = 255
    out = apply_image_effects(image, ImageEffects(blur_px=2.0), _rng())
    profile = to_linear(out)[50, :, 0].astype(float)
    xs = np.arange(101)
    mean = (profile * xs).sum() / profile.sum()
    sigma = math.sqrt((profile * (xs - mean) ** 2).sum() / profile.sum())
    assert mean == pytest.approx(50.0, abs=0.05) and sigma == pytest.approx(2.0, rel=0.1)


def test_motion_from_rates_is_focal_times_rate_times_exposure() -> None:
    motion = image_motion_from_rates((0.5, -1.0, 0.2), 400.0, 0.01)
    # u' = f (-w_y), v' = f w_x, rotation = -w_z T.
    assert motion.shift_x_px == pytest.approx(400.0 * 1.0 * 0.01)
    assert motion.shift_y_px == pytest.approx(400.0 * 0.5 * 0.01)
    assert motion.rotation_rad == pytest.approx(-0.002)
    # Translation over ground at depth Z adds f v / Z: 10 m/s right at 50 m -> 80 px/s leftwards.
    moving = image_motion_from_rates(
        (0.0, 0.0, 0.0), 400.0, 0.01, velocity_cam_m_s=(10.0, 0.0, 0.0), depth_m=50.0
    )
    assert moving.shift_x_px == pytest.approx(-0.8) and moving.shift_y_px == 0.0
    with pytest.raises(VisionError, match="exposure"):
        image_motion_from_rates((0, 0, 0), 400.0, -1.0)


@pytest.mark.parametrize(("shift_x", "shift_y"), [(10.0, 0.0), (0.0, 7.0), (6.0, -8.0)])
def test_motion_blur_smears_a_point_into_a_segment_of_that_length(shift_x: float, shift_y: float) -> None:
    kernel = linear_motion_kernel(shift_x, shift_y)
    assert kernel.sum() == pytest.approx(1.0, abs=1e-6)
    image = np.zeros((61, 61, 3), np.float32)
    image[30, 30] = 1.0
    out = apply_motion_blur(image, ImageMotion(shift_x, shift_y, 0.0, (30.0, 30.0)))[:, :, 0]
    assert out.sum() == pytest.approx(1.0, abs=1e-4)  # energy kept
    rows, cols = np.mgrid[0:61, 0:61]
    # Second moment along the motion direction of a box of length L is L^2 / 12 (+ splat spread).
    length = math.hypot(shift_x, shift_y)
    ux, uy = shift_x / length, shift_y / length
    along = (cols - 30) * ux + (rows - 30) * uy
    across = -(cols - 30) * uy + (rows - 30) * ux
    var_along = float((out * along**2).sum())
    var_across = float((out * across**2).sum())
    assert math.sqrt(12 * var_along) == pytest.approx(length, rel=0.1)
    assert var_across < 0.3


def test_rotational_blur_grows_with_radius() -> None:
    image = np.zeros((201, 201, 3), np.float32)
    image[100, 100] = 1.0  # the centre of rotation: stays sharp
    image[100, 190] = 1.0  # 90 px out: smeared along a 90 * 0.1 = 9 px arc
    out = apply_motion_blur(image, ImageMotion(0.0, 0.0, 0.1, (100.0, 100.0)))[:, :, 0]
    assert out[100, 100] > 0.9
    arc = out[80:121, 185:196].sum(axis=1)
    spread_px = np.count_nonzero(arc > 0.01)
    assert 8 <= spread_px <= 12


def test_vignetting_darkens_corners_by_the_strength() -> None:
    image = np.full((480, 640, 3), 200, np.uint8)
    out = apply_image_effects(image, ImageEffects(vignetting=0.4), _rng())
    lin_in, lin_out = to_linear(image), to_linear(out)
    assert lin_out[240, 320, 0] / lin_in[240, 320, 0] == pytest.approx(1.0, abs=0.01)
    assert lin_out[0, 0, 0] / lin_in[0, 0, 0] == pytest.approx(0.6, abs=0.02)


def test_jpeg_quality_trades_size_for_error() -> None:
    image = _scene()
    noisy = apply_image_effects(image, ImageEffects(noise_std=0.03), _rng())
    errors = [np.abs(jpeg_roundtrip(noisy, q).astype(int) - noisy).mean() for q in (95, 50, 10)]
    assert errors[0] < errors[1] < errors[2]
    out = apply_image_effects(image, ImageEffects(jpeg_quality=10), _rng())
    assert out.shape == image.shape and not np.array_equal(out, image)


def test_every_named_condition_applies_and_keeps_the_frame_shape() -> None:
    image = _scene()
    for name, condition in CONDITIONS.items():
        out = apply_image_effects(
            image, condition.image, _rng(), motion=ImageMotion(3.0, 1.0, 0.01, (319.5, 239.5))
        )
        assert out.shape == image.shape and out.dtype == np.uint8, name


def test_bad_images_are_rejected_with_a_message() -> None:
    with pytest.raises(VisionError, match=r"uint8 \[H, W, 3\]"):
        apply_image_effects(np.zeros((4, 4), np.uint8), ImageEffects(), _rng())
    with pytest.raises(VisionError, match="channel order"):
        apply_image_effects(np.zeros((4, 4, 3), np.uint8), ImageEffects(), _rng(), order="hsv")  # type: ignore[arg-type]


@pytest.mark.parametrize("sigma_px", [0.1, 0.3, 0.5, 0.66, 1.0, 1.5, 2.2, 4.0, 7.3, 20.0])
def test_the_defocus_kernel_keeps_all_but_a_sliver_of_the_gaussian_and_always_blurs(sigma_px: float) -> None:
    from uasnav.image_effects.stages import apply_defocus, defocus_kernel_px

    size = defocus_kernel_px(sigma_px)
    assert size % 2 == 1 and size >= 3
    radius_px = size // 2
    # weight of a unit Gaussian beyond the cut, both tails, per axis
    cut_off = math.erfc(radius_px / (sigma_px * math.sqrt(2.0)))
    assert cut_off <= 0.0125
    assert size <= 2 * math.ceil(2.5 * sigma_px) + 1 + 2  # no wider than it needs to be
    impulse = np.zeros((161, 161, 3), dtype=np.float32)  # wider than the widest kernel: no border
    impulse[80, 80] = 1.0
    blurred = apply_defocus(impulse, sigma_px)
    if sigma_px >= 0.3:  # a fraction of a pixel still spreads the light (0.1 px: e^-50, nothing)
        assert blurred[80, 80, 0] < 0.99
    assert math.isclose(float(blurred[..., 0].sum()), 1.0, rel_tol=1e-4)  # renormalised: no light lost
    if sigma_px >= 1.0:  # the spread is the sigma asked for (cut tails move it by under 5 %)
        xs = np.arange(161, dtype=np.float64)[None, :]
        variance = float((blurred[..., 0] * (xs - 80.0) ** 2).sum())
        assert math.isclose(math.sqrt(variance), sigma_px, rel_tol=0.05)
