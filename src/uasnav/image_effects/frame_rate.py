"""The image effects at frame rate: the stages of :mod:`uasnav.image_effects.stages` in fewer passes.

:func:`apply_image_effects` is what the simulator's camera and the vision benchmark call: the
same physics and stage order as the plain composition (:mod:`uasnav.image_effects.reference`),
byte-identical for a generator state, and within the encoding's one level of it (or, for the
random stages, within its own seed-to-seed spread: tests/sim/test_image_effects_fast.py).
"""

from __future__ import annotations

import functools
import math
import threading
from typing import NamedTuple

import cv2
import numpy as np

from uasnav.image_effects.stages import (
    _DECODE_LUT,
    _DISPLAY_GAMMA,
    _MAX_MOTION_SAMPLES,
    HAZE_AIRLIGHT_RGB,
    NEUTRAL_WHITE_BALANCE_K,
    ChannelOrder,
    F32Image,
    ImageMotion,
    U8Image,
    _check_image,
    _rgb_index,
    _snow_layer,
    _streak_layer,
    apply_rolling_shutter,
    apply_sharpening,
    defocus_kernel_px,
    effective_motion,
    jpeg_roundtrip,
    linear_motion_kernel,
    needs_linear_stages,
    vignetting_gain,
    white_balance_gains,
)
from uasnav.perturbation import ImageEffects

# --- the frame-rate pipeline ------------------------------------------------------------------------
#
# Same physics and stage order as the reference composition (:mod:`uasnav.image_effects.reference`),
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
    scale: float = 1.0,
) -> _AffinePlan:
    """``out = lin * gain + offset``: haze (``haze`` > 0 only when folded here), vignetting, exposure,
    white balance, times ``scale`` (the ``1 / N`` of a motion blur's sum of ``N`` warps, folded here)."""
    index = list(_rgb_index(order))
    channel = np.float32(scale * 2.0**exposure_ev) * np.ones(3, dtype=np.float32)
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
    haze: float, exposure_ev: float, white_balance_k: float, order: ChannelOrder, scale: float = 1.0
) -> F32Image:
    """float32 [256, 1, 3] look-up: sRGB level -> linear light times the channel gain, plus the haze offset."""
    gain, offset = _affine_plan(1, 1, haze, 0.0, exposure_ev, white_balance_k, order, scale)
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


def _roll_samples(motion: ImageMotion, width_px: int, height_px: int) -> int:
    """How many rotated copies :func:`apply_motion_blur` averages for ``motion``'s roll (0: none)."""
    cx, cy = motion.center_px
    radius = max(math.hypot(x - cx, y - cy) for x in (0, width_px - 1) for y in (0, height_px - 1))
    arc_px = radius * abs(motion.rotation_rad)
    return 0 if arc_px < 0.5 else min(_MAX_MOTION_SAMPLES, max(2, math.ceil(arc_px)))


