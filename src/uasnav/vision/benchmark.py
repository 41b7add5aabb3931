"""The vision benchmark: recognition accuracy, false accepts, centring error and latency.

Test set: for each flight condition and each sample, a landmark ``L`` and a pose jittered around
it (offset uniform up to half the grid spacing on each axis, altitude ±20 % = footprint scale
0.8..1.2, heading ±5° north-up or ±180° heading-free), rendered as the exact nadir view of the
condition's ground mosaic, then the condition's image-space effects
(:func:`uasnav.image_effects.apply_image_effects`). The frame's features are extracted once and
scored three ways:

* **4-neighbour decision** (the paper's): candidates are a neighbour ``P`` of ``L`` (where the
  vehicle came from) and ``P``'s neighbours, which include ``L``. Scored for the full decision
  rule (accepted and right), and — to compare with the paper — for "most raw matches" and "most
  verified inliers" among the same candidates.
* **false accept**: candidates are ``L``'s neighbours without ``L``: any answer is wrong.
* **relocalisation**: retrieval + verification over all landmarks.

Ground truth: the nearest landmark to the vehicle is ``L`` by construction; the true offset is the
vehicle position minus ``L``'s centre. Latency is the 4-neighbour decision's (extract + match of
5 candidates), with the OpenCV / torch thread counts recorded.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError, UasnavError, VisionError
from uasnav.frames import wrap_angle_rad
from uasnav.perturbation import CONDITIONS, ImageEffects, Perturbation
from uasnav.world.grid import LandmarkGrid
from uasnav.world.mosaic import Mosaic

logger = logging.getLogger(__name__)

#: The aims of issue 4, checked for every (backend, condition).
AIM_TOP1 = 0.99
AIM_FALSE_ACCEPT = 0.01
AIM_MEDIAN_CENTRE_ERROR_M = 0.5
AIM_LATENCY_S = 0.100


@dataclass
class BenchSource:
    """What the benchmark renders from: a grid, reference tiles and per-condition ground mosaics."""

    name: str
    grid: LandmarkGrid
    tile_footprint_m: tuple[float, float]
    tile_size_px: tuple[int, int]
    load_tile_rgb: Callable[[str], NDArray[np.uint8]]
    flight_mosaic: Callable[[str], Mosaic]
    image_effects: Callable[[str], ImageEffects]
    conditions: tuple[str, ...]
    source_key: str
    cache_dir: Path | None = None

    @property
    def tile_gsd_m(self) -> float:
        return self.tile_footprint_m[0] / self.tile_size_px[0]


def source_from_world(world: Any, conditions: Sequence[str] | None = None) -> BenchSource:
    """A benchmark source over a :class:`uasnav.world.World` and its flight conditions."""
    from uasnav.vision.world_adapter import world_tiles

    tiles = world_tiles(world)
    names = tuple(conditions) if conditions else tuple(n for n in world.condition_names if n != "reference")
    if not names:
        names = ("reference",)
    for name in names:
        if name not in CONDITIONS and name not in world.condition_names:
            raise ConfigError(
                f"unknown condition {name!r}; this world has {', '.join(world.condition_names)}"
            )
    mosaics: dict[str, Mosaic] = {}

    def flight(name: str) -> Mosaic:
        if name not in mosaics:
            mosaics.clear()  # one condition at a time: mosaics are large
            mosaics[name] = world.mosaic(name)
        return mosaics[name]

    def effects(name: str) -> ImageEffects:
        perturbation: Perturbation = CONDITIONS[name] if name in CONDITIONS else world.condition(name)
        return perturbation.image

    first = tiles.load_tile_rgb(tiles.landmark_ids[0])
    return BenchSource(
        name=str(getattr(world, "root", "world")),
        grid=world.grid,
        tile_footprint_m=tiles.footprint_m,
        tile_size_px=(int(first.shape[1]), int(first.shape[0])),
        load_tile_rgb=tiles.load_tile_rgb,
        flight_mosaic=flight,
        image_effects=effects,
        conditions=names,
        source_key=tiles.source_key,
        cache_dir=tiles.cache_dir,
    )


def source_from_mosaic_pair(
    path_a: str | Path,
    path_b: str | Path,
    *,
    tile_size_px: tuple[int, int] = (256, 192),
    spacing_tiles: float = 2.4,
) -> BenchSource:
    """A benchmark over two co-registered mosaics: tiles from A (reference), flights over B.

    The landmark grid is laid over the area both cover, at the mosaics' native GSD: tiles of
    ``tile_size_px``, spaced by the tile size over ``spacing_tiles`` (2.4 as in the default world,
    96 m tiles on a 40 m grid). Condition ``"date-b"`` flies over B (real change between the
    dates); ``"date-a"`` over A itself (jitter only, a sanity baseline).
    """
    import hashlib

    from uasnav.world.mosaic_io import load_mosaic

    mosaic_a = load_mosaic(path_a)
    mosaic_b = load_mosaic(path_b, origin=mosaic_a.georef.origin)
    gsd_m = mosaic_a.gsd_m
    footprint = (tile_size_px[0] * gsd_m, tile_size_px[1] * gsd_m)
    ea0, na0, ea1, na1 = mosaic_a.bounds_enu_m()
    eb0, nb0, eb1, nb1 = mosaic_b.bounds_enu_m()
    east0, north0, east1, north1 = max(ea0, eb0), max(na0, nb0), min(ea1, eb1), min(na1, nb1)
    spacing = (footprint[0] / spacing_tiles, footprint[1] / spacing_tiles)
    # Room for the largest jittered view (offset half a spacing, altitude +20 %, any heading).
    reach = 0.5 * math.hypot(footprint[0], footprint[1]) * 1.2 + 0.5 * max(spacing)
    cols = int((east1 - east0 - 2 * reach) // spacing[0]) + 1
    rows = int((north1 - north0 - 2 * reach) // spacing[1]) + 1
    if cols < 3 or rows < 3:
        raise ConfigError(
            f"the common area of the two mosaics ({east1 - east0:.0f} m x {north1 - north0:.0f} m) holds only a "
            f"{cols} x {rows} grid of {footprint[0]:.0f} m tiles; use smaller --pair-tile-px"
        )
    grid = LandmarkGrid(
        rows=rows,
        cols=cols,
        spacing_east_m=spacing[0],
        spacing_north_m=spacing[1],
        center_east_m=(east0 + east1) / 2.0,
        center_north_m=(north0 + north1) / 2.0,
    )

    def tile(landmark_id: str) -> NDArray[np.uint8]:
        lm = grid.landmark(landmark_id)
        return mosaic_a.view(lm.center_east_m, lm.center_north_m, footprint_m=footprint, size_px=tile_size_px)

    digest = hashlib.sha256()
    for path in (path_a, path_b):
        digest.update(Path(path).read_bytes())
    digest.update(json.dumps([tile_size_px, spacing_tiles]).encode())
    return BenchSource(
        name=f"{Path(path_a).name} -> {Path(path_b).name}",
        grid=grid,
        tile_footprint_m=footprint,
        tile_size_px=tile_size_px,
        load_tile_rgb=tile,
        flight_mosaic=lambda name: mosaic_b if name == "date-b" else mosaic_a,
        image_effects=lambda name: ImageEffects(),
        conditions=("date-a", "date-b"),
        source_key=digest.hexdigest(),
    )


@dataclass(frozen=True)
class Sample:
    """One observation: the true landmark, the vehicle pose and the candidate sets."""

    condition: str
    index: int
    landmark_id: str
    east_m: float
    north_m: float
    true_offset_east_m: float
    true_offset_north_m: float
    heading_ned_rad: float
    scale: float
    previous_id: str
    candidates: tuple[str, ...]
    false_candidates: tuple[str, ...]


def draw_samples(
    grid: LandmarkGrid,
    condition: str,
    count: int,
    rng: np.random.Generator,
    *,
    heading_free: bool,
    jitter: float = 1.0,
    scale_range: tuple[float, float] = (0.8, 1.2),
) -> list[Sample]:
    """``count`` seeded samples; landmarks with at least one neighbour only."""
    samples = []
    landmarks = grid.landmarks
    for index in range(count):
        lm = landmarks[int(rng.integers(len(landmarks)))]
        neighbours = list(grid.neighbours(lm).values())
        if not neighbours:
            raise ConfigError(f"grid {grid.rows}x{grid.cols} has landmarks without neighbours")
        d_east = float(rng.uniform(-0.5, 0.5) * grid.spacing_east_m * jitter)
        d_north = float(rng.uniform(-0.5, 0.5) * grid.spacing_north_m * jitter)
        heading = (
            float(rng.uniform(-math.pi, math.pi))
            if heading_free
            else float(rng.uniform(-1, 1) * math.radians(5))
        )
        scale = float(rng.uniform(*scale_range))
        previous = neighbours[int(rng.integers(len(neighbours)))]
        candidates = (previous.id, *(n.id for n in grid.neighbours(previous).values()))
        samples.append(
            Sample(
                condition=condition,
                index=index,
                landmark_id=lm.id,
                east_m=lm.center_east_m + d_east,
                north_m=lm.center_north_m + d_north,
                true_offset_east_m=d_east,
                true_offset_north_m=d_north,
                heading_ned_rad=heading,
                scale=scale,
                previous_id=previous.id,
                candidates=candidates,
                false_candidates=tuple(n.id for n in neighbours),
            )
        )
    return samples


@dataclass
class SampleOutcome:
    backend: str
    condition: str
    index: int
    landmark_id: str
    decision_id: str
    decision_correct: bool
    raw_matches_correct: bool
    max_inliers_correct: bool
    false_accept: bool
    relocalise_id: str
    relocalise_correct: bool
    centre_error_m: float
    heading_error_rad: float
    extract_s: float
    match_s: float
    reason: str


@dataclass
class BenchConfig:
    backends: tuple[str, ...] = ("sift", "orb", "xfeat")
    conditions: tuple[str, ...] | None = None
    samples: int = 20
    heading_free: bool = False
    compass: bool = False  # give the recogniser the true heading (de-rotation), as a compass would
    altimeter: bool = False  # give it the live frame's GSD, as altitude x a calibrated camera would
    relocalise_every: int = 2
    seed: int = 0
    threads: int = 2
    progress: bool = True
    recognizer_overrides: dict[str, Any] = field(default_factory=dict)
    #: Named recogniser configs beyond the built-in presets (parameter sweeps); looked up first.
    extra_presets: dict[str, Any] = field(default_factory=dict)


def _render(
    source: BenchSource, sample: Sample, mosaic: Mosaic, rng: np.random.Generator
) -> NDArray[np.uint8]:
    from uasnav.image_effects import apply_image_effects

    footprint = (source.tile_footprint_m[0] * sample.scale, source.tile_footprint_m[1] * sample.scale)
    rgb = mosaic.view(
        sample.east_m,
        sample.north_m,
        heading_ned_rad=sample.heading_ned_rad,
        footprint_m=footprint,
        size_px=source.tile_size_px,
    )
    bgr = np.ascontiguousarray(rgb[..., ::-1])
    return apply_image_effects(bgr, source.image_effects(sample.condition), rng, order="bgr")


def _load_average() -> float | None:
    """1-minute load average (other work on a shared machine inflates latency)."""
    import os

    try:
        return float(os.getloadavg()[0])
    except OSError:  # pragma: no cover - not on every platform
        return None


def _set_threads(threads: int) -> dict[str, int]:
    import cv2

    cv2.setNumThreads(threads)
    used = {"opencv_threads": cv2.getNumThreads()}
    try:
        import torch

        torch.set_num_threads(threads)
        used["torch_threads"] = torch.get_num_threads()
    except ModuleNotFoundError:  # pragma: no cover - torch is a core dependency
        pass
    return used


def run_benchmark(source: BenchSource, config: BenchConfig) -> tuple[list[SampleOutcome], dict[str, Any]]:
    """Run every backend over every condition; per-sample outcomes and run metadata."""
    from uasnav.vision.recognizer import LandmarkRecognizer, preset
    from uasnav.vision.relocalise import Relocaliser

    threads = _set_threads(config.threads)
    load_before = _load_average()
    conditions = config.conditions if config.conditions else source.conditions
    root = np.random.SeedSequence(config.seed)
    condition_seeds = dict(zip(conditions, root.spawn(len(conditions)), strict=True))
    # The same samples (poses, noise) for every backend: differences are the backends'.
    samples = {
        name: draw_samples(
            source.grid,
            name,
            config.samples,
            np.random.default_rng(condition_seeds[name].spawn(1)[0]),
            heading_free=config.heading_free,
        )
        for name in conditions
    }
    recognizers = {}
    build_s = {}
    for backend in config.backends:
        base = config.extra_presets[backend] if backend in config.extra_presets else preset(backend)
        recognizer_config = base.replaced(
            cell_half_extent_m=(source.grid.spacing_east_m / 2.0, source.grid.spacing_north_m / 2.0),
            **config.recognizer_overrides,
        )
        start = time.perf_counter()
        recognizers[backend] = LandmarkRecognizer.from_tiles(
            source.load_tile_rgb,
            [lm.id for lm in source.grid.landmarks],
            gsd_m=source.tile_gsd_m,
            config=recognizer_config,
            centers_enu_m={lm.id: lm.center_enu_m for lm in source.grid.landmarks},
            cache_dir=source.cache_dir,
            source_key=source.source_key,
            progress=config.progress,
        )
        build_s[backend] = time.perf_counter() - start
        # Warm-up: the first call of a learned backend allocates; it is not a decision's cost.
        first = source.load_tile_rgb(source.grid.landmarks[0].id)
        recognizers[backend].extract(np.ascontiguousarray(first[..., ::-1]))
    relocalisers = {name: Relocaliser(rec) for name, rec in recognizers.items()}

    total = len(conditions) * config.samples
    progress = None
    if config.progress:
        from tqdm import tqdm

        progress = tqdm(total=total, desc="vision benchmark", unit="frame")
    outcomes: list[SampleOutcome] = []
    skipped: dict[str, str] = {}
    for name in conditions:
        try:
            mosaic = source.flight_mosaic(name)
        except UasnavError as error:
            # One condition the world cannot render must not throw away the others' results.
            logger.warning("skipping condition %r: %s", name, error)
            skipped[name] = str(error)
            if progress is not None:
                progress.update(config.samples)
            continue
        frame_rng = np.random.default_rng(condition_seeds[name].spawn(2)[1])
        for sample in samples[name]:
            frame = _render(source, sample, mosaic, frame_rng)
            for backend, recognizer in recognizers.items():
                outcomes.append(
                    _score(
                        backend,
                        recognizer,
                        relocalisers[backend],
                        frame,
                        sample,
                        config,
                        source.grid,
                        source.tile_gsd_m,
                    )
                )
            if progress is not None:
                progress.update(1)
    if progress is not None:
        progress.close()
    load_after = _load_average()
    metadata = {
        "load_average_1min_at_start": load_before,
        "load_average_1min_at_end": load_after,
        "source": source.name,
        "grid": [source.grid.rows, source.grid.cols, source.grid.spacing_east_m, source.grid.spacing_north_m],
        "tile_footprint_m": list(source.tile_footprint_m),
        "tile_size_px": list(source.tile_size_px),
        "conditions": [c for c in conditions if c not in skipped],
        "skipped_conditions": skipped,
        "samples_per_condition": config.samples,
        "heading_free": config.heading_free,
        "compass": config.compass,
        "altimeter": config.altimeter,
        "seed": config.seed,
        "threads": threads,
        "reference_build_s": build_s,
        "presets": {b: json.loads(r.config.model_dump_json()) for b, r in recognizers.items()},
    }
    return outcomes, metadata


def _score(
    backend: str,
    recognizer: Any,
    relocaliser: Any,
    frame: NDArray[np.uint8],
    sample: Sample,
    config: BenchConfig,
    grid: LandmarkGrid,
    tile_gsd_m: float,
) -> SampleOutcome:
    heading = sample.heading_ned_rad if config.compass else None
    # The frame covers the tile footprint x the altitude ratio on as many pixels as a tile.
    gsd_m = tile_gsd_m * sample.scale if config.altimeter else None
    start = time.perf_counter()
    features, features_from_live, reason = recognizer.extract(frame, heading_ned_rad=heading)
    extracted = time.perf_counter()
    if features is None:
        return SampleOutcome(
            backend, sample.condition, sample.index, sample.landmark_id, "", False, False, False, False, "", False,
            math.nan, math.nan, extracted - start, 0.0, reason,
        )  # fmt: skip
    results = [
        recognizer.match_one(features, lid, features_from_live=features_from_live)
        for lid in sample.candidates
    ]
    recognition, reason = recognizer.decide(results, heading_ned_rad=heading, gsd_m=gsd_m)
    matched = time.perf_counter()
    decision_id = recognition.landmark_id if recognition is not None else ""
    by_matches = max(results, key=lambda r: r.num_matches).landmark_id
    by_inliers = max(results, key=lambda r: r.num_inliers).landmark_id
    centre_error = heading_error = math.nan
    if recognition is not None and decision_id == sample.landmark_id:
        best = recognition.best
        centre_error = math.hypot(
            best.offset_east_m - sample.true_offset_east_m, best.offset_north_m - sample.true_offset_north_m
        )
        heading_error = abs(wrap_angle_rad(best.heading_ned_rad - sample.heading_ned_rad))
    # False accept: the same frame against the true landmark's neighbours only (it is not there).
    false_results = [
        recognizer.match_one(features, lid, features_from_live=features_from_live)
        for lid in sample.false_candidates
    ]
    false_recognition, _ = recognizer.decide(false_results, heading_ned_rad=heading, gsd_m=gsd_m)
    relocalise_id = ""
    relocalise_correct = False
    if config.relocalise_every > 0 and sample.index % config.relocalise_every == 0:
        outcome = relocaliser.relocalise(frame, heading_ned_rad=heading, gsd_m=gsd_m)
        relocalise_id = outcome.recognition.landmark_id if outcome.recognition is not None else "-"
        relocalise_correct = relocalise_id == sample.landmark_id
    return SampleOutcome(
        backend=backend,
        condition=sample.condition,
        index=sample.index,
        landmark_id=sample.landmark_id,
        decision_id=decision_id,
        decision_correct=decision_id == sample.landmark_id,
        raw_matches_correct=by_matches == sample.landmark_id,
        max_inliers_correct=by_inliers == sample.landmark_id,
        false_accept=false_recognition is not None,
        relocalise_id=relocalise_id,
        relocalise_correct=relocalise_correct,
        centre_error_m=centre_error,
        heading_error_rad=heading_error,
        extract_s=extracted - start,
        match_s=matched - extracted,
        reason=reason,
    )


def derive_cascade(outcomes: Sequence[SampleOutcome], first: str, second: str) -> list[SampleOutcome]:
    """Outcomes of the cascade ``first`` then ``second`` (:class:`CascadeRecognizer`), exactly.

    Both stages saw the same frames and candidates and are deterministic, so the cascade's
    decision is the first stage's when it accepted, else the second's; its latency is the first
    stage's plus, when the first rejected, the second's.
    """
    by_key = {(o.backend, o.condition, o.index): o for o in outcomes}
    derived = []
    for o in outcomes:
        if o.backend != first:
            continue
        other = by_key.get((second, o.condition, o.index))
        if other is None:
            continue
        use = o if o.decision_id else other
        relocalise = o if o.relocalise_id not in ("", "-") else other
        # On the false candidate set the second stage runs only when the first rejected.
        false_accept = o.false_accept or other.false_accept
        derived.append(
            SampleOutcome(
                backend=f"{first}>{second}",
                condition=o.condition,
                index=o.index,
                landmark_id=o.landmark_id,
                decision_id=use.decision_id,
                decision_correct=use.decision_correct,
                raw_matches_correct=use.raw_matches_correct,
                max_inliers_correct=use.max_inliers_correct,
                false_accept=false_accept,
                relocalise_id=relocalise.relocalise_id if o.relocalise_id else "",
                relocalise_correct=relocalise.relocalise_correct if o.relocalise_id else False,
                centre_error_m=use.centre_error_m,
                heading_error_rad=use.heading_error_rad,
                extract_s=o.extract_s + (other.extract_s if not o.decision_id else 0.0),
                match_s=o.match_s + (other.match_s if not o.decision_id else 0.0),
                reason=use.reason,
            )
        )
    return derived


# --- summaries ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Summary:
    backend: str
    condition: str
    samples: int
    top1_4n: float
    accepted: float
    top1_raw_matches: float
    top1_max_inliers: float
    false_accept: float
    relocalise_top1: float
    relocalise_samples: int
    centre_error_median_m: float
    centre_error_p95_m: float
    heading_error_median_rad: float
    heading_error_p95_rad: float
    extract_ms: float
    match_ms: float
    decision_ms: float

    @property
    def aims_met(self) -> dict[str, bool]:
        return {
            "top1": self.top1_4n >= AIM_TOP1,
            "false_accept": self.false_accept < AIM_FALSE_ACCEPT,
            "centre_error": self.centre_error_median_m < AIM_MEDIAN_CENTRE_ERROR_M,
            "latency": self.decision_ms < AIM_LATENCY_S * 1e3,
        }


def _nan_percentile(values: list[float], q: float) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.percentile(finite, q)) if finite else math.nan


def summarise(outcomes: Sequence[SampleOutcome], group_by_condition: bool = True) -> list[Summary]:
    groups: dict[tuple[str, str], list[SampleOutcome]] = {}
    for o in outcomes:
        key = (o.backend, o.condition if group_by_condition else "all")
        groups.setdefault(key, []).append(o)
    summaries = []
    for (backend, condition), items in groups.items():
        n = len(items)
        relocalised = [o for o in items if o.relocalise_id != ""]
        summaries.append(
            Summary(
                backend=backend,
                condition=condition,
                samples=n,
                top1_4n=sum(o.decision_correct for o in items) / n,
                accepted=sum(o.decision_id != "" for o in items) / n,
                top1_raw_matches=sum(o.raw_matches_correct for o in items) / n,
                top1_max_inliers=sum(o.max_inliers_correct for o in items) / n,
                false_accept=sum(o.false_accept for o in items) / n,
                relocalise_top1=(sum(o.relocalise_correct for o in relocalised) / len(relocalised))
                if relocalised
                else math.nan,
                relocalise_samples=len(relocalised),
                centre_error_median_m=_nan_percentile([o.centre_error_m for o in items], 50),
                centre_error_p95_m=_nan_percentile([o.centre_error_m for o in items], 95),
                heading_error_median_rad=_nan_percentile([o.heading_error_rad for o in items], 50),
                heading_error_p95_rad=_nan_percentile([o.heading_error_rad for o in items], 95),
                extract_ms=1e3 * float(np.median([o.extract_s for o in items])),
                match_ms=1e3 * float(np.median([o.match_s for o in items])),
                decision_ms=1e3 * float(np.median([o.extract_s + o.match_s for o in items])),
            )
        )
    return summaries


def markdown_table(summaries: Sequence[Summary]) -> str:
    header = (
        "| backend | condition | n | top-1 4-nbr | raw-match rule | max-inlier rule | false accept | "
        "reloc top-1 | centre err median / p95 (m) | heading err median / p95 (deg) | extract / match / total (ms) | aims |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for s in summaries:
        missed = [k for k, ok in s.aims_met.items() if not ok]
        rows.append(
            f"| {s.backend} | {s.condition} | {s.samples} | {100 * s.top1_4n:.1f} % | {100 * s.top1_raw_matches:.1f} % | "
            f"{100 * s.top1_max_inliers:.1f} % | {100 * s.false_accept:.1f} % | "
            f"{'' if math.isnan(s.relocalise_top1) else f'{100 * s.relocalise_top1:.0f} % ({s.relocalise_samples})'} | "
            f"{s.centre_error_median_m:.2f} / {s.centre_error_p95_m:.2f} | "
            f"{math.degrees(s.heading_error_median_rad):.2f} / {math.degrees(s.heading_error_p95_rad):.2f} | "
            f"{s.extract_ms:.0f} / {s.match_ms:.0f} / {s.decision_ms:.0f} | "
            f"{'met' if not missed else 'NOT MET: ' + ', '.join(missed)} |"
        )
    return header + "\n".join(rows) + "\n"


def write_report(outcomes: Sequence[SampleOutcome], metadata: dict[str, Any], out_dir: str | Path) -> Path:
    """CSV of samples and summaries, ``summary.md``, ``result.json`` and plots under ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not outcomes:
        raise VisionError("the benchmark produced no outcomes to report")
    with (out / "samples.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(asdict(outcomes[0])))
        writer.writeheader()
        for o in outcomes:
            writer.writerow(asdict(o))
    per_condition = summarise(outcomes)
    overall = summarise(outcomes, group_by_condition=False)
    with (out / "summary.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=[*asdict(per_condition[0]), "aims_missed"])
        writer.writeheader()
        for s in [*per_condition, *overall]:
            writer.writerow(
                {**asdict(s), "aims_missed": ";".join(k for k, ok in s.aims_met.items() if not ok)}
            )
    aims_text = _aims_text(per_condition)
    text = (
        f"# Vision benchmark: {metadata['source']}\n\n"
        f"{metadata['samples_per_condition']} samples per condition, heading "
        f"{'free (±180°)' if metadata['heading_free'] else 'north-up (±5°)'}, "
        f"{'compass heading given (frames de-rotated)' if metadata['compass'] else 'no compass'}, "
        f"{'altimeter GSD given' if metadata.get('altimeter') else 'no altimeter'}, seed {metadata['seed']}, "
        f"threads {metadata['threads']}, load average {metadata['load_average_1min_at_start']} -> "
        f"{metadata['load_average_1min_at_end']} on {os.cpu_count()} CPUs.\n\n## Overall\n\n{markdown_table(overall)}\n"
        f"## Per condition\n\n{markdown_table(per_condition)}\n## Aims\n\n{aims_text}\n"
        + "".join(
            f"\n**Skipped condition {name}**: {why}\n"
            for name, why in metadata.get("skipped_conditions", {}).items()
        )
    )
    (out / "summary.md").write_text(text, encoding="utf-8")
    result = {
        "schema_version": 1,
        "kind": "vision-benchmark",
        "metadata": metadata,
        "overall": [asdict(s) | {"aims_met": s.aims_met} for s in overall],
        "per_condition": [asdict(s) | {"aims_met": s.aims_met} for s in per_condition],
    }
    (out / "result.json").write_text(json.dumps(result, indent=2, default=float), encoding="utf-8")
    _plots(outcomes, per_condition, out)
    return out


def _aims_text(per_condition: Sequence[Summary]) -> str:
    lines = []
    for backend in sorted({s.backend for s in per_condition}):
        rows = [s for s in per_condition if s.backend == backend]
        failing = {
            k: [s.condition for s in rows if not s.aims_met[k]]
            for k in ("top1", "false_accept", "centre_error", "latency")
        }
        if not any(failing.values()):
            lines.append(f"- **{backend}**: every aim met in every condition.")
        else:
            parts = [
                f"{k} not met in {len(v)}/{len(rows)} conditions ({', '.join(v[:4])}{'...' if len(v) > 4 else ''})"
                for k, v in failing.items()
                if v
            ]
            lines.append(f"- **{backend}**: " + "; ".join(parts) + ".")
    return "\n".join(lines) + "\n"


def _plots(outcomes: Sequence[SampleOutcome], per_condition: Sequence[Summary], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    backends = sorted({s.backend for s in per_condition})
    conditions = list(dict.fromkeys(s.condition for s in per_condition))
    width = 0.8 / max(len(backends), 1)
    fig, ax = plt.subplots(figsize=(min(16.0, max(8.0, 0.12 * len(conditions) * len(backends))), 4.5))
    for i, backend in enumerate(backends):
        values = [
            next((100 * s.top1_4n for s in per_condition if s.backend == backend and s.condition == c), 0.0)
            for c in conditions
        ]
        ax.bar(np.arange(len(conditions)) + i * width, values, width, label=backend)
    ax.axhline(100 * AIM_TOP1, color="k", linestyle="--", linewidth=0.8, label="aim 99 %")
    ax.set_xticks(
        np.arange(len(conditions)) + 0.4 - width / 2, conditions, rotation=70, ha="right", fontsize=7
    )
    ax.set_ylabel("4-neighbour top-1 (%)")
    ax.set_ylim(0, 101)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "top1_by_condition.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    for backend in backends:
        errors = np.sort(
            [o.centre_error_m for o in outcomes if o.backend == backend and math.isfinite(o.centre_error_m)]
        )
        if errors.size:
            ax.plot(errors, np.arange(1, errors.size + 1) / errors.size, label=backend)
    ax.axvline(AIM_MEDIAN_CENTRE_ERROR_M, color="k", linestyle="--", linewidth=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("centre-offset error (m)")
    ax.set_ylabel("fraction of correct decisions")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "centre_error_cdf.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    extract = [float(np.median([o.extract_s for o in outcomes if o.backend == b])) * 1e3 for b in backends]
    match = [float(np.median([o.match_s for o in outcomes if o.backend == b])) * 1e3 for b in backends]
    ax.bar(backends, extract, label="extract")
    ax.bar(backends, match, bottom=extract, label="match + verify (5 candidates)")
    ax.axhline(AIM_LATENCY_S * 1e3, color="k", linestyle="--", linewidth=0.8, label="aim 100 ms")
    ax.set_ylabel("median ms per decision")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "latency.png", dpi=110)
    plt.close(fig)


__all__ = [
    "BenchConfig",
    "BenchSource",
    "Sample",
    "SampleOutcome",
    "Summary",
    "derive_cascade",
    "draw_samples",
    "markdown_table",
    "run_benchmark",
    "source_from_mosaic_pair",
    "source_from_world",
    "summarise",
    "write_report",
]
