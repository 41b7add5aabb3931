"""Run recognisers over seeded frames and score every decision (single frames and fused transits).

Every backend sees the same samples (poses, image noise); one preparation of each frame
(features, or the dense field) is scored three ways — the 4-neighbour decision, the false
candidate set without the true landmark, and optionally relocalisation over all landmarks. The
latency of a decision is that preparation plus the matching of the 4-neighbour candidates.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError, UasnavError
from uasnav.frames import wrap_angle_rad
from uasnav.vision.bench.sampling import Sample, Transit, draw_samples, draw_transits
from uasnav.vision.bench.sources import BenchSource
from uasnav.world.grid import LandmarkGrid

logger = logging.getLogger(__name__)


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
    #: An accepted answer (4-neighbour or false candidates) that places the vehicle more than
    #: WRONG_PLACE_FRACTION of the grid spacing from the truth: a recognition of the wrong place,
    #: not a cell edge missed by the metre an epoch's misregistration moves the truth.
    wrong_place: bool = False
    false_wrong_place: bool = False


@dataclass
class SequenceOutcome:
    """One transit: the fused decision after its last frame against the last frame alone."""

    backend: str
    condition: str
    index: int
    landmark_id: str
    frames: int
    fused_id: str
    fused_probability: float
    fused_correct: bool
    fused_false_accept: bool
    single_id: str
    single_correct: bool
    single_false_accept: bool
    frames_recognised: int
    fused_position_error_m: float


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
    #: Every backend's decision rule ("thresholds" or "calibrated"); None: each preset's own.
    decision: str | None = None
    #: Named recogniser configs beyond the built-in presets (parameter sweeps); looked up first.
    extra_presets: dict[str, Any] = field(default_factory=dict)
    #: Fused decisions over transits of this many frames (0: single frames only).
    sequence: int = 0
    sequence_step_fraction: float = 0.1
    fusion: Any = None  # a uasnav.vision.fusion.FusionConfig; None: its defaults
    #: Errors of the priors given to the recogniser (Gaussian, seeded per frame): the compass
    #: heading's std and the altimeter GSD's relative std.
    compass_sigma_rad: float = 0.0
    altimeter_sigma_fraction: float = 0.0
    #: The frames' footprint over the tile's (the altitude over the tiles' altitude): 0.8..1.2 by
    #: default; higher ranges give every frame more context than its tile holds.
    scale_range: tuple[float, float] = (0.8, 1.2)


def load_average() -> float | None:
    """1-minute load average (other work on a shared machine inflates latency)."""
    try:
        return float(os.getloadavg()[0])
    except OSError:  # pragma: no cover - not on every platform
        return None


def _recognisers(source: BenchSource, config: BenchConfig) -> tuple[dict[str, Any], dict[str, float]]:
    from uasnav.vision.recognizer import LandmarkRecognizer, preset

    recognizers = {}
    build_s = {}
    for backend in config.backends:
        base = config.extra_presets[backend] if backend in config.extra_presets else preset(backend)
        overrides = dict(config.recognizer_overrides)
        if config.decision is not None:
            overrides["decision"] = config.decision
        recognizer_config = base.replaced(
            cell_half_extent_m=(source.grid.spacing_east_m / 2.0, source.grid.spacing_north_m / 2.0),
            **overrides,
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
    return recognizers, build_s


def _metadata(
    source: BenchSource, config: BenchConfig, conditions: Sequence[str], recognizers: dict[str, Any]
) -> dict[str, Any]:
    from uasnav.vision.threads import thread_settings

    return {
        "source": source.name,
        "scene": source.scene,
        "grid": [source.grid.rows, source.grid.cols, source.grid.spacing_east_m, source.grid.spacing_north_m],
        "tile_footprint_m": list(source.tile_footprint_m),
        "tile_size_px": list(source.tile_size_px),
        "tile_gsd_m": source.tile_gsd_m,
        "conditions": list(conditions),
        "condition_gap_years": dict(source.condition_gap_years),
        "samples_per_condition": config.samples,
        "heading_free": config.heading_free,
        "compass": config.compass,
        "altimeter": config.altimeter,
        "compass_sigma_deg": math.degrees(config.compass_sigma_rad),
        "altimeter_sigma_fraction": config.altimeter_sigma_fraction,
        "seed": config.seed,
        "decision": config.decision or "preset",
        "scale_range": list(config.scale_range),
        "sequence": config.sequence,
        "threads": thread_settings(),
        "cpus": os.cpu_count(),
        "presets": {b: json.loads(r.config.model_dump_json()) for b, r in recognizers.items()},
    }


def bench_conditions(source: BenchSource, config: BenchConfig) -> tuple[str, ...]:
    """The conditions to run: the config's, each one the source has (ConfigError naming the valid ones)."""
    if not config.conditions:
        return tuple(source.conditions)
    unknown = [name for name in config.conditions if name not in source.conditions]
    if unknown:
        raise ConfigError(
            f"--conditions: unknown condition{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}; "
            f"choose from {', '.join(source.conditions)} (conditions are named by date)"
        )
    return tuple(config.conditions)


