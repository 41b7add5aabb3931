"""The realism benchmark: is the simulator's appearance gap as hard as the real one? (``uasnav bench realism``)

The measure (issue 13): the **median number of RANSAC-verified inliers** between a reference
tile and a flight frame over the same place, as a **ratio** to the same median when the flight
sees the reference's own imagery (pose jitter only). It says what fraction of the matchable
evidence survives a change, whatever the matcher's absolute counts.

* **Synthetic** rows: for every matcher, condition (season, time, weather; ``reference`` for the
  rows that calibrate years alone) and epoch ``N`` (``<condition>+<N>y``), frames are exact nadir
  views of that condition's ground (``Mosaic.view``) with the condition's image effects, at
  seeded poses around seeded landmarks, matched against the landmark's reference tile (epoch
  0). The baseline is ``reference`` at epoch 0 (the tile's own imagery, resampled).
* **Real** rows: co-registered mosaics of one place at several dates (``--real REF.tif B.tif
  ...``, years from the dates in the names or ``--years``): tiles cut from the reference date on a
  lattice over the common area, frames cut from the other date at the same seeded poses. Every
  ordered pair of dates is a row with ``--all-pairs``, so each year gap is measured over several
  pairings and the spread shows what is the gap and what is a particular pair of dates.

**Equal pixel counts.** Both kinds are measured with tiles and frames of the same pixel size
(by default the world's matching tile, 640 x 480 px) at each imagery's native ground sample
distance: 0.15 m/px for the synthetic world, 5 m/px for the shared NAIP mosaics (3.2 km x
2.4 km tiles). Nothing is resampled to a common GSD: blurring the world to 5 m/px would erase its
houses, and magnifying 5 m pixels 33 times leaves nothing to match. Pose jitter is a fraction of
the footprint (offset, heading, scale), so it means the same at both scales. The ratio is not
fully scale-free: learned detectors with a keypoint budget give other ratios at other pixel
counts (docs/realism.md measures it); equal pixel counts and equal budgets compare like with
like.

Each matcher: a :class:`MatcherSpec` (the vision package's ``FeatureConfig``, ``MatchConfig``
and ``GeometryConfig``): ``sift`` (full-resolution RootSIFT, 2000 keypoints) and ``xfeat`` (XFeat,
1000 keypoints), or any recogniser preset of ``uasnav.vision.recognizer.PRESETS`` by name
(its features, matching and RANSAC, without the decision rule). The **chance level** (median
inliers against a mirrored frame, which no similarity can align) is reported with each baseline:
ratios near it mean the matcher finds nothing.
"""

from __future__ import annotations

import csv
import itertools
import json
import logging
import math
import os
import re
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator

from uasnav.config import FrozenModel
from uasnav.errors import ConfigError, VisionError
from uasnav.vision.features import FeatureBackend, FeatureConfig, Features, gray_from_rgb, make_backend
from uasnav.vision.geometry import GeometryConfig, estimate_similarity
from uasnav.vision.matching import MatchConfig, match_features
from uasnav.vision.threads import set_threads

logger = logging.getLogger(__name__)

RESULT_SCHEMA_VERSION = 1
#: Synthetic epochs measured by default (the issue's presets and the reference itself).
DEFAULT_EPOCHS: tuple[int, ...] = (0, 1, 2, 4, 6, 10)
#: The aim: synthetic within this fraction of the real ratio at the same gap.
TOLERANCE = 0.25
Kind = Literal["synthetic", "real"]


class MatcherSpec(FrozenModel):
    """Features, putative matching and RANSAC of one matcher (no recogniser decision rule)."""

    features: FeatureConfig
    matching: MatchConfig = MatchConfig()
    geometry: GeometryConfig = GeometryConfig()


#: The two matchers of the issue, fixed here so that recogniser presets may change without
#: moving the calibration (docs/realism.md).
MATCHERS: dict[str, MatcherSpec] = {
    "sift": MatcherSpec(features=FeatureConfig(backend="sift", max_keypoints=2000, scale=1.0)),
    "xfeat": MatcherSpec(
        features=FeatureConfig(backend="xfeat", max_keypoints=1000, scale=1.0),
        matching=MatchConfig(ratio=0.95, max_distance=0.9),
    ),
}


