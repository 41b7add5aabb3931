"""The image-effect stages, one function each: the physics of :mod:`uasnav.image_effects`.

Each stage is a pure function on linear-light float32 images (sRGB decoded with display gamma
2.2) or on the 8-bit frame, skipped when its parameter is neutral. In the order light meets them:

0. readout: a rolling shutter reads the rows at different times of the motion (geometric, on
   the rendered frame);
1. atmosphere: haze (airlight blend), falling rain streaks, snowflakes;
2. optics: defocus blur, motion blur (from body rates, velocity and exposure time), vignetting;
3. sensor: exposure (a gain of 2**EV), white balance error, Gaussian noise, clipping;
4. processing: encoding gamma (``gamma`` > 1 brightens mid-tones), 8-bit quantisation,
   sharpening (an unsharp mask), JPEG.

:mod:`uasnav.image_effects.reference` composes them one after the other;
:mod:`uasnav.image_effects.frame_rate` computes the same at frame rate.
"""

from __future__ import annotations

import functools
import math
from typing import Literal, NamedTuple

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uasnav.errors import VisionError
from uasnav.perturbation import ImageEffects

U8Image = NDArray[np.uint8]
F32Image = NDArray[np.float32]
ChannelOrder = Literal["bgr", "rgb"]

_DISPLAY_GAMMA = 2.2
_DECODE_LUT = ((np.arange(256, dtype=np.float64) / 255.0) ** _DISPLAY_GAMMA).astype(np.float32)
_MAX_MOTION_SAMPLES = 24
NEUTRAL_WHITE_BALANCE_K = 6500.0
#: Airlight colour of haze (linear RGB): slightly blue-white, as scattered skylight.
HAZE_AIRLIGHT_RGB = (0.80, 0.84, 0.90)


class ImageMotion(NamedTuple):
    """How the image moves during one exposure: a shift of the centre and a rotation about it."""

    shift_x_px: float  # towards the image right
    shift_y_px: float  # towards the image bottom
    rotation_rad: float  # counter-clockwise seen on the image (x right, y down)
    center_px: tuple[float, float] = (0.0, 0.0)  # (col, row) the rotation is about

    @property
    def shift_px(self) -> float:
        return math.hypot(self.shift_x_px, self.shift_y_px)


def image_motion_from_rates(
    angular_velocity_cam_rad_s: ArrayLike,
    focal_px: float,
    exposure_time_s: float,
    *,
    velocity_cam_m_s: ArrayLike = (0.0, 0.0, 0.0),
    depth_m: float = math.inf,
    center_px: tuple[float, float] = (0.0, 0.0),
) -> ImageMotion:
    """Image motion of the scene at the image centre over an exposure.

    Camera axes are OpenCV's (x right, y down, z optical axis); ``angular_velocity_cam_rad_s``
    and ``velocity_cam_m_s`` are the camera's own rates/velocity in those axes, shape ``[3]``.
    A static point straight ahead at depth Z moves at ``u' = f (-w_y - v_x / Z)``,
    ``v' = f (w_x - v_y / Z)``, so the blur is ``focal_px * rate * exposure`` pixels; a roll about
    the optical axis rotates the image by ``-w_z * exposure``.
    """
    w = np.asarray(angular_velocity_cam_rad_s, dtype=np.float64).reshape(3)
    v = np.asarray(velocity_cam_m_s, dtype=np.float64).reshape(3)
    if exposure_time_s < 0 or not math.isfinite(exposure_time_s):
        raise VisionError(f"exposure_time_s must be >= 0, got {exposure_time_s!r}")
    if focal_px <= 0:
        raise VisionError(f"focal_px must be positive, got {focal_px!r}")
    inv_depth = 0.0 if not math.isfinite(depth_m) or depth_m <= 0 else 1.0 / depth_m
    shift_x = focal_px * (-w[1] - v[0] * inv_depth) * exposure_time_s
    shift_y = focal_px * (w[0] - v[1] * inv_depth) * exposure_time_s
    return ImageMotion(float(shift_x), float(shift_y), float(-w[2] * exposure_time_s), center_px)


# --- linear-light helpers -------------------------------------------------------------------------


