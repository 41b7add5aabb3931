"""Dense correlation of a robust image representation, with the navigator's priors.

With the compass heading and the altimeter's ground sample distance, rotation and scale between
a live frame and a north-up reference tile are known; only the translation is left, and it can
be searched exhaustively — every shift at once, by FFT cross-correlation — instead of being
voted for by local features that years of change have made unlike each other.

The representation is the doubled-angle gradient orientation field: for the gradient
``g = (gx, gy)`` of the smoothed image, ``|g|^p * (cos 2θ, sin 2θ)``. Its correlation measures
how well edge *directions* line up, ignoring contrast polarity (snow turns a dark lawn bright
beside the same path; a field that was darker than its neighbour one year is lighter the next)
and, for ``p < 1``, compressing edge strength (radiometry changes between cameras and years).
Field boundaries, roads, shelterbelts and house outlines survive the years; crop texture and
brightness do not.

Everything is computed at ``analysis_width_px`` pixels across the tile footprint, and every
length is a fraction of the footprint, so the method means the same on a 0.15 m/px tile and a
5 m/px one. Evidence per candidate is the correlation peak over the best value away from it
(``peak_ratio``): a unique alignment stands out, chance alignments do not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from uasnav.config import FrozenModel


class DenseConfig(FrozenModel):
    """Dense correlation parameters; lengths are fractions of the tile footprint's width."""

    analysis_width_px: int = Field(
        default=256, ge=32, le=2048, description="pixels across the footprint at which fields are correlated"
    )
    smoothing_fraction: float = Field(
        default=1.0 / 256.0,
        gt=0.0,
        le=0.1,
        description="Gaussian sigma before the gradient, x footprint width",
    )
    magnitude_power: float = Field(
        default=0.5, ge=0.0, le=1.0, description="edge strength weight |g|^p (0: direction only)"
    )
    integration_fraction: float = Field(
        default=0.0,
        ge=0.0,
        le=0.1,
        description="structure over texture (issue 21): the doubled-angle field is averaged over this "
        "Gaussian sigma (x footprint width) - the structure tensor - so that only orientations that "
        "persist over a neighbourhood (road edges, roof outlines, long lines) survive; 0: pixel-wise",
    )
    coherence_power: float = Field(
        default=0.0,
        ge=0.0,
        le=8.0,
        description="with integration_fraction: weight of the structure tensor's coherence "
        "((l1 - l2) / (l1 + l2): 1 on a straight edge, 0 on isotropic texture), to this power",
    )
    peak_exclusion_fraction: float = Field(
        default=0.02, gt=0.0, le=0.5, description="radius around the peak excluded from the second peak"
    )
    max_frame_scale: float = Field(
        default=1.3, gt=1.0, le=3.0, description="frames wider than this x the tile are cropped to it"
    )
    border_fraction: float = Field(
        default=0.02, ge=0.0, le=0.2, description="rotated-in frame corners eroded by this, x width"
    )
    search_steps: int = Field(
        default=5,
        ge=1,
        le=15,
        description="hypotheses per axis around the priors' rotation, then scale (1: trust the priors exactly)",
    )
    search_rotation_rad: float = Field(
        default=math.radians(4.0), ge=0.0, le=0.5, description="the outermost rotation hypothesis"
    )
    search_scale: float = Field(
        default=0.06, ge=0.0, le=0.3, description="the outermost scale hypothesis, relative"
    )
    coarse_width_px: int = Field(
        default=128, ge=32, le=1024, description="pixels across the footprint of the hypothesis search"
    )
    field: Literal["orientation", "learned"] = Field(
        default="orientation",
        description="the correlated representation: the doubled-angle gradient orientation, or a field "
        "learned on the simulator's frames (uasnav.vision.learned_field; issue 21's trained candidate)",
    )
    field_weights: str = Field(
        default="dense-field-v1",
        description="with field 'learned': a shipped weights name (uasnav/vision/weights/NAME.npz) or a .npz path",
    )


@dataclass(frozen=True)
class DenseReference:
    """A tile's field spectra at the correlation size, the tile geometry in analysis pixels, and
    the same at the hypothesis search's coarse width (``coarse``)."""

    spectra: tuple[NDArray[np.float32], ...]  # cv2.dft packed (CCS) [N_h, N_w] per channel
    size_px: tuple[int, int]  # (width, height) of the tile in analysis pixels
    analysis_from_tile: float  # analysis pixels per tile pixel
    coarse: DenseReference | None = None