def matcher_spec(name: str) -> MatcherSpec:
    """A matcher by name: one of :data:`MATCHERS`, else a recogniser preset's pipeline."""
    if name in MATCHERS:
        return MATCHERS[name]
    from uasnav.vision.recognizer import PRESETS

    if name in PRESETS:
        preset = PRESETS[name]
        return MatcherSpec(features=preset.features, matching=preset.matching, geometry=preset.geometry)
    raise ConfigError(
        f"unknown matcher {name!r}; choose from {', '.join(MATCHERS)} or a recogniser preset "
        f"({', '.join(PRESETS)})"
    )


class RealismConfig(FrozenModel):
    """What the realism benchmark measures (frames, poses, matchers, epochs)."""

    matchers: tuple[str, ...] = ("sift", "xfeat")
    conditions: tuple[str, ...] = ("reference",)
    epochs: tuple[int, ...] = DEFAULT_EPOCHS
    frames: int = Field(default=24, ge=3, le=2000, description="frames per synthetic condition and epoch")
    real_frames: int = Field(default=18, ge=3, le=2000, description="frames per real pair of dates")
    tile_px: tuple[int, int] | None = Field(
        default=None, description="tile and frame size (W, H); default the world's matching tile (640 x 480)"
    )
    offset_fraction: float = Field(default=0.03, ge=0.0, le=0.3, description="pose offset, of the footprint")
    heading_deg: float = Field(default=3.0, ge=0.0, le=45.0, description="heading jitter (uniform +-)")
    scale_jitter: float = Field(
        default=0.03, ge=0.0, le=0.3, description="footprint scale jitter (uniform +-)"
    )
    all_pairs: bool = Field(
        default=False, description="real: every ordered pair of dates, not only REF -> each"
    )
    tolerance: float = Field(default=TOLERANCE, gt=0.0, lt=1.0)
    seed: int = Field(default=0, ge=0)
    threads: int = Field(default=1, ge=1, le=64)

    @field_validator("epochs")
    @classmethod
    def _whole_years(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        from uasnav.perturbation import MAX_EPOCH_YEARS

        bad = [n for n in value if not 0 <= n <= MAX_EPOCH_YEARS]
        if bad or not value:
            raise ValueError(
                f"epoch_years must be a whole number from 0 to {MAX_EPOCH_YEARS}, got {bad or 'none'}"
            )
        return value

    @field_validator("matchers")
    @classmethod
    def _known_matchers(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if not value:
            raise ValueError("give at least one matcher")
        for name in value:
            matcher_spec(name)  # raises with the valid names
        return value


@dataclass(frozen=True)
class RealismRow:
    """One measured ratio (see the module docstring)."""

    matcher: str
    kind: Kind
    condition: str  # season-time-weather of a synthetic row; "reference" for years alone
    gap_years: int
    ratio: float
    median_inliers: float
    frames: int
    baseline_median_inliers: float
    reference: str = ""  # real: the reference date's file
    flight: str = ""  # real: the flight date's file


@dataclass(frozen=True)
class Verdict:
    """A synthetic epoch against the real ratio at the same gap (median over real pairings)."""

    matcher: str
    gap_years: int
    synthetic_ratio: float
    real_ratio: float | None
    real_min: float | None
    real_max: float | None
    real_pairings: int
    relative_error: float | None
    inside: bool | None  # None: no real data at this gap

    @property
    def label(self) -> str:
        if self.inside is None:
            return "no real data"
        return "inside ±25 %" if self.inside else "OUTSIDE ±25 %"


@dataclass
class RealismResult:
    rows: list[RealismRow]
    verdicts: list[Verdict]
    metadata: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Pose:
    """A frame's pose around a tile centre: offset (m), heading (rad), footprint scale."""

    center_east_m: float
    center_north_m: float
    offset_east_m: float
    offset_north_m: float
    heading_ned_rad: float
    scale: float


def draw_poses(
    centres_m: Sequence[tuple[float, float]],
    count: int,
    footprint_m: tuple[float, float],
    config: RealismConfig,
    rng: np.random.Generator,
) -> list[Pose]:
    """``count`` poses cycling over ``centres_m`` (each jittered by fractions of the footprint)."""
    poses = []
    for i in range(count):
        east, north = centres_m[i % len(centres_m)]
        poses.append(
            Pose(
                east,
                north,
                float(rng.uniform(-1, 1)) * config.offset_fraction * footprint_m[0],
                float(rng.uniform(-1, 1)) * config.offset_fraction * footprint_m[1],
                math.radians(float(rng.uniform(-1, 1)) * config.heading_deg),
                1.0 + float(rng.uniform(-1, 1)) * config.scale_jitter,
            )
        )
    return poses


def pose_reach_m(footprint_m: tuple[float, float], config: RealismConfig) -> tuple[float, float]:
    """Half extents (east, north) a jittered frame may cover around its tile centre."""
    h = math.radians(config.heading_deg)
    s = 1.0 + config.scale_jitter
    w, d = footprint_m[0] / 2.0, footprint_m[1] / 2.0
    return (
        s * (w * math.cos(h) + d * math.sin(h)) + config.offset_fraction * footprint_m[0],
        s * (w * math.sin(h) + d * math.cos(h)) + config.offset_fraction * footprint_m[1],
    )


def frame_of(
    mosaic: Any, pose: Pose, footprint_m: tuple[float, float], size_px: tuple[int, int]
) -> NDArray[np.uint8]:
    """RGB view of ``mosaic`` at ``pose`` (``size_px`` pixels over the scaled footprint)."""
    return mosaic.view(  # type: ignore[no-any-return]
        pose.center_east_m + pose.offset_east_m,
        pose.center_north_m + pose.offset_north_m,
        heading_ned_rad=pose.heading_ned_rad,
        footprint_m=(footprint_m[0] * pose.scale, footprint_m[1] * pose.scale),
        size_px=size_px,
    )


class _Matcher:
    """One matcher's extraction and verification."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.spec = matcher_spec(name)
        self.backend: FeatureBackend = make_backend(self.spec.features)

    def extract(self, image_rgb: NDArray[np.uint8]) -> Features:
        return self.backend.extract(gray_from_rgb(image_rgb))

    def inliers(self, frame: Features, tile: Features) -> int:
        matches = match_features(frame, tile, self.spec.matching)
        if len(matches) < 3:
            return 0
        fit = estimate_similarity(
            frame.keypoints_xy[matches[:, 0]], tile.keypoints_xy[matches[:, 1]], self.spec.geometry
        )
        return 0 if fit is None else fit.num_inliers


def _median(values: Sequence[float]) -> float:
    return float(np.median(values)) if len(values) else math.nan


def _ratio(value: float, baseline: float) -> float:
    return value / baseline if baseline > 0 else math.nan


def _chance(matcher: _Matcher, tiles: Sequence[Features], frames_rgb: Sequence[NDArray[np.uint8]]) -> float:
    """Median inliers of tiles against their frames mirrored left-right (no similarity aligns them)."""
    values = [
        matcher.inliers(matcher.extract(np.ascontiguousarray(frame[:, ::-1])), tile)
        for tile, frame in zip(tiles, frames_rgb, strict=True)
    ]
    return _median(values)


Progress = Callable[[str], None]


def synthetic_rows(
    world: Any,
    config: RealismConfig,
    *,
    progress: Progress | None = None,
    metadata: dict[str, Any] | None = None,
) -> list[RealismRow]:
    """Rows of every matcher x condition x epoch of ``world`` (see the module docstring)."""
    return list(iter_synthetic_rows(world, config, progress=progress, metadata=metadata))


def iter_synthetic_rows(
    world: Any,
    config: RealismConfig,
    *,
    progress: Progress | None = None,
    metadata: dict[str, Any] | None = None,
) -> Iterator[RealismRow]:
    """:func:`synthetic_rows`, each condition's rows as soon as they are measured (the baseline first)."""
    from uasnav.image_effects import apply_image_effects
    from uasnav.perturbation import epoch_name, split_epoch

    for name in config.conditions:
        _, years = split_epoch(name)
        if years:
            raise ConfigError(
                f"--conditions names the season/time/weather part only; got {name!r} (use --epochs)"
            )
        world.resolve_condition(name)  # a clear error for an unknown name, before any work
    grid = world.grid
    first = world.landmark_tile(grid.landmarks[0])
    tile_px = (int(first.shape[1]), int(first.shape[0]))
    if config.tile_px is not None and tuple(config.tile_px) != tile_px:
        raise ConfigError(
            f"--tile-px {config.tile_px} differs from the world's matching tiles {tile_px}: the synthetic "
            "rows use the world's own reference tiles"
        )
    footprint = tuple(world.tile_spec.match_footprint_m)
    root = np.random.SeedSequence([config.seed, 13])
    pose_rng, effects_seed = (np.random.default_rng(s) for s in root.spawn(2))
    order = pose_rng.permutation(grid.size)
    landmarks = [grid.landmarks[int(i)] for i in order[: min(config.frames, grid.size)]]
    poses = draw_poses([lm.center_enu_m for lm in landmarks], config.frames, footprint, config, pose_rng)  # type: ignore[arg-type]
    frame_landmarks = [landmarks[i % len(landmarks)] for i in range(config.frames)]
    matchers = [_Matcher(name) for name in config.matchers]
    tiles = {
        m.name: {lm.id: m.extract(np.asarray(world.landmark_tile(lm))) for lm in landmarks} for m in matchers
    }
    cells = [("reference", 0)] + [
        (c, n) for c in config.conditions for n in config.epochs if (c, n) != ("reference", 0)
    ]
    inliers: dict[tuple[str, str, int], list[int]] = {}
    meta = metadata if metadata is not None else {}
    meta.setdefault("chance_inliers", {})
    for condition, years in cells:
        name = epoch_name(condition, years)
        start = time.perf_counter()
        mosaic = world.mosaic(name)
        effects = world.resolve_condition(name).image
        rendered_s = time.perf_counter() - start
        effects_rng = np.random.default_rng(effects_seed.integers(1 << 62))
        frames_rgb = []
        for pose in poses:
            rgb = frame_of(mosaic, pose, footprint, tile_px)  # type: ignore[arg-type]
            if not effects.is_identity:
                bgr = apply_image_effects(
                    np.ascontiguousarray(rgb[..., ::-1]), effects, effects_rng, order="bgr"
                )
                rgb = np.ascontiguousarray(bgr[..., ::-1])
            frames_rgb.append(rgb)
        for m in matchers:
            inliers[(m.name, condition, years)] = [
                m.inliers(m.extract(frame), tiles[m.name][lm.id])
                for frame, lm in zip(frames_rgb, frame_landmarks, strict=True)
            ]
            if (condition, years) == ("reference", 0):
                meta["chance_inliers"][f"synthetic:{m.name}"] = _chance(
                    m, [tiles[m.name][lm.id] for lm in frame_landmarks], frames_rgb
                )
        if progress is not None:
            progress(
                f"{name}: "
                + ", ".join(f"{m.name} {_median(inliers[(m.name, condition, years)]):.0f}" for m in matchers)
                + f" median inliers (ground {rendered_s:.1f} s)"
            )
        if condition == "reference" and (years not in config.epochs or "reference" not in config.conditions):
            continue  # the baseline only
        for m in matchers:
            baseline = _median(inliers[(m.name, "reference", 0)])
            value = _median(inliers[(m.name, condition, years)])
            yield RealismRow(
                m.name, "synthetic", condition, years, _ratio(value, baseline), value, config.frames, baseline
            )


_DATE_IN_NAME = re.compile(r"(?<!\d)((?:19|20)\d{2})(?:[01]\d[0-3]\d)?(?!\d)")


def year_of(path: str | Path) -> int:
    """The acquisition year in a file name (``..._20160816.tif`` -> 2016); ConfigError without one."""
    years = _DATE_IN_NAME.findall(Path(path).name)
    if not years:
        raise ConfigError(f"no date in the file name {Path(path).name!r}; give the years with --years")
    return int(years[-1])


def real_rows(
    paths: Sequence[str | Path],
    config: RealismConfig,
    *,
    years: Sequence[int] | None = None,
    tile_px: tuple[int, int] = (640, 480),
    progress: Progress | None = None,
    metadata: dict[str, Any] | None = None,
) -> list[RealismRow]:
    """Rows of every matcher x (reference date, flight date) pairing of co-registered mosaics."""
    return list(
        iter_real_rows(paths, config, years=years, tile_px=tile_px, progress=progress, metadata=metadata)
    )


def iter_real_rows(
    paths: Sequence[str | Path],
    config: RealismConfig,
    *,
    years: Sequence[int] | None = None,
    tile_px: tuple[int, int] = (640, 480),
    progress: Progress | None = None,
    metadata: dict[str, Any] | None = None,
) -> Iterator[RealismRow]:
    """:func:`real_rows`, each pairing's row as soon as it is measured."""
    from uasnav.world.mosaic_io import load_mosaic

    if len(paths) < 2:
        raise ConfigError(f"--real needs a reference and at least one other date, got {len(paths)} file(s)")
    if years is None:
        years = [year_of(p) for p in paths]
    if len(years) != len(paths):
        raise ConfigError(f"--years gives {len(years)} years for {len(paths)} --real files")
    names = [Path(p).name for p in paths]
    if len(set(names)) != len(names):
        raise ConfigError(f"--real names a file twice: {names}")
    reference = load_mosaic(paths[0])
    mosaics = [reference] + [load_mosaic(p, origin=reference.georef.origin) for p in paths[1:]]
    gsd = reference.gsd_m
    footprint = (tile_px[0] * gsd, tile_px[1] * gsd)
    bounds = np.array([m.bounds_enu_m() for m in mosaics])
    e0, n0 = bounds[:, 0].max(), bounds[:, 1].max()
    e1, n1 = bounds[:, 2].min(), bounds[:, 3].min()
    reach_e, reach_n = pose_reach_m(footprint, config)
    centres_e = _lattice(e0 + reach_e, e1 - reach_e)
    centres_n = _lattice(n0 + reach_n, n1 - reach_n)
    if not centres_e or not centres_n:
        raise ConfigError(
            f"the common area of the --real mosaics ({e1 - e0:.0f} m x {n1 - n0:.0f} m) is smaller than one "
            f"jittered {tile_px[0]}x{tile_px[1]} px frame ({2 * reach_e:.0f} m x {2 * reach_n:.0f} m at "
            f"{gsd:g} m/px); use a smaller --tile-px or less jitter"
        )
    centres = [(e, n) for n in centres_n for e in centres_e]
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 14]))
    poses = draw_poses(centres, config.real_frames, footprint, config, rng)
    if config.all_pairs:
        pairs = [(i, j) for i, j in itertools.permutations(range(len(paths)), 2)]
    else:
        pairs = [(0, j) for j in range(1, len(paths))]
    refs = sorted({i for i, _ in pairs})
    flights = sorted({j for _, j in pairs} | set(refs))
    matchers = [_Matcher(name) for name in config.matchers]
    meta = metadata if metadata is not None else {}
    meta.setdefault("chance_inliers", {})
    meta["real"] = {
        "files": [str(p) for p in paths],
        "years": list(years),
        "gsd_m": gsd,
        "tile_px": list(tile_px),
        "tile_footprint_m": list(footprint),
        "tile_centres": len(centres),
        "pairs": [[names[i], names[j]] for i, j in pairs],
    }
    for m in matchers:
        tiles = {
            i: [m.extract(mosaics[i].view(e, n, footprint_m=footprint, size_px=tile_px)) for e, n in centres]
            for i in refs
        }
        frames = {j: [frame_of(mosaics[j], pose, footprint, tile_px) for pose in poses] for j in flights}
        features = {j: [m.extract(f) for f in frames[j]] for j in flights}

        def tile_for(i: int, k: int, tiles: dict[int, list[Features]] = tiles) -> Features:
            return tiles[i][k % len(centres)]

        baselines = {
            i: _median([m.inliers(features[i][k], tile_for(i, k)) for k in range(len(poses))]) for i in refs
        }
        meta["chance_inliers"][f"real:{m.name}"] = _chance(
            m, [tile_for(refs[0], k) for k in range(len(poses))], frames[refs[0]]
        )
        for i, j in pairs:
            value = _median([m.inliers(features[j][k], tile_for(i, k)) for k in range(len(poses))])
            row = RealismRow(
                m.name,
                "real",
                "reference",
                abs(int(years[j]) - int(years[i])),
                _ratio(value, baselines[i]),
                value,
                len(poses),
                baselines[i],
                reference=names[i],
                flight=names[j],
            )
            if progress is not None:
                progress(
                    f"real {m.name}: {names[i]} -> {names[j]} ({row.gap_years} y): ratio {row.ratio:.3f}"
                )
            yield row