def to_linear(image: U8Image) -> F32Image:
    """sRGB-ish uint8 to linear float32 in [0, 1] (display gamma 2.2)."""
    return np.asarray(cv2.LUT(image, _DECODE_LUT), dtype=np.float32)


_ENCODE_LEVELS = 4096


@functools.lru_cache(maxsize=16)
def _encode_lut(gamma: float) -> U8Image:
    # Indexed by sqrt(linear): gamma 2.2 is steep in the darks, where sqrt spreads the levels,
    # so 4096 entries reproduce every uint8 value exactly.
    levels = (np.arange(_ENCODE_LEVELS, dtype=np.float64) / (_ENCODE_LEVELS - 1)) ** 2
    return np.round(255.0 * levels ** (1.0 / (_DISPLAY_GAMMA * gamma))).astype(np.uint8)


def to_uint8(linear: F32Image, *, gamma: float = 1.0) -> U8Image:
    """Linear float32 to uint8 with display gamma 2.2 and an extra encoding ``gamma``.

    Saturates outside [0, 1]; the uint8 -> linear -> uint8 round trip is exact.
    """
    root = cv2.sqrt(np.clip(linear, 0.0, 1.0))
    index = (root * np.float32(_ENCODE_LEVELS - 1) + np.float32(0.5)).astype(np.uint16)
    return _encode_lut(float(gamma))[index]


def _check_image(image: object) -> None:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        got = f"{image.dtype} {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
        raise VisionError(f"image effects need a uint8 [H, W, 3] image, got {got}")


def _rgb_index(order: ChannelOrder) -> tuple[int, int, int]:
    if order == "rgb":
        return 0, 1, 2
    if order == "bgr":
        return 2, 1, 0
    raise VisionError(f"channel order must be 'rgb' or 'bgr', got {order!r}")


# --- atmosphere --------------------------------------------------------------------------------


def apply_haze(linear: F32Image, haze: float, *, order: ChannelOrder = "bgr") -> F32Image:
    """Koschmieder blend ``I = J t + A (1 - t)`` with transmission ``t = 1 - haze`` (nadir: one depth)."""
    if haze <= 0:
        return linear
    airlight = np.array(HAZE_AIRLIGHT_RGB, dtype=np.float32)[list(_rgb_index(order))]
    return linear * np.float32(1.0 - haze) + airlight * np.float32(haze)


def _streak_layer(
    shape: tuple[int, int], count: int, rng: np.random.Generator, *, frame_height_px: int | None = None
) -> F32Image:
    """Rain streaks on a ``shape`` layer; their length is a fraction of ``frame_height_px`` (default: the layer's)."""
    height, width = shape
    layer = np.zeros((height, width), dtype=np.float32)
    if count == 0:
        return layer
    x0 = rng.uniform(0, width, count)
    y0 = rng.uniform(0, height, count)
    length = rng.uniform(0.02, 0.06, count) * (frame_height_px or height)
    # Rain falls roughly along one direction per frame (wind), with a little spread per drop.
    base_angle = rng.uniform(-0.35, 0.35)
    angle = base_angle + rng.normal(0.0, 0.05, count)
    intensity = rng.uniform(0.3, 0.8, count)
    x1 = x0 + length * np.sin(angle)
    y1 = y0 + length * np.cos(angle)
    for i in range(count):
        cv2.line(
            layer,
            (round(x0[i]), round(y0[i])),
            (round(x1[i]), round(y1[i])),
            float(intensity[i]),
            1,
            cv2.LINE_AA,
        )
    return np.asarray(cv2.GaussianBlur(layer, (0, 0), 0.6), dtype=np.float32)


def add_rain(linear: F32Image, density: float, rng: np.random.Generator) -> F32Image:
    """Falling rain: bright thin streaks (``density`` 1 = about 0.002 streaks per pixel)."""
    if density <= 0:
        return linear
    height, width = linear.shape[:2]
    count = round(density * 0.002 * height * width)
    layer = _streak_layer((height, width), count, rng)[:, :, None] * np.float32(0.6)
    return linear * (1.0 - layer) + np.float32(0.85) * layer


