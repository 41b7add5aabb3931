"""Landmark recognition: which candidate landmark the vehicle is over, and where, from one frame.

The decision, for a frame and a list of candidate landmarks:

1. Check the frame (type, size, contrast, sharpness); a frame that cannot be trusted gives no
   recognition rather than a guess.
2. Extract features once (optionally after de-rotating by the vehicle heading, for backends
   whose descriptors are not rotation invariant), match them against each candidate's cached
   reference features, and verify with a RANSAC similarity.
3. Neighbouring tiles overlap (96 m x 72 m tiles on a 40 m x 30 m grid), so a frame between two
   landmarks verifies against both, with fits that agree on where the vehicle is. The candidate
   with the most inliers anchors the decision; candidates whose fits place the vehicle within
   ``consistency_px`` tile pixels of the anchor's placement support it, all others are rivals.
   Accept when the anchor has at least ``min_inliers`` and ``min_margin`` times the inliers of the best
   rival; report the supporting landmark nearest to the vehicle, and only when the vehicle is
   inside that landmark's grid cell (within half the spacing), so a frame of a place that is not
   a candidate is rejected even when it overlaps a candidate's tile.

The paper picked the candidate with the most raw matches; ``benchmarks/vision.py`` compares the
two rules.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from uasnav.config import FrozenModel
from uasnav.errors import VisionError
from uasnav.frames import wrap_angle_rad
from uasnav.vision.features import FeatureBackend, FeatureConfig, Features, make_backend, to_gray
from uasnav.vision.geometry import GeometryConfig, apply_affine, compose_affine, estimate_similarity
from uasnav.vision.matching import MatchConfig, match_features
from uasnav.vision.records import Evaluation, MatchResult, Recognition, Timing
from uasnav.vision.reference_cache import ReferenceCache, reference_features

logger = logging.getLogger(__name__)


class FrameCheckConfig(FrozenModel):
    """When a frame is not worth matching."""

    frame_size_px: tuple[int, int] | None = Field(
        default=None, description="(width, height) the camera gives"
    )
    min_size_px: int = Field(default=64, ge=16)
    # Measured on the default world: hazy evening frames have a grey std of 5.4-10, fog (haze
    # 0.9-1.0 over the ground) 0-1.6; 3 keeps the former and refuses the latter.
    min_contrast: float = Field(
        default=3.0, ge=0.0, description="grey-level std below which a frame is blank"
    )
    min_sharpness: float = Field(
        default=8.0, ge=0.0, description="variance of the Laplacian (grey levels^2) at half resolution"
    )


class RecognizerConfig(FrozenModel):
    """Everything that decides a recognition; named presets in :data:`PRESETS`."""

    @model_validator(mode="after")
    def _ordered_scale_range(self) -> RecognizerConfig:
        if self.scale_range is not None and not (0.0 < self.scale_range[0] < self.scale_range[1]):
            raise ValueError(f"scale_range {self.scale_range} must be (low, high) with 0 < low < high")
        return self

    features: FeatureConfig = FeatureConfig()
    matching: MatchConfig = MatchConfig()
    geometry: GeometryConfig = GeometryConfig()
    frame: FrameCheckConfig = FrameCheckConfig()
    min_inliers: int = Field(default=20, ge=4)
    min_margin: float = Field(default=2.0, ge=1.0, description="anchor inliers over the best rival's")
    consistency_px: float = Field(
        default=25.0, gt=0.0, description="fits placing the vehicle closer than this (tile pixels) agree"
    )
    derotate: bool = Field(
        default=True, description="de-rotate the frame by a given heading before extraction"
    )
    max_heading_error_rad: float = Field(default=0.35, gt=0.0, le=math.pi)
    scale_tolerance: float = Field(
        default=0.1,
        gt=0.0,
        lt=1.0,
        description="with a known live GSD (altimeter + camera): fits whose scale is off by more are refused",
    )
    min_inliers_with_priors: int | None = Field(
        default=None,
        ge=4,
        description=(
            "inliers that suffice when both the heading and the live GSD are known: a chance fit must "
            "then also agree in rotation and scale; None: min_inliers"
        ),
    )
    scale_range: tuple[float, float] | None = Field(
        default=(0.5, 2.0),
        description=(
            "tile pixels per live pixel a fit may have (the altitude ratio: 0.5..2 is half to twice "
            "the tiles' altitude); fits outside are chance alignments. None: any scale"
        ),
    )
    cell_half_extent_m: tuple[float, float] | None = Field(
        default=None, description="(east, north) half cell size: the vehicle must be this close to the answer"
    )
    stretch_contrast_to: float | None = Field(
        default=None,
        gt=0.0,
        description="grey-level std a low-contrast (hazy, dim) live frame is stretched to before extraction",
    )


#: Named presets, chosen by measurement (docs/vision-benchmark.md).
PRESETS: dict[str, RecognizerConfig] = {
    # Half-resolution SIFT on locally equalised (CLAHE) frames with snowflakes removed, 2000
    # keypoints, 8 inliers: docs/vision-benchmark.md, "Snow and local contrast" (all 27 snow-free
    # conditions at 100 %, snow 0 % -> 17-67 %, 0 false accepts north-up).
    "sift": RecognizerConfig(
        features=FeatureConfig(
            backend="sift",
            max_keypoints=2000,
            scale=0.5,
            preprocess="clahe",
            clahe_clip_limit=3.0,
            clahe_tiles=4,
            despeckle_px=5,
        ),
        min_inliers=8,
        # With compass and altimeter a chance fit must also agree in rotation (±20°) and scale
        # (±10 %): 5 inliers are then the same evidence (docs/vision-benchmark.md, "priors").
        min_inliers_with_priors=5,
        stretch_contrast_to=40.0,
    ),
    # The previous default: half the latency, blind to snow (docs/vision-benchmark.md).
    "sift-fast": RecognizerConfig(
        features=FeatureConfig(backend="sift", max_keypoints=1000, scale=0.5),
        min_inliers=12,
        stretch_contrast_to=40.0,
    ),
    "sift-full": RecognizerConfig(features=FeatureConfig(backend="sift", max_keypoints=2000, scale=1.0)),
    "orb": RecognizerConfig(
        features=FeatureConfig(backend="orb", max_keypoints=1500, scale=0.75), matching=MatchConfig(ratio=0.9)
    ),
    "xfeat": RecognizerConfig(
        features=FeatureConfig(backend="xfeat", max_keypoints=1000, scale=1.0),
        matching=MatchConfig(ratio=0.95, max_distance=0.9),
    ),
}
DEFAULT_PRESET = "sift"
#: Frozen, so one shared default instance is safe.
DEFAULT_CONFIG = RecognizerConfig()


def preset(name: str) -> RecognizerConfig:
    try:
        return PRESETS[name]
    except KeyError:
        raise VisionError(f"unknown recogniser preset {name!r}; choose one of {', '.join(PRESETS)}") from None


def preset_chain(name: str) -> list[RecognizerConfig]:
    """The stages a backend name asks for: a preset (``sift``), or a cascade ``sift>xfeat``."""
    names = [part.strip() for part in name.split(">")]
    unknown = [part for part in names if part not in PRESETS]
    if unknown or len(set(names)) != len(names):
        raise VisionError(
            f"vision backend {name!r}: give a preset ({', '.join(PRESETS)}) or a cascade of distinct "
            "presets joined by '>', e.g. 'sift>xfeat'"
        )
    return [PRESETS[part] for part in names]


@dataclass(frozen=True)
class ReferenceTile:
    """A landmark's reference: features of its tile, the tile's GSD and ENU centre."""

    features: Features
    gsd_m: float
    center_enu_m: tuple[float, float] | None = None

    @property
    def size_px(self) -> tuple[int, int]:
        return self.features.image_size_px


def check_frame(frame_bgr: Any, config: FrameCheckConfig) -> tuple[NDArray[np.uint8] | None, str]:
    """Grayscale frame and "" when usable; (None, reason) for blank or blurred frames.

    Raises :class:`VisionError` for frames that are not images of the expected kind at all.
    """
    if not isinstance(frame_bgr, np.ndarray):
        raise VisionError(f"frame must be a numpy uint8 [H, W, 3] BGR array, got {type(frame_bgr).__name__}")
    if frame_bgr.dtype != np.uint8:
        raise VisionError(
            f"frame must be uint8 (0..255), got dtype {frame_bgr.dtype}; convert with .astype(np.uint8)"
        )
    if not (frame_bgr.ndim == 2 or (frame_bgr.ndim == 3 and frame_bgr.shape[2] == 3)):
        raise VisionError(f"frame must be [H, W, 3] BGR or [H, W] grey, got shape {frame_bgr.shape}")
    height, width = frame_bgr.shape[:2]
    if config.frame_size_px is not None and (width, height) != tuple(config.frame_size_px):
        raise VisionError(
            f"frame is {width}x{height} px but the recogniser expects {config.frame_size_px[0]}x"
            f"{config.frame_size_px[1]} (the camera's size); resize the frame or set frame.frame_size_px"
        )
    if min(width, height) < config.min_size_px:
        raise VisionError(f"frame {width}x{height} px is smaller than {config.min_size_px} px on a side")
    gray = to_gray(frame_bgr)
    contrast = float(gray.std())
    if contrast < config.min_contrast:
        return None, f"blank frame (grey std {contrast:.1f} < {config.min_contrast})"
    half = cv2.resize(gray, (width // 2, height // 2), interpolation=cv2.INTER_AREA)
    sharpness = float(cv2.Laplacian(half, cv2.CV_32F).var())
    if sharpness < config.min_sharpness:
        return None, f"blurred frame (Laplacian variance {sharpness:.1f} < {config.min_sharpness})"
    return gray, ""


def stretch_contrast(gray: NDArray[np.uint8], target_std: float) -> NDArray[np.uint8]:
    """``gray`` ([H, W] uint8) with its std raised to ``target_std`` about its mean; never lowered.

    Haze and a low sun compress the grey levels; detectors with absolute thresholds (SIFT's
    contrast threshold) then find few keypoints. A linear stretch keeps descriptors comparable
    (RootSIFT is normalised) while restoring the keypoint count.
    """
    std = float(gray.std())
    if std <= 0.0 or std >= target_std:
        return gray
    mean = float(gray.mean())
    stretched = (gray.astype(np.float32) - mean) * np.float32(target_std / std) + np.float32(mean)
    return np.clip(np.rint(stretched), 0, 255).astype(np.uint8)


def _derotate(
    gray: NDArray[np.uint8], heading_ned_rad: float
) -> tuple[NDArray[np.uint8], NDArray[np.float64], NDArray[np.bool_]]:
    """North-up version of a frame taken at ``heading_ned_rad``, ``northup_from_live`` and valid mask."""
    height, width = gray.shape
    center = ((width - 1) / 2.0, (height - 1) / 2.0)
    # cv2 angles are counter-clockwise in a y-down image; heading rotates live into north-up.
    northup_from_live = cv2.getRotationMatrix2D(center, -math.degrees(heading_ned_rad), 1.0)
    rotated = cv2.warpAffine(gray, northup_from_live, (width, height), flags=cv2.INTER_LINEAR, borderValue=0)
    coverage = cv2.warpAffine(
        np.full_like(gray, 255), northup_from_live, (width, height), flags=cv2.INTER_NEAREST
    )
    # Keypoints on the border of the rotated-in black corners describe the border, not the ground.
    valid = np.asarray(cv2.erode(coverage, np.ones((15, 15), np.uint8)) > 0)
    return rotated, np.asarray(northup_from_live, np.float64), valid  # type: ignore[return-value]


def _match_confidence(num_inliers: int, inlier_ratio: float) -> float:
    # Saturates around 75 inliers; a low inlier ratio (mostly noise matches) caps it.
    return float((1.0 - math.exp(-num_inliers / 25.0)) * min(1.0, inlier_ratio / 0.25))


class LandmarkRecognizer:
    """Recognises landmarks among candidates (or all of them) in live frames."""

    def __init__(
        self,
        references: Mapping[str, ReferenceTile],
        config: RecognizerConfig = DEFAULT_CONFIG,
        *,
        backend: FeatureBackend | None = None,
    ) -> None:
        if not references:
            raise VisionError("a recogniser needs at least one reference tile")
        self.config = config
        self.references = dict(references)
        self.backend = backend if backend is not None else make_backend(config.features)

    # --- construction ---------------------------------------------------------------------

    @classmethod
    def from_tiles(
        cls,
        load_tile_rgb: Callable[[str], NDArray[np.uint8]],
        landmark_ids: Sequence[str],
        *,
        gsd_m: float,
        config: RecognizerConfig = DEFAULT_CONFIG,
        centers_enu_m: Mapping[str, tuple[float, float]] | None = None,
        cache_dir: str | Path | None = None,
        source_key: str | None = None,
        progress: bool = False,
    ) -> LandmarkRecognizer:
        """Build from tiles (RGB uint8 ``[H, W, 3]``) at ``gsd_m`` metres per pixel.

        With ``cache_dir`` (and a ``source_key`` naming the tiles), reference features are
        read from / written to the on-disk cache.
        """
        if not (math.isfinite(gsd_m) and gsd_m > 0):
            raise VisionError(f"tile gsd_m must be a positive number of metres per pixel, got {gsd_m!r}")
        backend = make_backend(config.features)
        cache = None
        if cache_dir is not None:
            if source_key is None:
                raise VisionError(
                    "a feature cache needs a source_key naming the tiles (e.g. the world manifest hash)"
                )
            cache = ReferenceCache(cache_dir, source_key=source_key, config=config.features)
        features = reference_features(landmark_ids, load_tile_rgb, backend, cache=cache, progress=progress)
        references = {
            lid: ReferenceTile(feat, gsd_m, None if centers_enu_m is None else centers_enu_m[lid])
            for lid, feat in features.items()
        }
        return cls(references, config, backend=backend)

    @classmethod
    def from_world(
        cls,
        world: Any,
        config: RecognizerConfig = DEFAULT_CONFIG,
        *,
        cache_dir: str | Path | None = None,
        progress: bool = False,
    ) -> LandmarkRecognizer:
        """Build from a :class:`uasnav.world.World`; features cached under ``<world>/cache/vision``."""
        from uasnav.vision.world_adapter import world_tiles

        tiles = world_tiles(world)
        if config.cell_half_extent_m is None:
            grid = world.grid
            config = config.replaced(
                cell_half_extent_m=(grid.spacing_east_m / 2.0, grid.spacing_north_m / 2.0)
            )
        return cls.from_tiles(
            tiles.load_tile_rgb,
            tiles.landmark_ids,
            gsd_m=tiles.gsd_m,
            config=config,
            centers_enu_m=tiles.centers_enu_m,
            cache_dir=cache_dir if cache_dir is not None else tiles.cache_dir,
            source_key=tiles.source_key,
            progress=progress,
        )

    @property
    def landmark_ids(self) -> tuple[str, ...]:
        return tuple(self.references)

    # --- per frame ----------------------------------------------------------------------------

    def extract(
        self, frame_bgr: Any, *, heading_ned_rad: float | None = None
    ) -> tuple[Features | None, NDArray[np.float64] | None, str]:
        """Checked features of a frame in live pixels, the ``features_from_live`` affine, and a reason.

        Features are None (with the reason) for a blank or blurred frame.
        """
        gray, reason = check_frame(frame_bgr, self.config.frame)
        if gray is None:
            return None, None, reason
        if self.config.stretch_contrast_to is not None:
            gray = stretch_contrast(gray, self.config.stretch_contrast_to)
        if heading_ned_rad is not None and self.config.derotate:
            rotated, northup_from_live, valid = _derotate(gray, heading_ned_rad)
            features = self.backend.extract(rotated)
            keep = _inside(valid, features.keypoints_xy)
            features = Features(
                features.keypoints_xy[keep],
                features.descriptors[keep],
                features.scores[keep],
                (gray.shape[1], gray.shape[0]),
                features.kind,
            )
            return features, northup_from_live, ""
        return self.backend.extract(gray), None, ""

    def match_one(
        self,
        features: Features,
        landmark_id: str,
        *,
        features_from_live: NDArray[np.float64] | None = None,
    ) -> MatchResult:
        """Match live features against one landmark's reference and verify geometrically."""
        reference = self._reference(landmark_id)
        pairs = match_features(features, reference.features, self.config.matching)
        if pairs.shape[0] < 3:
            return MatchResult.unverified(landmark_id, int(pairs.shape[0]))
        fit = estimate_similarity(
            features.keypoints_xy[pairs[:, 0]],
            reference.features.keypoints_xy[pairs[:, 1]],
            self.config.geometry,
        )
        if fit is None:
            return MatchResult.unverified(landmark_id, int(pairs.shape[0]))
        tile_from_live = fit.tile_from_live
        if features_from_live is not None:
            tile_from_live = compose_affine(tile_from_live, features_from_live)
        width, height = features.image_size_px
        live_center = np.array([(width - 1) / 2.0, (height - 1) / 2.0])
        center_in_tile = apply_affine(tile_from_live, live_center)
        tile_w, tile_h = reference.size_px
        d_col = center_in_tile[0] - (tile_w - 1) / 2.0
        d_row = center_in_tile[1] - (tile_h - 1) / 2.0
        scale = float(math.hypot(tile_from_live[0, 0], tile_from_live[1, 0]))
        heading = wrap_angle_rad(math.atan2(tile_from_live[1, 0], tile_from_live[0, 0]))
        num_inliers = fit.num_inliers
        ratio = num_inliers / max(int(pairs.shape[0]), 1)
        return MatchResult(
            landmark_id=landmark_id,
            num_matches=int(pairs.shape[0]),
            num_inliers=num_inliers,
            inlier_ratio=ratio,
            tile_from_live=tile_from_live,
            live_center_in_tile_px=(float(center_in_tile[0]), float(center_in_tile[1])),
            # Tile rows grow southwards: a centre below the tile centre is south of the landmark.
            offset_east_m=float(d_col * reference.gsd_m),
            offset_north_m=float(-d_row * reference.gsd_m),
            heading_ned_rad=heading,
            scale=scale,
            confidence=_match_confidence(num_inliers, ratio),
        )

    def evaluate(
        self,
        frame_bgr: Any,
        candidates: Sequence[str],
        *,
        heading_ned_rad: float | None = None,
        gsd_m: float | None = None,
    ) -> Evaluation:
        """Match a frame against candidates and decide; keeps every candidate's result and timing."""
        if len(candidates) == 0:
            raise VisionError("recognise needs at least one candidate landmark id")
        for landmark_id in candidates:
            self._reference(landmark_id)
        start = time.perf_counter()
        features, features_from_live, reason = self.extract(frame_bgr, heading_ned_rad=heading_ned_rad)
        extracted = time.perf_counter()
        if features is None:
            return Evaluation(None, reason, (), Timing(extracted - start, 0.0))
        if len(features) < self.config.min_inliers:
            return Evaluation(
                None,
                f"too few features ({len(features)} < {self.config.min_inliers})",
                (),
                Timing(extracted - start, 0.0),
            )
        results = tuple(
            self.match_one(features, lid, features_from_live=features_from_live) for lid in candidates
        )
        recognition, reason = self.decide(results, heading_ned_rad=heading_ned_rad, gsd_m=gsd_m)
        return Evaluation(
            recognition, reason, results, Timing(extracted - start, time.perf_counter() - extracted)
        )

    def recognise(
        self,
        frame_bgr: Any,
        candidates: Sequence[str],
        *,
        heading_ned_rad: float | None = None,
        gsd_m: float | None = None,
    ) -> Recognition | None:
        """The candidate landmark the vehicle is over, or None when no candidate is convincing.

        ``frame_bgr``: uint8 ``[H, W, 3]`` BGR from the downward camera; ``heading_ned_rad``: the
        vehicle heading when known (then the frame is de-rotated and fits that disagree with it
        are rejected); without it the heading is estimated from the transform. ``gsd_m``: the
        live frame's metres per pixel when known (altitude x the calibrated camera's pixel
        angle); fits whose scale disagrees with it are rejected.
        """
        evaluation = self.evaluate(frame_bgr, candidates, heading_ned_rad=heading_ned_rad, gsd_m=gsd_m)
        if evaluation.recognition is None:
            logger.debug("no recognition: %s", evaluation.reason)
        return evaluation.recognition

    # --- decision -------------------------------------------------------------------------------

    def _plausible(
        self, result: MatchResult, heading_ned_rad: float | None, gsd_m: float | None = None
    ) -> bool:
        if not result.verified:
            return False
        if gsd_m is not None:
            expected = gsd_m / self.references[result.landmark_id].gsd_m
            if abs(result.scale / expected - 1.0) > self.config.scale_tolerance:
                return False
        if heading_ned_rad is not None:
            error = abs(wrap_angle_rad(result.heading_ned_rad - heading_ned_rad))
            if error > self.config.max_heading_error_rad:
                return False
        scale_range = self.config.scale_range
        return not (scale_range is not None and not scale_range[0] <= result.scale <= scale_range[1])

    def _vehicle_position(self, result: MatchResult) -> tuple[float, float] | None:
        center = self.references[result.landmark_id].center_enu_m
        if center is None:
            return None
        return (center[0] + result.offset_east_m, center[1] + result.offset_north_m)

    def _agree(self, a: MatchResult, b: MatchResult) -> bool:
        if a.landmark_id == b.landmark_id:
            return True
        pa, pb = self._vehicle_position(a), self._vehicle_position(b)
        if pa is None or pb is None:
            return False  # without grid positions, different landmarks are always rivals
        tolerance_m = self.config.consistency_px * self.references[a.landmark_id].gsd_m
        return math.hypot(pa[0] - pb[0], pa[1] - pb[1]) <= tolerance_m

    def decide(
        self,
        results: Sequence[MatchResult],
        *,
        heading_ned_rad: float | None = None,
        gsd_m: float | None = None,
    ) -> tuple[Recognition | None, str]:
        """The decision rule of the module docstring applied to per-candidate results."""
        plausible = [r for r in results if self._plausible(r, heading_ned_rad, gsd_m)]
        if not plausible:
            return None, "no candidate verified"
        min_inliers = self.config.min_inliers
        if (
            heading_ned_rad is not None
            and gsd_m is not None
            and self.config.min_inliers_with_priors is not None
        ):
            min_inliers = self.config.min_inliers_with_priors
        anchor = max(plausible, key=lambda r: r.num_inliers)
        if anchor.num_inliers < min_inliers:
            return (
                None,
                f"best candidate {anchor.landmark_id} has {anchor.num_inliers} < {min_inliers} inliers",
            )
        support = [r for r in plausible if self._agree(anchor, r)]
        rivals = [r for r in plausible if not self._agree(anchor, r)]
        rival_inliers = max((r.num_inliers for r in rivals), default=0)
        margin = anchor.num_inliers / max(rival_inliers, 1)
        if margin < self.config.min_margin:
            return None, (
                f"ambiguous: {anchor.landmark_id} has {anchor.num_inliers} inliers, a rival {rival_inliers} "
                f"(margin {margin:.2f} < {self.config.min_margin})"
            )
        strong = [r for r in support if r.num_inliers >= min_inliers]
        best = min(strong, key=lambda r: r.offset_m)
        half = self.config.cell_half_extent_m
        if half is not None and (abs(best.offset_east_m) > half[0] or abs(best.offset_north_m) > half[1]):
            return None, (
                f"not over a candidate: nearest verified {best.landmark_id} is {best.offset_east_m:+.1f} m east, "
                f"{best.offset_north_m:+.1f} m north of the vehicle's position"
            )
        support_inliers = sum(r.num_inliers for r in support)
        confidence = best.confidence * (1.0 - 1.0 / max(margin, 1.0 + 1e-9)) if rivals else best.confidence
        recognition = Recognition(
            best=best,
            support_inliers=support_inliers,
            rival_inliers=rival_inliers,
            results=tuple(results),
            confidence=float(confidence),
        )
        return recognition, ""

    def _reference(self, landmark_id: str) -> ReferenceTile:
        try:
            return self.references[landmark_id]
        except KeyError:
            raise VisionError(
                f"unknown landmark {landmark_id!r}; this recogniser knows {len(self.references)} landmarks "
                f"(e.g. {', '.join(list(self.references)[:4])})"
            ) from None