def _lattice(low: float, high: float, count: int = 3) -> list[float]:
    if high < low:
        return []
    if high - low < 1e-6:
        return [low]
    return [float(v) for v in np.linspace(low, high, count)]


def verdicts(rows: Sequence[RealismRow], tolerance: float = TOLERANCE) -> list[Verdict]:
    """Every synthetic ``reference`` epoch (> 0) against the median real ratio at its gap."""
    out = []
    for row in rows:
        if row.kind != "synthetic" or row.condition != "reference" or row.gap_years == 0:
            continue
        real = [
            r.ratio
            for r in rows
            if r.kind == "real" and r.matcher == row.matcher and r.gap_years == row.gap_years
        ]
        real = [v for v in real if math.isfinite(v)]
        if not real:
            out.append(Verdict(row.matcher, row.gap_years, row.ratio, None, None, None, 0, None, None))
            continue
        target = float(np.median(real))
        error = row.ratio / target - 1.0 if target > 0 else math.inf
        out.append(
            Verdict(
                row.matcher,
                row.gap_years,
                row.ratio,
                target,
                float(min(real)),
                float(max(real)),
                len(real),
                error,
                bool(abs(error) <= tolerance),
            )
        )
    return out


def real_summary(rows: Sequence[RealismRow]) -> list[dict[str, Any]]:
    """Per matcher and real gap: median, min and max ratio over the pairings."""
    groups: dict[tuple[str, int], list[float]] = {}
    for r in rows:
        if r.kind == "real":
            groups.setdefault((r.matcher, r.gap_years), []).append(r.ratio)
    return [
        {
            "matcher": matcher,
            "gap_years": gap,
            "median_ratio": float(np.median(values)),
            "min_ratio": float(min(values)),
            "max_ratio": float(max(values)),
            "pairings": len(values),
        }
        for (matcher, gap), values in sorted(groups.items())
    ]