@dataclass(frozen=True)
class DenseFrame:
    """A live frame's field spectra, and ``analysis_from_live`` ([2, 3]) that produced it."""

    spectra: tuple[NDArray[np.float32], ...]
    size_px: tuple[int, int]
    analysis_from_live: NDArray[np.float64]


def orientation_field(gray: NDArray[np.uint8], config: DenseConfig, width_px: int) -> NDArray[np.float32]:
    """``[2, H, W]`` float32: ``|g|^p (cos 2θ, sin 2θ)`` of ``gray`` (``width_px`` = its footprint width)."""
    sigma = max(0.3, config.smoothing_fraction * width_px)
    smooth = cv2.GaussianBlur(gray.astype(np.float32), (0, 0), sigma)
    gx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3)
    squared = gx * gx + gy * gy
    # |g|^2 (cos 2θ, sin 2θ) = (gx^2 - gy^2, 2 gx gy); rescale to |g|^p.
    cos2, sin2 = gx * gx - gy * gy, 2.0 * gx * gy
    if config.integration_fraction > 0.0:
        rho = max(0.5, config.integration_fraction * width_px)
        cos2 = cv2.GaussianBlur(cos2, (0, 0), rho)
        sin2 = cv2.GaussianBlur(sin2, (0, 0), rho)
        trace = cv2.GaussianBlur(squared, (0, 0), rho)
        anisotropy = np.sqrt(cos2 * cos2 + sin2 * sin2) + 1e-6
        # Unit doubled-angle direction x |g|^p (of the neighbourhood) x coherence^q.
        coherence = np.clip(anisotropy / (trace + 1e-6), 0.0, 1.0)
        weight = (np.power(trace + 1e-6, config.magnitude_power / 2.0) / anisotropy).astype(np.float32)
        if config.coherence_power > 0.0:
            weight *= np.power(coherence, config.coherence_power).astype(np.float32)
        return np.stack([cos2 * weight, sin2 * weight]).astype(np.float32)
    weight = np.power(squared + 1e-6, (config.magnitude_power - 2.0) / 2.0, dtype=np.float32)
    return np.stack([cos2 * weight, sin2 * weight]).astype(np.float32)


def image_field(
    gray: NDArray[np.uint8], config: DenseConfig, width_px: int, valid: NDArray[np.bool_] | None = None
) -> NDArray[np.float32]:
    """``[C, H, W]``: the config's field of ``gray`` (``width_px`` = its footprint width), zero
    outside ``valid``. A learned field is centred on the valid pixels (see uasnav.vision.learned_field)."""
    if config.field == "learned":
        from uasnav.vision.learned_field import centred, learned_field, load_field_weights

        weights = load_field_weights(config.field_weights)
        orientation = orientation_field(gray, config, width_px) if weights.uses_orientation else None
        learned = centred(learned_field(gray, weights, orientation), valid)
        if not weights.skip_orientation:
            return learned
        assert orientation is not None
        if valid is not None:
            orientation = orientation * valid[None].astype(np.float32)
        return np.concatenate([orientation, learned]).astype(np.float32)
    field = orientation_field(gray, config, width_px)
    return field if valid is None else field * valid[None].astype(np.float32)


def correlation_size(tile_size_px: tuple[int, int], config: DenseConfig) -> tuple[int, int]:
    """(width, height) of the FFT: a tile plus the largest frame, without circular wrap-around."""
    width, height = tile_size_px
    return (
        cv2.getOptimalDFTSize(width + math.ceil(config.max_frame_scale * width)),
        cv2.getOptimalDFTSize(height + math.ceil(config.max_frame_scale * height)),
    )


def spectrum(channel: NDArray[np.float32], size: tuple[int, int]) -> NDArray[np.float32]:
    """The DFT of a zero-padded channel, in OpenCV's packed (CCS) format: a real spectrum's
    symmetric half, [N_h, N_w] float32, which mulSpectrums and idft take directly."""
    padded = np.zeros((size[1], size[0]), np.float32)
    padded[: channel.shape[0], : channel.shape[1]] = channel
    return cv2.dft(padded)  # type: ignore[return-value]


def dense_reference(tile_gray: NDArray[np.uint8], config: DenseConfig) -> DenseReference:
    """A tile's field at ``analysis_width_px`` across (and ``coarse_width_px``), and its spectra."""
    coarse = None
    if config.search_steps > 1:
        coarse = _reference_at(tile_gray, config, config.coarse_width_px)
    fine = _reference_at(tile_gray, config, config.analysis_width_px)
    return DenseReference(fine.spectra, fine.size_px, fine.analysis_from_tile, coarse)