def add_snowfall(linear: F32Image, density: float, rng: np.random.Generator) -> F32Image:
    """Falling snow: soft white flakes of 1-4 px radius (``density`` 1 = 0.004 flakes per pixel)."""
    if density <= 0:
        return linear
    flakes = _snow_layer(linear.shape[:2], density, rng)[:, :, None]
    return linear * (1.0 - flakes) + np.float32(0.95) * flakes


def _snow_layer(shape: tuple[int, int], density: float, rng: np.random.Generator) -> F32Image:
    height, width = shape
    count = round(density * 0.004 * height * width)
    layer = np.zeros((height, width), dtype=np.float32)
    xs = rng.uniform(0, width, count)
    ys = rng.uniform(0, height, count)
    radii = rng.uniform(0.8, 4.0, count)
    alpha = rng.uniform(0.5, 1.0, count)
    for x, y, r, a in zip(xs, ys, radii, alpha, strict=True):
        cv2.circle(layer, (round(x), round(y)), max(1, round(r)), float(a), -1, cv2.LINE_AA)
    return np.asarray(cv2.GaussianBlur(layer, (0, 0), 0.8), dtype=np.float32)


# --- optics ------------------------------------------------------------------------------------


def defocus_kernel_px(sigma_px: float) -> int:
    """Odd kernel width of the defocus blur: the Gaussian cut at the first whole pixel at or beyond 2.5 sigma.

    OpenCV's default for float images reaches 4 sigma. This cut leaves out at most 1.25 % of the
    weight per axis (renormalised; 0.8 % at the sensor preset's 1.5 px, where it is 9 taps, not
    13: x0.90 of that preset's frame-rate effects, ``benchmarks/defocus_kernel_ab.py``), and never
    fewer than 3 taps, so a fraction of a pixel still blurs.
    """
    return 2 * max(1, math.ceil(2.5 * sigma_px)) + 1


def apply_defocus(linear: F32Image, sigma_px: float) -> F32Image:
    """Gaussian defocus blur of standard deviation ``sigma_px``."""
    if sigma_px <= 0:
        return linear
    size = defocus_kernel_px(sigma_px)
    return np.asarray(
        cv2.GaussianBlur(linear, (size, size), sigma_px, borderType=cv2.BORDER_REFLECT), dtype=np.float32
    )


def linear_motion_kernel(shift_x_px: float, shift_y_px: float) -> F32Image:
    """Box kernel along the segment from ``-shift/2`` to ``+shift/2``, sub-pixel, sums to 1.

    Shape ``[k, k]`` with ``k`` odd and large enough to hold the segment.
    """
    length = math.hypot(shift_x_px, shift_y_px)
    half = math.ceil(length / 2.0) + 1
    size = 2 * half + 1
    kernel = np.zeros((size, size), dtype=np.float64)
    samples = max(2, math.ceil(length * 4))
    for t in np.linspace(-0.5, 0.5, samples):
        x = half + t * shift_x_px
        y = half + t * shift_y_px
        # Bilinear splat keeps sub-pixel lengths exact on average.
        x0, y0 = math.floor(x), math.floor(y)
        fx, fy = x - x0, y - y0
        kernel[y0, x0] += (1 - fx) * (1 - fy)
        kernel[y0, x0 + 1] += fx * (1 - fy)
        kernel[y0 + 1, x0] += (1 - fx) * fy
        kernel[y0 + 1, x0 + 1] += fx * fy
    return (kernel / kernel.sum()).astype(np.float32)