def real_trend(rows: Sequence[RealismRow]) -> dict[str, tuple[float, float]]:
    """Per matcher: (log ratio at gap 0, log ratio per year) of a least-squares line through every real pairing.

    The effect of the year gap itself, as every pair of dates sees it: a particular pair of dates
    (a dry year, a camera change) moves its own gap's median, not the trend.
    """
    out = {}
    for matcher in dict.fromkeys(r.matcher for r in rows if r.kind == "real"):
        points = [
            (r.gap_years, math.log(r.ratio))
            for r in rows
            if r.kind == "real" and r.matcher == matcher and r.ratio > 0
        ]
        if len({g for g, _ in points}) < 2:
            continue
        gaps, logs = np.array(points, dtype=np.float64).T
        slope, intercept = np.polyfit(gaps, logs, 1)
        out[matcher] = (float(intercept), float(slope))
    return out


def markdown_table(
    rows: Sequence[RealismRow], verdict_list: Sequence[Verdict], tolerance: float = TOLERANCE
) -> str:
    """The calibration table (reference condition, per gap) and the other synthetic conditions."""
    trend = real_trend(rows)
    lines = [
        f"| matcher | gap (years) | synthetic ratio (median inliers) | real ratio: median [min, max] (pairings) | "
        f"synthetic / real - 1 | verdict (±{100 * tolerance:.0f} %) | real trend (all pairings) |",
        "|---|---|---|---|---|---|---|",
    ]
    synthetic = {
        (r.matcher, r.gap_years): r for r in rows if r.kind == "synthetic" and r.condition == "reference"
    }
    summary = {(s["matcher"], s["gap_years"]): s for s in real_summary(rows)}
    by_key = {(v.matcher, v.gap_years): v for v in verdict_list}
    keys = sorted(set(synthetic) | set(summary))
    for matcher, gap in keys:
        syn = synthetic.get((matcher, gap))
        real = summary.get((matcher, gap))
        verdict = by_key.get((matcher, gap))
        lines.append(
            f"| {matcher} | {gap} | "
            + (f"{syn.ratio:.3f} ({syn.median_inliers:.0f})" if syn else "")
            + " | "
            + (
                f"{real['median_ratio']:.3f} [{real['min_ratio']:.3f}, {real['max_ratio']:.3f}] ({real['pairings']})"
                if real
                else ""
            )
            + " | "
            + (
                f"{100 * verdict.relative_error:+.0f} %"
                if verdict and verdict.relative_error is not None
                else ""
            )
            + " | "
            + (verdict.label if verdict else "")
            + " | "
            + (
                f"{math.exp(trend[matcher][0] + trend[matcher][1] * gap):.3f}"
                if matcher in trend and gap > 0
                else ""
            )
            + " |"
        )
    others = [r for r in rows if r.kind == "synthetic" and r.condition != "reference"]
    if others:
        lines += [
            "",
            "| matcher | condition | epoch (years) | ratio | median inliers |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| {r.matcher} | {r.condition} | {r.gap_years} | {r.ratio:.3f} | {r.median_inliers:.0f} |"
            for r in sorted(others, key=lambda r: (r.matcher, r.condition, r.gap_years))
        ]
    return "\n".join(lines) + "\n"