def _motion_blur_fast(ws: _Workspace, motion: ImageMotion, roll_samples: int) -> None:
    """:func:`apply_motion_blur` on the workspace, with replicated borders (cheaper than reflected ones).

    The roll's ``roll_samples`` rotated copies are summed, not averaged: the caller folds the
    ``1 / roll_samples`` into a gain it applies anyway (the decoding look-up or the sensor gains).
    """
    height, width = ws.cur.shape[:2]
    if motion.shift_px >= 0.5:
        kernel = linear_motion_kernel(motion.shift_x_px, motion.shift_y_px)
        cv2.filter2D(ws.cur, -1, kernel, dst=ws.spare(), borderType=cv2.BORDER_REPLICATE)
        ws.advance()
    if roll_samples:
        acc, scratch = ws.spare(1), ws.spare(2)
        for k, angle in enumerate(np.linspace(-0.5, 0.5, roll_samples) * motion.rotation_rad):
            # cv2 angles are degrees, counter-clockwise on screen for y down; ours too.
            m = cv2.getRotationMatrix2D(motion.center_px, math.degrees(float(angle)), 1.0)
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
    """The current frame encoded to uint8. Light above 1 saturates in the 8-bit conversion; light
    below 0 is clipped first (square roots and powers of it would be NaN). Not only sensor noise
    makes it: OpenCV filters large kernels (a long motion smear) through the DFT, whose rounding
    leaves tiny negatives on black."""
    linear = cv2.max(ws.cur, 0.0, dst=ws.cur)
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
    readout_motion: ImageMotion | None = None,
    order: ChannelOrder = "bgr",
) -> U8Image:
    """Apply ``effects`` (and motion blur when ``motion`` is given and ``effects.motion_blur``).

    ``image`` is ``uint8 [H, W, 3]`` in ``order``; returns a new array of the same shape and
    order (the input itself when nothing applies). ``rng`` supplies all randomness, so a frame
    is byte-identical for the same generator state. This is the frame-rate implementation (see
    the comment above ``_noise_field``); the plain composition of the stage functions is
    ``uasnav.image_effects.reference.apply_image_effects_reference``.
    """
    _check_image(image)
    _rgb_index(order)
    if readout_motion is not None and effects.rolling_shutter_s > 0:
        image = apply_rolling_shutter(image, readout_motion)
    blur_motion = effective_motion(image, effects, motion)
    out = image
    if needs_linear_stages(effects, blur_motion):
        height, width = image.shape[:2]
        ws = _workspace(height, width)
        roll = _roll_samples(blur_motion, width, height) if blur_motion is not None else 0
        scale = 1.0 / roll if roll else 1.0  # the roll blur sums its copies: average them here
        particles = effects.rain > 0 or effects.snowfall > 0
        # Haze comes first (it lies between the ground and any rain or snow): its gain and
        # offset go into the decoding look-up. Without particles the per-channel sensor gains
        # and the roll's 1 / N commute with the blurs (kernels summing to 1) and go there too;
        # with particles they wait for the gain pass after the optics.
        if particles:
            lut = _decode_affine_lut(effects.haze, 0.0, NEUTRAL_WHITE_BALANCE_K, order)
            post = _affine_plan(
                height,
                width,
                0.0,
                effects.vignetting,
                effects.exposure_ev,
                effects.white_balance_k,
                order,
                scale,
            )
        else:
            lut = _decode_affine_lut(effects.haze, effects.exposure_ev, effects.white_balance_k, order, scale)
            post = _affine_plan(height, width, 0.0, effects.vignetting, 0.0, NEUTRAL_WHITE_BALANCE_K, order)
        cv2.LUT(image, lut, dst=ws.cur)
        if effects.rain > 0:
            layer = _particle_crop("rain", height, width, effects.rain, rng, ws.layer)
            _composite_particles(ws, layer, 0.85)
        if effects.snowfall > 0:
            layer = _particle_crop("snow", height, width, effects.snowfall, rng, ws.layer)
            _composite_particles(ws, layer, 0.95)
        if effects.blur_px > 0:
            size = defocus_kernel_px(effects.blur_px)
            cv2.GaussianBlur(
                ws.cur, (size, size), effects.blur_px, dst=ws.spare(), borderType=cv2.BORDER_REPLICATE
            )
            ws.advance()
        if blur_motion is not None:
            _motion_blur_fast(ws, blur_motion, roll)
        _apply_affine(ws.cur, post)
        if effects.noise_std > 0:
            noise, sign = _noise_crop(height, width, rng)
            cv2.scaleAdd(noise, sign * effects.noise_std, ws.cur, dst=ws.spare())
            ws.advance()
        out = _encode_workspace(ws, effects.gamma)
    if effects.sharpen > 0:
        out = apply_sharpening(out, effects.sharpen)
    if effects.jpeg_quality is not None:
        out = jpeg_roundtrip(out, effects.jpeg_quality)
    return out


__all__ = ["apply_image_effects", "encode_fast"]