def dense_chance_reference(tile_gray: NDArray[np.uint8], config: DenseConfig) -> DenseReference:
    """The tile mirrored left-right, at ``analysis_width_px``: correlated with a frame it gives the
    chance level of the peak ratio (no similarity aligns a frame with a mirrored tile)."""
    return _reference_at(np.ascontiguousarray(tile_gray[:, ::-1]), config, config.analysis_width_px)


def _reference_at(
    tile_gray: NDArray[np.uint8], config: DenseConfig, analysis_width_px: int
) -> DenseReference:
    height, width = tile_gray.shape
    factor = analysis_width_px / width
    size = (analysis_width_px, max(8, round(height * factor)))
    small = (
        tile_gray if size == (width, height) else cv2.resize(tile_gray, size, interpolation=cv2.INTER_AREA)
    )
    field = image_field(small, config, size[0])  # type: ignore[arg-type]
    fft_size = correlation_size(size, config)
    return DenseReference(tuple(spectrum(channel, fft_size) for channel in field), size, factor)


@dataclass(frozen=True)
class WarpedLive:
    """A live frame de-rotated to north-up and scaled to a tile's analysis pixels."""

    gray: NDArray[np.uint8]
    valid: NDArray[np.bool_]  # pixels the frame covers, its rotated-in corners eroded
    analysis_from_live: NDArray[np.float64]  # [2, 3]


def warp_live(
    gray: NDArray[np.uint8],
    *,
    heading_ned_rad: float,
    tile_px_per_live_px: float,
    reference_size_px: tuple[int, int],
    analysis_from_tile: float,
    config: DenseConfig,
) -> WarpedLive:
    """The frame in the tile's analysis pixels (north-up, cropped to ``max_frame_scale`` x the tile).

    ``tile_px_per_live_px``: the scale the altimeter gives (live GSD over tile GSD).
    """
    height, width = gray.shape
    factor = tile_px_per_live_px * analysis_from_tile
    tile_w, tile_h = reference_size_px
    # The frame's extent in analysis pixels, cropped to the largest the FFT size allows.
    out_w = min(round(width * factor), math.floor(config.max_frame_scale * tile_w))
    out_h = min(round(height * factor), math.floor(config.max_frame_scale * tile_h))
    if factor < 1.0:
        # Anti-alias first (warpAffine samples, it does not average).
        small = cv2.resize(
            gray,
            (max(8, round(width * factor)), max(8, round(height * factor))),
            interpolation=cv2.INTER_AREA,
        )
        fx, fy = small.shape[1] / width, small.shape[0] / height
        # Pixel centres: small = (live + 0.5) * f - 0.5.
        pre = np.array([[fx, 0.0, 0.5 * fx - 0.5], [0.0, fy, 0.5 * fy - 0.5]])
    else:
        small = gray
        pre = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    rest = factor / pre[0, 0]
    centre_in = ((small.shape[1] - 1) / 2.0, (small.shape[0] - 1) / 2.0)
    centre_out = ((out_w - 1) / 2.0, (out_h - 1) / 2.0)
    # North-up: the frame's image is turned by -heading (cv2 angles are counter-clockwise in y-down).
    rotation = cv2.getRotationMatrix2D(centre_in, -math.degrees(heading_ned_rad), rest)
    rotation[:, 2] += np.array(centre_out) - np.array(centre_in)
    warped = cv2.warpAffine(small, rotation, (out_w, out_h), flags=cv2.INTER_LINEAR, borderValue=0)
    coverage = cv2.warpAffine(np.full_like(small, 255), rotation, (out_w, out_h), flags=cv2.INTER_NEAREST)
    border = max(1, round(config.border_fraction * tile_w))
    valid = cv2.erode(coverage, np.ones((2 * border + 1, 2 * border + 1), np.uint8)) > 0
    return WarpedLive(warped, valid, _compose(np.asarray(rotation, np.float64), pre))  # type: ignore[arg-type]


def dense_frame(
    gray: NDArray[np.uint8],
    *,
    heading_ned_rad: float,
    tile_px_per_live_px: float,
    reference: DenseReference,
    config: DenseConfig,
) -> DenseFrame:
    """A live frame, de-rotated to north-up and scaled to the tiles' analysis pixels (:func:`warp_live`)."""
    live = warp_live(
        gray,
        heading_ned_rad=heading_ned_rad,
        tile_px_per_live_px=tile_px_per_live_px,
        reference_size_px=reference.size_px,
        analysis_from_tile=reference.analysis_from_tile,
        config=config,
    )
    field = image_field(live.gray, config, reference.size_px[0], live.valid)
    fft_size = (reference.spectra[0].shape[1], reference.spectra[0].shape[0])
    spectra = tuple(spectrum(channel, fft_size) for channel in field)
    height, width = live.gray.shape
    return DenseFrame(spectra, (width, height), live.analysis_from_live)