def chance_ratios(rows: Sequence[RealismRow], chance_inliers: dict[str, float]) -> dict[str, float]:
    """Per ``kind:matcher``: the chance level (mirrored frames) as a ratio to that kind's baseline."""
    out = {}
    for key, value in chance_inliers.items():
        kind, _, matcher = key.partition(":")
        baselines = [r.baseline_median_inliers for r in rows if r.kind == kind and r.matcher == matcher]
        if baselines and float(np.median(baselines)) > 0:
            out[key] = value / float(np.median(baselines))
    return out


def plot_ratios(
    rows: Sequence[RealismRow],
    path: Path,
    tolerance: float = TOLERANCE,
    chance: dict[str, float] | None = None,
) -> Path:
    """Ratio against year gap, synthetic against real, one panel per matcher (log scale).

    ``chance``: per ``kind:matcher``, the chance level as a ratio (dashed lines).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    matchers = list(dict.fromkeys(r.matcher for r in rows))
    figure = Figure(figsize=(5.2 * max(1, len(matchers)), 4.2), dpi=110)
    for k, matcher in enumerate(matchers):
        axes = figure.add_subplot(1, len(matchers), k + 1)
        real = [r for r in rows if r.matcher == matcher and r.kind == "real" and r.ratio > 0]
        if real:
            axes.scatter(
                [r.gap_years for r in real],
                [r.ratio for r in real],
                s=14,
                color="0.55",
                label="real pairings",
                zorder=2,
            )
            summary = [s for s in real_summary(rows) if s["matcher"] == matcher]
            gaps = [s["gap_years"] for s in summary]
            medians = np.array([s["median_ratio"] for s in summary])
            axes.plot(gaps, medians, "k-", linewidth=1.2, label="real median", zorder=3)
            axes.fill_between(
                gaps,
                medians * (1 - tolerance),
                medians * (1 + tolerance),
                color="0.85",
                label=f"±{100 * tolerance:.0f} %",
                zorder=1,
            )
        conditions = list(
            dict.fromkeys(r.condition for r in rows if r.matcher == matcher and r.kind == "synthetic")
        )
        for condition in conditions:
            syn = sorted(
                (
                    r
                    for r in rows
                    if r.matcher == matcher
                    and r.kind == "synthetic"
                    and r.condition == condition
                    and r.ratio > 0
                ),
                key=lambda r: r.gap_years,
            )
            if not syn:
                continue
            calibrating = condition == "reference"
            axes.plot(
                [r.gap_years for r in syn],
                [r.ratio for r in syn],
                label=f"synthetic {condition}",
                zorder=4,
                color="tab:red" if calibrating else None,
                linewidth=2.0 if calibrating else 0.9,
                marker="o" if calibrating else ".",
            )
        for key, level in (chance or {}).items():
            kind, _, name = key.partition(":")
            if name == matcher:
                axes.axhline(
                    level,
                    color="0.4" if kind == "real" else "tab:red",
                    linestyle=":",
                    linewidth=0.9,
                    label=f"chance ({kind})",
                )
        axes.set_yscale("log")
        axes.set_xlabel("year gap")
        axes.set_ylabel("median verified inliers / same-date median")
        axes.set_title(matcher)
        axes.grid(True, which="both", linewidth=0.3)
        axes.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path)
    return path


def write_report(result: RealismResult, out_dir: str | Path, *, tolerance: float = TOLERANCE) -> Path:
    """``result.json`` (rows, verdicts, real summary, metadata), ``table.md``, ``rows.csv``, ``ratio_vs_gap.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not result.rows:
        raise VisionError("the realism benchmark produced no rows to report")
    payload = {
        "schema_version": RESULT_SCHEMA_VERSION,
        "kind": "realism-benchmark",
        "metadata": result.metadata,
        "rows": [asdict(r) for r in result.rows],
        "verdicts": [asdict(v) | {"label": v.label} for v in result.verdicts],
        "real_summary": real_summary(result.rows),
        "real_trend": {
            m: {"log_ratio_at_0": a, "log_ratio_per_year": b} for m, (a, b) in real_trend(result.rows).items()
        },
    }
    (out / "result.json").write_text(json.dumps(payload, indent=2, default=float), encoding="utf-8")
    with (out / "rows.csv").open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(asdict(result.rows[0])))
        writer.writeheader()
        for row in result.rows:
            writer.writerow(asdict(row))
    table = markdown_table(result.rows, result.verdicts, tolerance)
    chance = result.metadata.get("chance_inliers", {})
    notes = "".join(f"- chance level ({k}): {v:.1f} median inliers\n" for k, v in chance.items())
    interrupted = (
        "\n**Interrupted: these rows are what was measured before the stop.**\n"
        if result.metadata.get("interrupted")
        else ""
    )
    (out / "table.md").write_text(f"# Realism benchmark\n{interrupted}\n{table}\n{notes}", encoding="utf-8")
    plot_ratios(result.rows, out / "ratio_vs_gap.png", tolerance, chance_ratios(result.rows, chance))
    return out