def run_benchmark(source: BenchSource, config: BenchConfig) -> tuple[list[SampleOutcome], dict[str, Any]]:
    """Run every backend over every condition; per-sample outcomes and run metadata."""
    from uasnav.vision.relocalise import Relocaliser
    from uasnav.vision.threads import set_threads

    set_threads(config.threads)
    load_before = load_average()
    conditions = bench_conditions(source, config)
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
            scale_range=config.scale_range,
        )
        for name in conditions
    }
    recognizers, build_s = _recognisers(source, config)
    relocalisers = (
        {name: Relocaliser(rec) for name, rec in recognizers.items()} if config.relocalise_every else {}
    )

    progress = _progress(config, len(conditions) * config.samples)
    outcomes: list[SampleOutcome] = []
    skipped: dict[str, str] = {}
    for name in conditions:
        try:
            mosaic = source.flight_mosaic(name) if source.render_frame is None else None
        except UasnavError as error:
            # One condition the world cannot render must not throw away the others' results.
            logger.warning("skipping condition %r: %s", name, error)
            skipped[name] = str(error)
            if progress is not None:
                progress.update(config.samples)
            continue
        frame_rng = np.random.default_rng(condition_seeds[name].spawn(2)[1])
        for sample in samples[name]:
            frame = source.frame(
                sample.east_m, sample.north_m, sample.heading_ned_rad, sample.scale, name, mosaic, frame_rng
            )
            for backend, recognizer in recognizers.items():
                outcomes.append(
                    score_sample(
                        backend,
                        recognizer,
                        relocalisers.get(backend),
                        frame,
                        sample,
                        config,
                        source.tile_gsd_m,
                        source.grid,
                    )
                )
            if progress is not None:
                progress.update(1)
    if progress is not None:
        progress.close()
    metadata = _metadata(source, config, [c for c in conditions if c not in skipped], recognizers)
    metadata.update(
        load_average_1min_at_start=load_before,
        load_average_1min_at_end=load_average(),
        skipped_conditions=skipped,
        reference_build_s=build_s,
    )
    return outcomes, metadata


def _progress(config: BenchConfig, total: int) -> Any:
    if not config.progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc="vision benchmark", unit="frame")


def _priors(config: BenchConfig, sample: Sample, tile_gsd_m: float) -> tuple[float | None, float | None]:
    """The compass heading and live GSD the recogniser is given (with the configured errors)."""
    rng = np.random.default_rng([config.seed, sample.index, sum(map(ord, sample.condition))])
    heading_error, scale_error = rng.normal(0.0, 1.0, 2)
    heading = sample.heading_ned_rad + config.compass_sigma_rad * heading_error if config.compass else None
    # The frame covers the tile footprint x the altitude ratio on as many pixels as a tile.
    gsd_m = (
        tile_gsd_m * sample.scale * (1.0 + config.altimeter_sigma_fraction * scale_error)
        if config.altimeter
        else None
    )
    return heading, gsd_m


#: An answer placing the vehicle farther than this (x the smaller grid spacing) from the truth is
#: a recognition of the wrong place.
WRONG_PLACE_FRACTION = 0.25


def is_wrong_place(recognition: Any, sample: Sample, grid: LandmarkGrid) -> bool:
    """Whether an answer places the vehicle more than WRONG_PLACE_FRACTION of a spacing from the truth."""
    if recognition is None:
        return False
    lm = grid.landmark(recognition.best.landmark_id)
    error = math.hypot(
        lm.center_east_m + recognition.best.offset_east_m - sample.east_m,
        lm.center_north_m + recognition.best.offset_north_m - sample.north_m,
    )
    return not error <= WRONG_PLACE_FRACTION * min(grid.spacing_east_m, grid.spacing_north_m)


#: Ground truth is known to one tile pixel (the NAIP dates are co-registered "to within one
#: pixel"): an answer whose cell holds the vehicle within this much is not wrong.
TRUTH_TOLERANCE_PX = 1.0