def apply_motion_blur(linear: F32Image, motion: ImageMotion) -> F32Image:
    """Average of the image over the exposure: a shift along ``motion`` plus a rotation about its centre.

    Shifts below half a pixel and rotations that move the image corners by less than half a
    pixel are skipped.
    """
    height, width = linear.shape[:2]
    out = linear
    if motion.shift_px >= 0.5:
        kernel = linear_motion_kernel(motion.shift_x_px, motion.shift_y_px)
        out = np.asarray(cv2.filter2D(out, -1, kernel, borderType=cv2.BORDER_REFLECT), dtype=np.float32)
    cx, cy = motion.center_px
    radius = max(math.hypot(x - cx, y - cy) for x in (0, width - 1) for y in (0, height - 1))
    arc_px = radius * abs(motion.rotation_rad)
    if arc_px >= 0.5:
        samples = min(_MAX_MOTION_SAMPLES, max(2, math.ceil(arc_px)))
        acc = np.zeros_like(out)
        for angle in np.linspace(-0.5, 0.5, samples) * motion.rotation_rad:
            # cv2 angles are degrees, counter-clockwise on screen for y down; ours too.
            m = cv2.getRotationMatrix2D((cx, cy), math.degrees(float(angle)), 1.0)
            acc += cv2.warpAffine(
                out, m, (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
            )
        out = acc / np.float32(samples)
    return out


@functools.lru_cache(maxsize=4)
def _pixel_grid(height_px: int, width_px: int) -> tuple[F32Image, F32Image, F32Image]:
    """(x, y, row time in -0.5..0.5) float32 [H, W] of every pixel (cached, read-only)."""
    yy, xx = np.mgrid[0:height_px, 0:width_px].astype(np.float32)
    tau = (yy - np.float32((height_px - 1) / 2.0)) / np.float32(max(1, height_px - 1))
    for array in (xx, yy, tau):
        array.setflags(write=False)
    return xx, yy, tau


def apply_rolling_shutter(image: U8Image, readout: ImageMotion) -> U8Image:
    """The frame of a sensor read out row by row while the image moves by ``readout`` (top to bottom).

    ``readout`` is the image motion over the readout time (``image_motion_from_rates`` with the
    readout as the exposure). Row ``y`` is read at ``tau = y / (H - 1) - 0.5`` of it, when the
    scene the global-shutter frame shows at ``q`` stood at ``c + R(theta tau) (q - c) + s tau``:
    each output pixel samples the global-shutter frame there (skewed lines when translating,
    bent ones when yawing). Skipped when nothing moves by a quarter pixel.
    """
    height, width = image.shape[:2]
    cx, cy = readout.center_px
    radius = math.hypot(max(cx, width - 1 - cx), max(cy, height - 1 - cy))
    if 0.5 * (readout.shift_px + abs(readout.rotation_rad) * radius) < 0.25:
        return image
    xx, yy, tau = _pixel_grid(height, width)
    angle = tau * np.float32(readout.rotation_rad)
    cos_a, sin_a = np.cos(angle), np.sin(angle)
    dx, dy = xx - np.float32(cx), yy - np.float32(cy)
    map_x = np.float32(cx) + dx * cos_a - dy * sin_a - np.float32(readout.shift_x_px) * tau
    map_y = np.float32(cy) + dx * sin_a + dy * cos_a - np.float32(readout.shift_y_px) * tau
    return np.asarray(
        cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT), dtype=np.uint8
    )


@functools.lru_cache(maxsize=8)
def vignetting_gain(height_px: int, width_px: int, strength: float) -> F32Image:
    """Radial gain ``[H, W, 1]``: 1 at the centre, falling with radius squared to ``1 - strength`` in the corners."""
    yy, xx = np.mgrid[0:height_px, 0:width_px].astype(np.float32)
    cx, cy = (width_px - 1) / 2.0, (height_px - 1) / 2.0
    r2 = ((xx - cx) ** 2 + (yy - cy) ** 2) / np.float32(cx * cx + cy * cy)
    gain = (1.0 - np.float32(strength) * r2)[:, :, None].astype(np.float32)
    gain.setflags(write=False)  # cached and shared
    return gain


def apply_vignetting(linear: F32Image, strength: float) -> F32Image:
    if strength <= 0:
        return linear
    return linear * vignetting_gain(linear.shape[0], linear.shape[1], strength)


# --- sensor ------------------------------------------------------------------------------------