def run_realism(
    config: RealismConfig,
    out_dir: str | Path,
    *,
    world: Any = None,
    real_paths: Sequence[str | Path] = (),
    real_years: Sequence[int] | None = None,
    progress: Progress | None = None,
) -> RealismResult:
    """Measure the synthetic rows of ``world`` and the real rows of ``real_paths``; write the report.

    Interrupted (SIGINT, or SIGTERM turned into it by the CLI), it writes what it measured so far
    and re-raises.
    """
    if world is None and not real_paths:
        raise ConfigError("give a world (--world) or real mosaics (--real), or both")
    metadata: dict[str, Any] = {
        "config": config.model_dump(mode="json"),
        "threads": set_threads(config.threads),
        "load_average_1min_at_start": _load_average(),
        "cpus": os.cpu_count(),
    }
    rows: list[RealismRow] = []
    start = time.perf_counter()
    try:
        tile_px: tuple[int, int] = tuple(config.tile_px) if config.tile_px is not None else (640, 480)  # type: ignore[assignment]
        if world is not None:
            metadata["world"] = str(getattr(world, "root", "world"))
            tile = world.landmark_tile(world.grid.landmarks[0])
            tile_px = (int(tile.shape[1]), int(tile.shape[0]))
            # Row by row: an interrupted run keeps what it measured.
            for row in iter_synthetic_rows(world, config, progress=progress, metadata=metadata):
                rows.append(row)
        if real_paths:
            for row in iter_real_rows(
                real_paths, config, years=real_years, tile_px=tile_px, progress=progress, metadata=metadata
            ):
                rows.append(row)
    except KeyboardInterrupt:
        metadata["interrupted"] = True
        if rows:
            _finish(rows, metadata, config, out_dir, start)
        raise
    return _finish(rows, metadata, config, out_dir, start)


def _finish(
    rows: list[RealismRow], metadata: dict[str, Any], config: RealismConfig, out_dir: str | Path, start: float
) -> RealismResult:
    metadata["wall_time_s"] = time.perf_counter() - start
    metadata["load_average_1min_at_end"] = _load_average()
    result = RealismResult(rows, verdicts(rows, config.tolerance), metadata)
    write_report(result, out_dir, tolerance=config.tolerance)
    return result


def _load_average() -> float | None:
    try:
        return float(os.getloadavg()[0])
    except OSError:  # pragma: no cover - not on every platform
        return None


__all__ = [
    "DEFAULT_EPOCHS",
    "MATCHERS",
    "TOLERANCE",
    "MatcherSpec",
    "Pose",
    "RealismConfig",
    "RealismResult",
    "RealismRow",
    "Verdict",
    "chance_ratios",
    "draw_poses",
    "iter_real_rows",
    "iter_synthetic_rows",
    "markdown_table",
    "matcher_spec",
    "plot_ratios",
    "real_rows",
    "real_summary",
    "real_trend",
    "run_realism",
    "synthetic_rows",
    "verdicts",
    "write_report",
    "year_of",
]
