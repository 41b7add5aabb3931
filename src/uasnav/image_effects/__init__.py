"""The image-space half of a :class:`~uasnav.perturbation.Perturbation`, applied to each frame.

Pure functions of (image, parameters, ``numpy.random.Generator``); no PyBullet, so the vision
benchmark applies exactly what the simulator applies. Images are ``uint8 [H, W, 3]``; functions
that care about channel order take ``order="bgr"`` (camera frames, OpenCV) or ``"rgb"``.

:func:`apply_image_effects` runs the stages in the order light meets them — which is why it
differs from the field order of :class:`~uasnav.perturbation.ImageEffects` — working on linear
intensities (sRGB decoded with gamma 2.2) in float32:

0. readout: a rolling shutter reads the rows at different moments of the image motion
   (``readout_motion``: the motion over the sensor's readout time);
1. atmosphere: haze (airlight blend), falling rain streaks, snowflakes;
2. optics: defocus blur, motion blur (from body rates, velocity and exposure time), vignetting;
3. sensor: exposure (a gain of 2**EV), white balance error, Gaussian noise, clipping;
4. processing: encoding gamma (``gamma`` > 1 brightens mid-tones), 8-bit quantisation,
   sharpening, JPEG.

Every stage is skipped when its parameter is neutral, so the identity spec returns the input
unchanged, bit for bit.

Modules: :mod:`~uasnav.image_effects.stages` (one function per stage: the physics),
:mod:`~uasnav.image_effects.frame_rate` (:func:`apply_image_effects`: the same stages in fewer
passes, what every frame goes through) and :mod:`~uasnav.image_effects.reference` (the plain
stage-by-stage composition the frame-rate path is tested and timed against).
"""

from uasnav.image_effects.frame_rate import apply_image_effects, encode_fast
from uasnav.image_effects.stages import (
    HAZE_AIRLIGHT_RGB,
    NEUTRAL_WHITE_BALANCE_K,
    ChannelOrder,
    ImageMotion,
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
    blackbody_rgb,
    effective_motion,
    image_motion_from_rates,
    jpeg_roundtrip,
    linear_motion_kernel,
    needs_linear_stages,
    to_linear,
    to_uint8,
    vignetting_gain,
    white_balance_gains,
)

__all__ = [
    "HAZE_AIRLIGHT_RGB",
    "NEUTRAL_WHITE_BALANCE_K",
    "ChannelOrder",
    "ImageMotion",
    "add_rain",
    "add_sensor_noise",
    "add_snowfall",
    "apply_defocus",
    "apply_exposure",
    "apply_haze",
    "apply_image_effects",
    "apply_motion_blur",
    "apply_rolling_shutter",
    "apply_sharpening",
    "apply_vignetting",
    "apply_white_balance",
    "blackbody_rgb",
    "effective_motion",
    "encode_fast",
    "image_motion_from_rates",
    "jpeg_roundtrip",
    "linear_motion_kernel",
    "needs_linear_stages",
    "to_linear",
    "to_uint8",
    "vignetting_gain",
    "white_balance_gains",
]