class CascadeRecognizer:
    """Stages tried in order (e.g. fast SIFT, then XFeat): the first recognition wins.

    A frame costs the first stage only when it recognises; harder frames (snow) pay for the
    next stage too. Every stage keeps its own reference features and thresholds.
    """

    def __init__(self, stages: Sequence[LandmarkRecognizer]) -> None:
        if not stages:
            raise VisionError("a cascade needs at least one recogniser stage")
        self.stages = tuple(stages)

    @property
    def landmark_ids(self) -> tuple[str, ...]:
        return self.stages[0].landmark_ids

    def evaluate(
        self,
        frame_bgr: Any,
        candidates: Sequence[str],
        *,
        heading_ned_rad: float | None = None,
        gsd_m: float | None = None,
    ) -> Evaluation:
        extract_s = match_s = 0.0
        reasons = []
        evaluation = self.stages[0].evaluate(
            frame_bgr, candidates, heading_ned_rad=heading_ned_rad, gsd_m=gsd_m
        )
        for index, stage in enumerate(self.stages):
            if index > 0:
                evaluation = stage.evaluate(
                    frame_bgr, candidates, heading_ned_rad=heading_ned_rad, gsd_m=gsd_m
                )
            extract_s += evaluation.timing.extract_s
            match_s += evaluation.timing.match_s
            if evaluation.recognition is not None:
                break
            reasons.append(f"{stage.config.features.backend}: {evaluation.reason}")
        reason = "" if evaluation.recognition is not None else "; ".join(reasons)
        return Evaluation(evaluation.recognition, reason, evaluation.results, Timing(extract_s, match_s))

    def recognise(
        self,
        frame_bgr: Any,
        candidates: Sequence[str],
        *,
        heading_ned_rad: float | None = None,
        gsd_m: float | None = None,
    ) -> Recognition | None:
        """As :meth:`LandmarkRecognizer.recognise`, stage by stage."""
        return self.evaluate(frame_bgr, candidates, heading_ned_rad=heading_ned_rad, gsd_m=gsd_m).recognition


def _inside(valid: NDArray[np.bool_], points_xy: NDArray[np.float32]) -> NDArray[np.bool_]:
    height, width = valid.shape
    cols = np.clip(np.rint(points_xy[:, 0]).astype(np.int64), 0, width - 1)
    rows = np.clip(np.rint(points_xy[:, 1]).astype(np.int64), 0, height - 1)
    return valid[rows, cols]


__all__ = [
    "DEFAULT_PRESET",
    "PRESETS",
    "CascadeRecognizer",
    "FrameCheckConfig",
    "LandmarkRecognizer",
    "RecognizerConfig",
    "ReferenceTile",
    "check_frame",
    "preset",
    "preset_chain",
    "stretch_contrast",
]