def blackbody_rgb(temperature_k: float) -> tuple[float, float, float]:
    """Approximate linear RGB of a blackbody (normalised so the max channel is 1), 1000-40000 K.

    A fit to the CIE 1964 blackbody colours (Tanner Helland's published curve fit), in display
    space, decoded to linear.
    """
    t = min(max(temperature_k, 1000.0), 40000.0) / 100.0
    red = 255.0 if t <= 66 else 329.698727446 * (t - 60) ** -0.1332047592
    green = (
        99.4708025861 * math.log(t) - 161.1195681661
        if t <= 66
        else 288.1221695283 * (t - 60) ** -0.0755148492
    )
    if t >= 66:
        blue = 255.0
    elif t <= 19:
        blue = 0.0
    else:
        blue = 138.5177312231 * math.log(t - 10) - 305.0447927307
    rgb = [min(max(c, 0.0), 255.0) / 255.0 for c in (red, green, blue)]
    linear = [c**_DISPLAY_GAMMA for c in rgb]
    peak = max(linear)
    return linear[0] / peak, linear[1] / peak, linear[2] / peak


def white_balance_gains(temperature_k: float) -> tuple[float, float, float]:
    """Per-channel (R, G, B) gains of a camera balanced for 6500 K under ``temperature_k`` light.

    Higher temperatures give a blue cast, lower ones orange; green gain is 1 (luminance kept).
    """
    scene = blackbody_rgb(temperature_k)
    neutral = blackbody_rgb(NEUTRAL_WHITE_BALANCE_K)
    gains = [s / n for s, n in zip(scene, neutral, strict=True)]
    return gains[0] / gains[1], 1.0, gains[2] / gains[1]


def apply_white_balance(linear: F32Image, temperature_k: float, *, order: ChannelOrder = "bgr") -> F32Image:
    if abs(temperature_k - NEUTRAL_WHITE_BALANCE_K) < 1e-9:
        return linear
    gains_rgb = white_balance_gains(temperature_k)
    gains = np.array([gains_rgb[i] for i in _rgb_index(order)], dtype=np.float32)
    return linear * gains


def apply_exposure(linear: F32Image, exposure_ev: float) -> F32Image:
    if exposure_ev == 0:
        return linear
    return linear * np.float32(2.0**exposure_ev)


def add_sensor_noise(linear: F32Image, noise_std: float, rng: np.random.Generator) -> F32Image:
    """Additive Gaussian noise, ``noise_std`` as a fraction of full scale (per pixel and channel)."""
    if noise_std <= 0:
        return linear
    noise = rng.standard_normal(linear.shape, dtype=np.float32) * np.float32(noise_std)
    return linear + noise


# --- processing --------------------------------------------------------------------------------


def apply_sharpening(image: U8Image, amount: float, sigma_px: float = 1.0) -> U8Image:
    """In-camera sharpening: an unsharp mask, ``image + amount (image - blur(image))``, on the 8-bit frame."""
    if amount <= 0:
        return image
    blurred = cv2.GaussianBlur(image, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT)
    return np.asarray(cv2.addWeighted(image, 1.0 + amount, blurred, -amount, 0.0), dtype=np.uint8)


def jpeg_roundtrip(image: U8Image, quality: int) -> U8Image:
    """Encode as JPEG at ``quality`` (5-100) and decode again (channel order is kept)."""
    if not 1 <= quality <= 100:
        raise VisionError(f"JPEG quality must be in [1, 100], got {quality!r}")
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise VisionError(f"JPEG encoding failed for an image of shape {image.shape}")
    decoded = cv2.imdecode(data, cv2.IMREAD_COLOR)
    return np.asarray(decoded, dtype=np.uint8)


def effective_motion(image: U8Image, effects: ImageEffects, motion: ImageMotion | None) -> ImageMotion | None:
    """``motion`` when it blurs this image by at least half a pixel and ``effects`` asks for it, else None."""
    if motion is None or not effects.motion_blur:
        return None
    if (
        motion.shift_px >= 0.5
        or abs(motion.rotation_rad) * math.hypot(image.shape[0], image.shape[1]) / 2 >= 0.5
    ):
        return motion
    return None


def needs_linear_stages(effects: ImageEffects, blur_motion: ImageMotion | None) -> bool:
    """Whether any stage before the JPEG round trip changes the image."""
    return not (
        effects.haze == 0
        and effects.rain == 0
        and effects.snowfall == 0
        and effects.blur_px == 0
        and blur_motion is None
        and effects.vignetting == 0
        and effects.exposure_ev == 0
        and effects.white_balance_k == NEUTRAL_WHITE_BALANCE_K
        and effects.noise_std == 0
        and effects.gamma == 1.0
    )