class DenseQuery:
    """A live frame with its priors, correlated against any number of tiles.

    With ``search_steps > 1`` the priors are refined first (:meth:`choose_hypothesis`): at the
    coarse width, ``search_steps`` rotations around the compass heading, then as many scales
    around the altimeter's at the best rotation, each scored by the correlation peaks summed
    over the given tiles, and a parabola through the best three of each. A compass a few
    degrees off or an altimeter a few per cent off (wind, terrain, calibration) would otherwise
    blur the correlation peak. The rotation and scale are the frame's, not a tile's, so they are
    chosen once for all candidates.
    """

    def __init__(
        self,
        gray: NDArray[np.uint8],
        *,
        heading_ned_rad: float,
        tile_px_per_live_px: float,
        config: DenseConfig,
    ) -> None:
        self.gray = gray
        self.heading_ned_rad = heading_ned_rad
        self.tile_px_per_live_px = tile_px_per_live_px
        self.config = config
        self.hypothesis: tuple[float, float] | None = None  # (rotation offset rad, scale factor)
        self._frames: dict[tuple[bool, float, float], DenseFrame] = {}
        self._scores: dict[tuple[int, float, float], float] = {}

    def _frame(self, reference: DenseReference, hypothesis: tuple[float, float], coarse: bool) -> DenseFrame:
        key = (coarse, *hypothesis)
        if key not in self._frames:
            self._frames[key] = dense_frame(
                self.gray,
                heading_ned_rad=self.heading_ned_rad + hypothesis[0],
                tile_px_per_live_px=self.tile_px_per_live_px * hypothesis[1],
                reference=reference,
                config=self.config,
            )
        return self._frames[key]

    def _score(self, references: Sequence[DenseReference], hypothesis: tuple[float, float]) -> float:
        key = (id(references), *hypothesis)
        if key in self._scores:
            return self._scores[key]
        total = 0.0
        for reference in references:
            assert reference.coarse is not None
            found = correlate(self._frame(reference.coarse, hypothesis, True), reference.coarse, self.config)
            total += found.peak if found is not None else 0.0
        self._scores[key] = total
        return total

    def choose_hypothesis(self, references: Sequence[DenseReference]) -> tuple[float, float]:
        """Refine the priors' rotation and scale on these tiles (see the class docstring)."""
        config = self.config
        if config.search_steps == 1 or not references or references[0].coarse is None:
            self.hypothesis = (0.0, 1.0)
            return self.hypothesis
        steps = np.linspace(-1.0, 1.0, config.search_steps)
        rotations = [float(x) * config.search_rotation_rad for x in steps]
        rotation_scores = [self._score(references, (r, 1.0)) for r in rotations]
        best_r = int(np.argmax(rotation_scores))
        scales = [1.0 + float(x) * config.search_scale for x in steps]
        scale_scores = [self._score(references, (rotations[best_r], c)) for c in scales]
        best_c = int(np.argmax(scale_scores))
        rotation = rotations[best_r] + _vertex(rotation_scores, best_r) * (rotations[1] - rotations[0])
        scale = scales[best_c] + _vertex(scale_scores, best_c) * (scales[1] - scales[0])
        self.hypothesis = (rotation, scale)
        self._scores.clear()
        return self.hypothesis

    def match(self, reference: DenseReference) -> tuple[DenseMatch, DenseFrame] | None:
        """The best shift at the chosen hypothesis (this tile's own, if none was chosen)."""
        hypothesis = self.hypothesis if self.hypothesis is not None else self.choose_hypothesis([reference])
        frame = self._frame(reference, hypothesis, False)
        found = correlate(frame, reference, self.config)
        return None if found is None else (found, frame)


def _vertex(values: Sequence[float], index: int) -> float:
    """Offset in steps (-0.5..0.5) of a parabola's vertex through ``values[index - 1 : index + 2]``."""
    if not 0 < index < len(values) - 1:
        return 0.0
    left, centre, right = values[index - 1], values[index], values[index + 1]
    denominator = left - 2.0 * centre + right
    return 0.0 if denominator >= 0.0 else float(np.clip(0.5 * (left - right) / denominator, -0.5, 0.5))


