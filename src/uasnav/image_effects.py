"""The image-space half of a :class:`~uasnav.perturbation.Perturbation`, applied to each frame.

Pure functions of (image, parameters, ``numpy.random.Generator``); no PyBullet, so the vision
benchmark applies exactly what the simulator applies. Images are ``uint8 [H, W, 3]``; functions
that care about channel order take ``order="bgr"`` (camera frames, OpenCV) or ``"rgb"``.

:func:`apply_image_effects` runs the stages in the order light meets them — which is why it
differs from the field order of :class:`~uasnav.perturbation.ImageEffects` — working on linear
intensities (sRGB decoded with gamma 2.2) in float32:

1. atmosphere: haze (airlight blend), falling rain streaks, snowflakes;
2. optics: defocus blur, motion blur (from body rates, velocity and exposure time), vignetting;
3. sensor: exposure (a gain of 2**EV), white balance error, Gaussian noise, clipping;
4. processing: encoding gamma (``gamma`` > 1 brightens mid-tones), 8-bit quantisation, JPEG.

Every stage is skipped when its parameter is neutral, so the identity spec returns the input
unchanged, bit for bit.
"""

from __future__ import annotations

import functools
import math
import threading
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


def apply_defocus(linear: F32Image, sigma_px: float) -> F32Image:
    """Gaussian defocus blur of standard deviation ``sigma_px``."""
    if sigma_px <= 0:
        return linear
    return np.asarray(
        cv2.GaussianBlur(linear, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT), dtype=np.float32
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


# --- the frame-rate pipeline ------------------------------------------------------------------------
#
# Same physics and stage order as the reference composition (``uasnav.image_effects_reference``),
# fewer passes over the frame, and no per-pixel random draws:
#
# * the per-channel affine stages (haze when no particles lie in front of it, vignetting,
#   exposure, white balance) are folded into one gain map and one offset, computed once per
#   (frame size, parameters) and applied in two cv2 passes; haze commutes with the blurs because
#   their kernels sum to 1;
# * sensor noise is a random crop (offset and sign drawn from ``rng``) of a standard-normal field
#   of twice the frame size, drawn once per frame size from a fixed seed: each frame's noise is
#   white with the requested std and changes from frame to frame, at the cost of one pass;
# * falling rain and snow are random crops (and mirror images) of a few particle layers of twice
#   the frame size, drawn once per frame size and density from a fixed seed;
# * the encoding gamma is one ``cv2.pow`` and a saturating, rounding 8-bit conversion instead of
#   a 4096-entry gather.
#
# tests/sim/test_image_effects_fast.py checks the output statistics against the reference.

_NOISE_FIELD_SEED = 0x5EED_F1E1D


@functools.lru_cache(maxsize=4)
def _noise_field(height_px: int, width_px: int) -> F32Image:
    """float32 [2H, 2W*3] standard-normal field, one per frame size (read-only, shared)."""
    rng = np.random.default_rng(np.random.SeedSequence(_NOISE_FIELD_SEED))
    field = rng.standard_normal((2 * height_px, 2 * width_px * 3), dtype=np.float32)
    field.setflags(write=False)
    return field


def _noise_crop(height_px: int, width_px: int, rng: np.random.Generator) -> tuple[F32Image, float]:
    """A [H, W, 3] view of the noise field at a random element offset, and a random sign."""
    field = _noise_field(height_px, width_px)
    row = int(rng.integers(0, field.shape[0] - height_px + 1))
    col = int(rng.integers(0, field.shape[1] - 3 * width_px + 1))  # any element: channels rotate too
    sign = 1.0 if rng.random() < 0.5 else -1.0
    crop = field[row : row + height_px, col : col + 3 * width_px].reshape(height_px, width_px, 3)
    return crop, sign


_PARTICLE_BANK_SEED = 0x5EED_0A1
_PARTICLE_BANK_SIZE = 4


@functools.lru_cache(maxsize=4)
def _particle_bank(kind: str, height_px: int, width_px: int, density: float) -> tuple[F32Image, ...]:
    """Layers of rain streaks (already times their 0.6 opacity) or snowflakes over twice the frame
    size, drawn once per (kind, frame size, density) from a fixed seed; frames crop them."""
    rng = np.random.default_rng(np.random.SeedSequence([_PARTICLE_BANK_SEED, int(kind == "snow")]))
    shape = (2 * height_px, 2 * width_px)
    layers = []
    for _ in range(_PARTICLE_BANK_SIZE):
        if kind == "rain":
            count = round(density * 0.002 * shape[0] * shape[1])
            layer = _streak_layer(shape, count, rng, frame_height_px=height_px) * np.float32(0.6)
        else:
            layer = _snow_layer(shape, density, rng)
        layer.setflags(write=False)
        layers.append(layer)
    return tuple(layers)


def _particle_crop(
    kind: str, height_px: int, width_px: int, density: float, rng: np.random.Generator, out: F32Image
) -> F32Image:
    """A frame's particle layer: one bank layer, a random crop, mirrored left-right half the time."""
    bank = _particle_bank(kind, height_px, width_px, density)
    layer = bank[int(rng.integers(0, len(bank)))]
    row = int(rng.integers(0, height_px + 1))
    col = int(rng.integers(0, width_px + 1))
    crop = layer[row : row + height_px, col : col + width_px]
    np.copyto(out, crop[:, ::-1] if rng.random() < 0.5 else crop)
    return out


class _AffinePlan(NamedTuple):
    gain: F32Image | tuple[float, float, float, float]  # [H, W, 3] map, or a per-channel scalar
    offset: F32Image | tuple[float, float, float, float] | None


@functools.lru_cache(maxsize=16)
def _affine_plan(
    height_px: int,
    width_px: int,
    haze: float,
    vignetting: float,
    exposure_ev: float,
    white_balance_k: float,
    order: ChannelOrder,
) -> _AffinePlan:
    """``out = lin * gain + offset``: haze (``haze`` > 0 only when folded here), vignetting, exposure, white balance."""
    index = list(_rgb_index(order))
    channel = np.float32(2.0**exposure_ev) * np.ones(3, dtype=np.float32)
    if abs(white_balance_k - NEUTRAL_WHITE_BALANCE_K) >= 1e-9:
        gains_rgb = white_balance_gains(white_balance_k)
        channel = channel * np.array([gains_rgb[i] for i in index], dtype=np.float32)
    airlight = np.array(HAZE_AIRLIGHT_RGB, dtype=np.float32)[index] * np.float32(haze)
    gain_c = channel * np.float32(1.0 - haze)
    offset_c = channel * airlight
    if vignetting > 0:
        vignette = vignetting_gain(height_px, width_px, vignetting)
        gain_map = np.ascontiguousarray(vignette * gain_c[None, None, :], dtype=np.float32)
        gain_map.setflags(write=False)
        offset_map: F32Image | None = None
        if haze > 0:
            offset_map = np.ascontiguousarray(vignette * offset_c[None, None, :], dtype=np.float32)
            offset_map.setflags(write=False)
        return _AffinePlan(gain_map, offset_map)
    scalar_gain = (float(gain_c[0]), float(gain_c[1]), float(gain_c[2]), 0.0)
    scalar_offset = (float(offset_c[0]), float(offset_c[1]), float(offset_c[2]), 0.0) if haze > 0 else None
    return _AffinePlan(scalar_gain, scalar_offset)


@functools.lru_cache(maxsize=16)
def _decode_affine_lut(
    haze: float, exposure_ev: float, white_balance_k: float, order: ChannelOrder
) -> F32Image:
    """float32 [256, 1, 3] look-up: sRGB level -> linear light times the channel gain, plus the haze offset."""
    gain, offset = _affine_plan(1, 1, haze, 0.0, exposure_ev, white_balance_k, order)
    assert isinstance(gain, tuple)
    lut = _DECODE_LUT[:, None, None] * np.array(gain[:3], dtype=np.float32)[None, None, :]
    if offset is not None:
        assert isinstance(offset, tuple)
        lut = lut + np.array(offset[:3], dtype=np.float32)[None, None, :]
    lut = np.ascontiguousarray(lut, dtype=np.float32)
    lut.setflags(write=False)
    return lut


def _apply_affine(linear: F32Image, plan: _AffinePlan) -> F32Image:
    """``linear * gain + offset`` in place."""
    gain, offset = plan
    if not (isinstance(gain, tuple) and gain[:3] == (1.0, 1.0, 1.0)):
        cv2.multiply(linear, gain, dst=linear)
    if offset is not None:
        cv2.add(linear, offset, dst=linear)
    return linear


@functools.lru_cache(maxsize=4)
def _constant_frame(height_px: int, width_px: int, value: float) -> F32Image:
    frame = np.full((height_px, width_px, 3), value, dtype=np.float32)
    frame.setflags(write=False)
    return frame


class _Workspace:
    """Work buffers of one frame size, reused from frame to frame.

    A fresh 3.7 MB float32 frame per stage costs its page faults (the allocator hands large
    blocks back to the kernel): measured 3.8 ms instead of 1.3 ms for the four encoding passes.
    """

    def __init__(self, height_px: int, width_px: int) -> None:
        shape = (height_px, width_px, 3)
        self.frames = [np.empty(shape, dtype=np.float32) for _ in range(3)]
        self.index_u8 = np.empty(shape, dtype=np.uint8)
        self.keep = np.empty((height_px, width_px), dtype=np.float32)
        self.layer = np.empty((height_px, width_px), dtype=np.float32)
        self.current = 0

    @property
    def cur(self) -> F32Image:
        return self.frames[self.current]

    def spare(self, n: int = 1) -> F32Image:
        return self.frames[(self.current + n) % 3]

    def advance(self) -> F32Image:
        """Make the first spare frame current (after a stage wrote its result there)."""
        self.current = (self.current + 1) % 3
        return self.cur


_WORKSPACES = threading.local()  # per thread: cameras may render on the simulator's thread


def _workspace(height_px: int, width_px: int) -> _Workspace:
    spaces: dict[tuple[int, int], _Workspace] | None = getattr(_WORKSPACES, "by_shape", None)
    if spaces is None:
        spaces = _WORKSPACES.by_shape = {}
    key = (height_px, width_px)
    if key not in spaces:
        if len(spaces) >= 2:
            spaces.pop(next(iter(spaces)))
        spaces[key] = _Workspace(height_px, width_px)
    return spaces[key]


def _composite_particles(ws: _Workspace, layer: F32Image, brightness: float) -> None:
    """``cur * (1 - layer) + brightness * layer`` for a single-channel ``layer``: one blend pass."""
    height, width = layer.shape
    np.subtract(np.float32(1.0), layer, out=ws.keep)
    cv2.blendLinear(ws.cur, _constant_frame(height, width, brightness), ws.keep, layer, dst=ws.spare())
    ws.advance()


def _motion_blur_fast(ws: _Workspace, motion: ImageMotion) -> None:
    """:func:`apply_motion_blur` on the workspace, with replicated borders (cheaper than reflected ones)."""
    height, width = ws.cur.shape[:2]
    if motion.shift_px >= 0.5:
        kernel = linear_motion_kernel(motion.shift_x_px, motion.shift_y_px)
        cv2.filter2D(ws.cur, -1, kernel, dst=ws.spare(), borderType=cv2.BORDER_REPLICATE)
        ws.advance()
    cx, cy = motion.center_px
    radius = max(math.hypot(x - cx, y - cy) for x in (0, width - 1) for y in (0, height - 1))
    arc_px = radius * abs(motion.rotation_rad)
    if arc_px >= 0.5:
        samples = min(_MAX_MOTION_SAMPLES, max(2, math.ceil(arc_px)))
        acc, scratch = ws.spare(1), ws.spare(2)
        for k, angle in enumerate(np.linspace(-0.5, 0.5, samples) * motion.rotation_rad):
            m = cv2.getRotationMatrix2D((cx, cy), math.degrees(float(angle)), 1.0)
            target = acc if k == 0 else scratch
            cv2.warpAffine(
                ws.cur,
                m,
                (width, height),
                dst=target,
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REPLICATE,
            )
            if k > 0:
                cv2.add(acc, scratch, dst=acc)
        acc *= np.float32(1.0 / samples)  # (a bare float would be cv2.Scalar(s, 0, 0, 0): first channel only)
        ws.advance()


@functools.lru_cache(maxsize=16)
def _encode_lut_sqrt8(gamma: float) -> U8Image:
    # Indexed by round(255 * sqrt(linear)): uint8 output of level k is 255 * (k / 255) ** (2 / (2.2 gamma)).
    levels = np.arange(256, dtype=np.float64) / 255.0
    table = np.round(255.0 * levels ** (2.0 / (_DISPLAY_GAMMA * gamma))).astype(np.uint8)
    table.setflags(write=False)
    return table


# 256 square-root levels reproduce the encoding within one level only while the output curve is
# no steeper than the square root's in the darks (encoding gamma up to ~1.1); steeper ones use pow.
_SQRT8_MAX_GAMMA = 1.1


def _encode_workspace(ws: _Workspace, gamma: float) -> U8Image:
    linear = np.clip(ws.cur, 0.0, 1.0, out=ws.cur)
    if gamma <= _SQRT8_MAX_GAMMA:
        cv2.sqrt(linear, dst=ws.spare())
        cv2.convertScaleAbs(ws.spare(), dst=ws.index_u8, alpha=255.0)
        return np.asarray(cv2.LUT(ws.index_u8, _encode_lut_sqrt8(float(gamma))), dtype=np.uint8)
    cv2.pow(linear, 1.0 / (_DISPLAY_GAMMA * gamma), dst=ws.spare())
    return np.asarray(cv2.convertScaleAbs(ws.spare(), alpha=255.0), dtype=np.uint8)


def encode_fast(linear: F32Image, *, gamma: float = 1.0) -> U8Image:
    """Linear float32 ``[H, W, 3]`` to uint8 with display gamma 2.2 and encoding ``gamma``.

    Up to an encoding gamma of 1.1: ``sqrt`` (it spreads the dark levels, as in :func:`to_uint8`),
    a saturating rounding 8-bit conversion to 256 levels, and a 256-entry look-up applying the
    gamma; above that one ``cv2.pow``. Within one level of :func:`to_uint8`'s 4096-level table
    (tests/sim/test_image_effects_fast.py).
    """
    ws = _workspace(linear.shape[0], linear.shape[1])
    np.copyto(ws.cur, linear)
    return _encode_workspace(ws, gamma)


def apply_image_effects(
    image: U8Image,
    effects: ImageEffects,
    rng: np.random.Generator,
    *,
    motion: ImageMotion | None = None,
    order: ChannelOrder = "bgr",
) -> U8Image:
    """Apply ``effects`` (and motion blur when ``motion`` is given and ``effects.motion_blur``).

    ``image`` is ``uint8 [H, W, 3]`` in ``order``; returns a new array of the same shape and
    order (the input itself when nothing applies). ``rng`` supplies all randomness, so a frame
    is byte-identical for the same generator state. This is the frame-rate implementation (see
    the comment above ``_noise_field``); the plain composition of the stage functions is
    ``uasnav.image_effects_reference.apply_image_effects_reference``.
    """
    _check_image(image)
    _rgb_index(order)
    blur_motion = effective_motion(image, effects, motion)
    out = image
    if needs_linear_stages(effects, blur_motion):
        height, width = image.shape[:2]
        ws = _workspace(height, width)
        particles = effects.rain > 0 or effects.snowfall > 0
        # Without particles, the per-channel gains and the haze offset commute with the blurs
        # (kernels summing to 1): fold them into the decoding look-up, one pass fewer.
        folded = not particles
        lut = (
            _decode_affine_lut(effects.haze, effects.exposure_ev, effects.white_balance_k, order)
            if folded
            else _DECODE_LUT
        )
        cv2.LUT(image, lut, dst=ws.cur)
        if particles and effects.haze > 0:
            # Rain and snow fall in front of the haze: haze the ground first.
            plan = _affine_plan(height, width, effects.haze, 0.0, 0.0, NEUTRAL_WHITE_BALANCE_K, order)
            _apply_affine(ws.cur, plan)
        if effects.rain > 0:
            layer = _particle_crop("rain", height, width, effects.rain, rng, ws.layer)
            _composite_particles(ws, layer, 0.85)
        if effects.snowfall > 0:
            layer = _particle_crop("snow", height, width, effects.snowfall, rng, ws.layer)
            _composite_particles(ws, layer, 0.95)
        if effects.blur_px > 0:
            cv2.GaussianBlur(ws.cur, (0, 0), effects.blur_px, dst=ws.spare(), borderType=cv2.BORDER_REPLICATE)
            ws.advance()
        if blur_motion is not None:
            _motion_blur_fast(ws, blur_motion)
        if folded:
            plan = _affine_plan(height, width, 0.0, effects.vignetting, 0.0, NEUTRAL_WHITE_BALANCE_K, order)
        else:
            plan = _affine_plan(
                height, width, 0.0, effects.vignetting, effects.exposure_ev, effects.white_balance_k, order
            )
        _apply_affine(ws.cur, plan)
        if effects.noise_std > 0:
            noise, sign = _noise_crop(height, width, rng)
            cv2.scaleAdd(noise, sign * effects.noise_std, ws.cur, dst=ws.spare())
            ws.advance()
        out = _encode_workspace(ws, effects.gamma)
    if effects.jpeg_quality is not None:
        out = jpeg_roundtrip(out, effects.jpeg_quality)
    return out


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