def answer_is_right(answer_id: str, sample: Sample, grid: LandmarkGrid, tolerance_m: float) -> bool:
    """The true landmark, or one whose cell the vehicle is within ``tolerance_m`` of (a cell edge)."""
    if answer_id == sample.landmark_id:
        return True
    if not answer_id:
        return False
    lm = grid.landmark(answer_id)
    return (
        abs(sample.east_m - lm.center_east_m) <= grid.spacing_east_m / 2.0 + tolerance_m
        and abs(sample.north_m - lm.center_north_m) <= grid.spacing_north_m / 2.0 + tolerance_m
    )


def score_sample(
    backend: str,
    recognizer: Any,
    relocaliser: Any,
    frame: NDArray[np.uint8],
    sample: Sample,
    config: BenchConfig,
    tile_gsd_m: float,
    grid: LandmarkGrid,
) -> SampleOutcome:
    """One frame against its 4-neighbour candidates, its false candidates and (maybe) all landmarks.

    An answer for a vehicle within :data:`TRUTH_TOLERANCE_PX` tile pixels of the
    answered landmark's cell is not counted wrong (the truth is no better than that).
    """
    tolerance_m = TRUTH_TOLERANCE_PX * tile_gsd_m
    heading, gsd_m = _priors(config, sample, tile_gsd_m)
    start = time.perf_counter()
    prepared, reason = recognizer.prepare(frame, heading_ned_rad=heading, gsd_m=gsd_m)
    extracted = time.perf_counter()
    if prepared is None:
        return SampleOutcome(
            backend, sample.condition, sample.index, sample.landmark_id, "", False, False, False, False, "", False,
            math.nan, math.nan, extracted - start, 0.0, reason,
        )  # fmt: skip
    recognition, reason, results = recognizer.verify(prepared, sample.candidates)
    matched = time.perf_counter()
    decision_id = recognition.landmark_id if recognition is not None else ""
    by_matches = max(results, key=lambda r: r.num_matches if r.num_matches else r.evidence).landmark_id
    by_inliers = max(results, key=lambda r: r.evidence).landmark_id
    centre_error = heading_error = math.nan
    if recognition is not None and decision_id == sample.landmark_id:
        # Centre errors are of the true landmark's answers (offsets from another centre differ).
        best = recognition.best
        centre_error = math.hypot(
            best.offset_east_m - sample.true_offset_east_m, best.offset_north_m - sample.true_offset_north_m
        )
        heading_error = abs(wrap_angle_rad(best.heading_ned_rad - sample.heading_ned_rad))
    # False accept: the same frame against the true landmark's neighbours only (it is not there).
    if prepared.dense is not None:
        prepared.dense.hypothesis = None  # chosen again on the false candidates alone
    false_recognition, _, _ = recognizer.verify(prepared, sample.false_candidates)
    false_accept = false_recognition is not None and not answer_is_right(
        false_recognition.landmark_id, sample, grid, tolerance_m
    )
    decision_correct = answer_is_right(decision_id, sample, grid, tolerance_m)
    wrong_place = not decision_correct and is_wrong_place(recognition, sample, grid)
    false_wrong_place = false_accept and is_wrong_place(false_recognition, sample, grid)
    relocalise_id = ""
    relocalise_correct = False
    if (
        relocaliser is not None
        and config.relocalise_every > 0
        and sample.index % config.relocalise_every == 0
    ):
        outcome = relocaliser.relocalise(frame, heading_ned_rad=heading, gsd_m=gsd_m)
        relocalise_id = outcome.recognition.landmark_id if outcome.recognition is not None else "-"
        relocalise_correct = relocalise_id == sample.landmark_id
    return SampleOutcome(
        backend=backend,
        condition=sample.condition,
        index=sample.index,
        landmark_id=sample.landmark_id,
        decision_id=decision_id,
        decision_correct=decision_correct,
        raw_matches_correct=by_matches == sample.landmark_id,
        max_inliers_correct=by_inliers == sample.landmark_id,
        false_accept=false_accept,
        relocalise_id=relocalise_id,
        relocalise_correct=relocalise_correct,
        centre_error_m=centre_error,
        heading_error_rad=heading_error,
        extract_s=extracted - start,
        match_s=matched - extracted,
        reason=reason,
        wrong_place=wrong_place,
        false_wrong_place=false_wrong_place,
    )