def _compose(a_from_b: NDArray[np.float64], b_from_c: NDArray[np.float64]) -> NDArray[np.float64]:
    return (np.vstack([a_from_b, [0, 0, 1]]) @ np.vstack([b_from_c, [0, 0, 1]]))[:2]


@dataclass(frozen=True)
class DenseMatch:
    """Best shift (analysis pixels: frame pixel ``p`` lies at tile pixel ``p + shift``) and its evidence."""

    shift_xy: tuple[float, float]
    peak: float
    second_peak: float

    @property
    def peak_ratio(self) -> float:
        return self.peak / self.second_peak if self.second_peak > 0 else math.inf


def correlate(frame: DenseFrame, reference: DenseReference, config: DenseConfig) -> DenseMatch | None:
    """The shift that places the frame's centre inside the tile with the highest correlation."""
    product = cv2.mulSpectrums(reference.spectra[0], frame.spectra[0], 0, conjB=True)
    for reference_channel, frame_channel in zip(reference.spectra[1:], frame.spectra[1:], strict=True):
        product = cv2.add(product, cv2.mulSpectrums(reference_channel, frame_channel, 0, conjB=True))
    surface = np.asarray(cv2.idft(product, flags=cv2.DFT_REAL_OUTPUT | cv2.DFT_SCALE), np.float32)
    n_h, n_w = surface.shape
    tile_w, tile_h = reference.size_px
    frame_w, frame_h = frame.size_px
    cx, cy = (frame_w - 1) / 2.0, (frame_h - 1) / 2.0
    # Shifts u with the frame centre inside the tile: 0 <= cx + u <= tile_w - 1.
    us = np.arange(math.ceil(-cx), math.floor(tile_w - 1 - cx) + 1)
    vs = np.arange(math.ceil(-cy), math.floor(tile_h - 1 - cy) + 1)
    if us.size < 3 or vs.size < 3:
        return None
    window = surface[np.ix_(vs % n_h, us % n_w)]
    flat = int(np.argmax(window))
    row, col = flat // window.shape[1], flat % window.shape[1]
    peak = float(window[row, col])
    if not peak > 0.0:
        return None
    radius = max(1, round(config.peak_exclusion_fraction * tile_w))
    masked = window.copy()
    masked[max(0, row - radius) : row + radius + 1, max(0, col - radius) : col + radius + 1] = -np.inf
    second = float(masked.max()) if np.isfinite(masked).any() else 0.0
    du = _parabolic(window, row, col, axis=1)
    dv = _parabolic(window, row, col, axis=0)
    return DenseMatch((float(us[col]) + du, float(vs[row]) + dv), peak, max(second, 1e-12))


def _parabolic(surface: NDArray[np.float32], row: int, col: int, *, axis: int) -> float:
    """Sub-pixel offset of a peak along one axis from a parabola through three samples."""
    if axis == 1:
        if not 0 < col < surface.shape[1] - 1:
            return 0.0
        left, centre, right = surface[row, col - 1], surface[row, col], surface[row, col + 1]
    else:
        if not 0 < row < surface.shape[0] - 1:
            return 0.0
        left, centre, right = surface[row - 1, col], surface[row, col], surface[row + 1, col]
    denominator = float(left - 2.0 * centre + right)
    if denominator >= 0.0:
        return 0.0
    return float(np.clip(0.5 * (left - right) / denominator, -0.5, 0.5))


def tile_from_live(match: DenseMatch, frame: DenseFrame, reference: DenseReference) -> NDArray[np.float64]:
    """``[2, 3]`` similarity from live pixels to tile pixels of a dense match."""
    shift = np.array([[1.0, 0.0, match.shift_xy[0]], [0.0, 1.0, match.shift_xy[1]]])
    back = 1.0 / reference.analysis_from_tile
    # Pixel centres: tile = (analysis + 0.5) * back - 0.5.
    tile_from_analysis = np.array([[back, 0.0, 0.5 * back - 0.5], [0.0, back, 0.5 * back - 0.5]])
    return _compose(tile_from_analysis, _compose(shift, frame.analysis_from_live))


__all__ = [
    "DenseConfig",
    "DenseFrame",
    "DenseMatch",
    "DenseQuery",
    "DenseReference",
    "WarpedLive",
    "correlate",
    "correlation_size",
    "dense_chance_reference",
    "dense_frame",
    "dense_reference",
    "image_field",
    "orientation_field",
    "spectrum",
    "tile_from_live",
    "warp_live",
]
