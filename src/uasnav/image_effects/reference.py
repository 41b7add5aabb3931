"""The plain composition of the image-effect stages: the reference the frame-rate path is tested against.

:func:`apply_image_effects_reference` runs the stage functions of :mod:`uasnav.image_effects.stages`
one after the other, each a full pass in float32 numpy (per-pixel Gaussian noise drawn from
``rng`` every frame, the encoding through a 4096-entry table). It is what
:func:`uasnav.image_effects.apply_image_effects` computed before the frame-rate rewrite
(issue 14): tests assert that the fast path matches its output statistics, and
``benchmarks/camera_fps.py`` times both. Not for per-frame use (24-62 ms per 640x480 frame).

It lives in the package, not under tests/, because ``benchmarks/camera_fps.py`` times the
frame-rate path against it and a user changing a stage can check a variant against it.
"""

from __future__ import annotations

import numpy as np

from uasnav.image_effects.stages import (
    ChannelOrder,
    ImageMotion,
    U8Image,
    _check_image,
    _rgb_index,
    add_rain,
    add_sensor_noise,
    add_snowfall,
    apply_defocus,
    apply_exposure,
    apply_haze,
    apply_motion_blur,
    apply_rolling_shutter,
    apply_sharpening,
    apply_vignetting,
    apply_white_balance,
    effective_motion,
    jpeg_roundtrip,
    needs_linear_stages,
    to_linear,
    to_uint8,
)
from uasnav.perturbation import ImageEffects


def apply_image_effects_reference(
    image: U8Image,
    effects: ImageEffects,
    rng: np.random.Generator,
    *,
    motion: ImageMotion | None = None,
    readout_motion: ImageMotion | None = None,
    order: ChannelOrder = "bgr",
) -> U8Image:
    """Same contract as :func:`uasnav.image_effects.apply_image_effects`, stage by stage."""
    _check_image(image)
    _rgb_index(order)
    if readout_motion is not None and effects.rolling_shutter_s > 0:
        image = apply_rolling_shutter(image, readout_motion)
    blur_motion = effective_motion(image, effects, motion)
    out = image
    if needs_linear_stages(effects, blur_motion):
        linear = to_linear(image)
        linear = apply_haze(linear, effects.haze, order=order)
        linear = add_rain(linear, effects.rain, rng)
        linear = add_snowfall(linear, effects.snowfall, rng)
        linear = apply_defocus(linear, effects.blur_px)
        if blur_motion is not None:
            linear = apply_motion_blur(linear, blur_motion)
        linear = apply_vignetting(linear, effects.vignetting)
        linear = apply_exposure(linear, effects.exposure_ev)
        linear = apply_white_balance(linear, effects.white_balance_k, order=order)
        linear = add_sensor_noise(linear, effects.noise_std, rng)
        out = to_uint8(linear, gamma=effects.gamma)
    if effects.sharpen > 0:
        out = apply_sharpening(out, effects.sharpen)
    if effects.jpeg_quality is not None:
        out = jpeg_roundtrip(out, effects.jpeg_quality)
    return out


__all__ = ["apply_image_effects_reference"]