def run_sequences(source: BenchSource, config: BenchConfig) -> tuple[list[SequenceOutcome], dict[str, Any]]:
    """Fused decisions over transits of ``config.sequence`` frames (:mod:`uasnav.vision.fusion`).

    Each frame of a transit is recognised against the candidates around where the vehicle came
    from (the navigator's candidates); the filter links the frames by the *measured* velocity.
    Scored after the last frame: the fused landmark against the truth, and the last frame's own
    decision (the single-frame baseline on the same frames). A fused false accept is an accepted
    fused landmark that is not the one the vehicle is over.
    """
    from uasnav.vision.fusion import FusionConfig, LandmarkFilter
    from uasnav.vision.threads import set_threads

    set_threads(config.threads)
    load_before = load_average()
    conditions = bench_conditions(source, config)
    fusion = config.fusion if config.fusion is not None else FusionConfig()
    root = np.random.SeedSequence([config.seed, 1])
    condition_seeds = dict(zip(conditions, root.spawn(len(conditions)), strict=True))
    recognizers, _ = _recognisers(source, config)
    progress = _progress(config, len(conditions) * config.samples)
    outcomes: list[SequenceOutcome] = []
    for name in conditions:
        mosaic = source.flight_mosaic(name) if source.render_frame is None else None
        rng = np.random.default_rng(condition_seeds[name].spawn(1)[0])
        transits = draw_transits(
            source.grid,
            name,
            config.samples,
            config.sequence,
            rng,
            step_fraction=config.sequence_step_fraction,
            heading_free=config.heading_free,
            scale_range=config.scale_range,
        )
        frame_rng = np.random.default_rng(condition_seeds[name].spawn(2)[1])
        for transit in transits:
            frames = [
                source.frame(s.east_m, s.north_m, s.heading_ned_rad, s.scale, name, mosaic, frame_rng)
                for s in transit.frames
            ]
            for backend, recognizer in recognizers.items():
                outcomes.append(
                    _score_transit(
                        backend,
                        recognizer,
                        LandmarkFilter(source.grid, fusion),
                        frames,
                        transit,
                        config,
                        source,
                    )
                )
            if progress is not None:
                progress.update(1)
    if progress is not None:
        progress.close()
    metadata = _metadata(source, config, conditions, recognizers)
    metadata.update(
        load_average_1min_at_start=load_before,
        load_average_1min_at_end=load_average(),
        fusion=json.loads(fusion.model_dump_json()),
    )
    return outcomes, metadata


def _score_transit(
    backend: str,
    recognizer: Any,
    fused: Any,
    frames: Sequence[NDArray[np.uint8]],
    transit: Transit,
    config: BenchConfig,
    source: BenchSource,
) -> SequenceOutcome:
    recognised = 0
    decision = None
    last_recognition = None
    for frame, sample in zip(frames, transit.frames, strict=True):
        heading, gsd_m = _priors(config, sample, source.tile_gsd_m)
        prepared, _ = recognizer.prepare(frame, heading_ned_rad=heading, gsd_m=gsd_m)
        recognition = evidence = None
        if prepared is not None:
            # A refused frame's placement still counts, weighed by its likelihood ratio.
            recognition, _, _, evidence = recognizer.verify_with_evidence(prepared, sample.candidates)
        recognised += recognition is not None
        last_recognition = recognition
        decision = fused.step(
            transit.dt_s,
            transit.measured_velocity_en_m_s,
            recognition if recognition is not None else evidence,
        )
    assert decision is not None
    last = transit.frames[-1]
    fused_id = decision.landmark_id if decision.accepted else ""
    single_id = last_recognition.landmark_id if last_recognition is not None else ""
    tolerance_m = TRUTH_TOLERANCE_PX * source.tile_gsd_m
    fused_right = answer_is_right(fused_id, last, source.grid, tolerance_m)
    single_right = answer_is_right(single_id, last, source.grid, tolerance_m)
    return SequenceOutcome(
        backend=backend,
        condition=transit.condition,
        index=transit.index,
        landmark_id=transit.landmark_id,
        frames=len(frames),
        fused_id=fused_id,
        fused_probability=decision.probability,
        fused_correct=fused_right,
        fused_false_accept=bool(fused_id) and not fused_right,
        single_id=single_id,
        single_correct=single_right,
        single_false_accept=bool(single_id) and not single_right,
        frames_recognised=recognised,
        fused_position_error_m=math.hypot(
            decision.position_en_m[0] - last.east_m, decision.position_en_m[1] - last.north_m
        ),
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
                wrong_place=use.wrong_place,
                false_wrong_place=o.false_wrong_place or other.false_wrong_place,
            )
        )
    return derived


__all__ = [
    "BenchConfig",
    "SampleOutcome",
    "SequenceOutcome",
    "derive_cascade",
    "is_wrong_place",
    "load_average",
    "run_benchmark",
    "run_sequences",
    "score_sample",
]
