"""Pick the default recogniser by measurement: a sweep of backends and parameters.

Prints, per variant, 4-neighbour top-1, "best" (the strongest evidence on the right tile, accepted
or not), false accepts, centre error and the latency of one
decision (extract + match 5 candidates) on this machine, over a few conditions of a world, or
over real flight dates against a reference (per date and year gap). The full tables come from
``uasnav bench vision``. Latency is also given as a ratio to the ``sift`` preset when it is
among the variants (the machine is shared: ratios travel, absolute times do not).

    python benchmarks/vision.py --world WORLD [--conditions a,b] [--samples 12] [--threads 2]
    python benchmarks/vision.py --mosaic-a REF.tif --mosaic-b B1.tif [--mosaic-b B2.tif ...] --compass --altimeter
"""

from __future__ import annotations

import argparse
import math

from uasnav.vision.bench import (
    BenchConfig,
    derive_cascade,
    run_benchmark,
    source_from_mosaics,
    source_from_world,
    source_from_world_mosaics,
    summarise,
)
from uasnav.vision.bench.report import scale_label
from uasnav.vision.features import FeatureConfig
from uasnav.vision.geometry import GeometryConfig
from uasnav.vision.matching import MatchConfig
from uasnav.vision.recognizer import PRESETS, FrameCheckConfig, RecognizerConfig


def variants(include_learned: bool) -> dict[str, RecognizerConfig]:
    out: dict[str, RecognizerConfig] = {}
    for scale in (0.5, 0.75, 1.0):
        for keypoints in (500, 1000, 2000):
            out[f"sift s{scale} k{keypoints}"] = RecognizerConfig(
                features=FeatureConfig(backend="sift", scale=scale, max_keypoints=keypoints)
            )
    out["sift s0.5 k1000 flann"] = RecognizerConfig(
        features=FeatureConfig(backend="sift", scale=0.5, max_keypoints=1000),
        matching=MatchConfig(algorithm="flann"),
    )
    for scale in (0.5, 0.75, 1.0):
        out[f"orb s{scale} k1500"] = PRESETS["orb"].replaced(
            features=FeatureConfig(backend="orb", scale=scale, max_keypoints=1500)
        )
    # Decision thresholds: fewer inliers needed (the false-accept rate says whether that is safe).
    for name in ("sift s0.5 k1000", "sift s1.0 k2000"):
        out[f"{name} min12"] = out[name].replaced(min_inliers=12)
    # Thresholds and contrast (haze, low sun): "min" inliers, "m" margin, "c" blank-frame grey std,
    # "st" the grey std low-contrast frames are stretched to before extraction.
    base = out["sift s0.5 k1000"]
    hazy = FrameCheckConfig(min_contrast=3.0)
    for min_inliers in (12, 15):
        out[f"sift s0.5 k1000 min{min_inliers} c3"] = base.replaced(min_inliers=min_inliers, frame=hazy)
        out[f"sift s0.5 k1000 min{min_inliers} c3 st40"] = base.replaced(
            min_inliers=min_inliers, frame=hazy, stretch_contrast_to=40.0
        )
    out["sift s0.5 k1000 min12 m1.5 c3 st40"] = out["sift s0.5 k1000 min12 c3 st40"].replaced(min_margin=1.5)
    out["sift s0.5 k1000 c3 st40"] = base.replaced(frame=hazy, stretch_contrast_to=40.0)
    # Snow and local contrast (docs/vision-benchmark.md): image transforms on top of the former
    # default (now "sift-fast"), then the decision thresholds of the new default "sift".
    tuned = PRESETS["sift-fast"]
    for mode in ("gradient", "clahe"):
        out[f"sift {mode}"] = tuned.replaced(features=tuned.features.replaced(preprocess=mode))
        out[f"sift k2000 {mode}"] = tuned.replaced(
            features=tuned.features.replaced(preprocess=mode, max_keypoints=2000)
        )
    out["sift-fast"] = tuned
    for keypoints in (1500, 2000, 3000):
        for clip in (2.0, 3.0, 5.0):
            for tiles in (4, 8, 16):
                out[f"sift k{keypoints} clahe{clip:g}x{tiles}"] = tuned.replaced(
                    features=tuned.features.replaced(
                        preprocess="clahe", max_keypoints=keypoints, clahe_clip_limit=clip, clahe_tiles=tiles
                    )
                )
    for keypoints, clip, tiles in ((2000, 3.0, 8), (2000, 3.0, 4), (2000, 5.0, 8)):
        clahe = out[f"sift k{keypoints} clahe{clip:g}x{tiles}"]
        for size in (3, 5, 7):
            out[f"sift k{keypoints} clahe{clip:g}x{tiles} ds{size}"] = clahe.replaced(
                features=clahe.features.replaced(despeckle_fraction=size / 320.0)
            )
        out[f"sift k{keypoints} clahe{clip:g}x{tiles} ds5 min10"] = out[
            f"sift k{keypoints} clahe{clip:g}x{tiles} ds5"
        ].replaced(min_inliers=10)
    best = out["sift k2000 clahe3x4 ds5 min10"]
    out["sift k2000 clahe3x4 ds5 min8"] = best.replaced(min_inliers=8)
    out["sift k3000 clahe3x4 ds5 min10"] = best.replaced(features=best.features.replaced(max_keypoints=3000))
    out["sift k2000 clahe4x4 ds5 min10"] = best.replaced(
        features=best.features.replaced(clahe_clip_limit=4.0)
    )
    out["sift k2000 clahe3x4 ds5 min10 r0.9"] = best.replaced(matching=best.matching.replaced(ratio=0.9))
    out["sift k2000 clahe3x4 ds5 min10 m1.5"] = best.replaced(min_margin=1.5)
    default = PRESETS["sift"]
    out["sift"] = default
    out["sift default noscale"] = default.replaced(scale_range=None)
    for min_inliers in (6, 7, 10):
        out[f"sift default min{min_inliers}"] = default.replaced(min_inliers=min_inliers)
        out[f"sift default min{min_inliers} noscale"] = default.replaced(
            min_inliers=min_inliers, scale_range=None
        )
    # With compass and altimeter (--compass --altimeter) a chance fit must also agree in rotation
    # and scale: fewer inliers are the same evidence.
    out["sift nopriors"] = default.replaced(min_inliers_with_priors=None)
    for min_inliers in (4, 5, 6):
        out[f"sift priors min{min_inliers}"] = default.replaced(min_inliers_with_priors=min_inliers)
    for scale in (0.75, 1.0):
        out[f"sift s{scale:g} k2000 clahe"] = tuned.replaced(
            features=tuned.features.replaced(preprocess="clahe", max_keypoints=2000, scale=scale)
        )
    out.update(issue12_variants())
    out.update(issue21_variants())
    if include_learned:
        for scale in (0.5, 1.0):
            out[f"xfeat s{scale} k1000"] = PRESETS["xfeat"].replaced(
                features=FeatureConfig(backend="xfeat", scale=scale, max_keypoints=1000)
            )
        for name in ("xfeat", "xfeat-lg", "aliked", "aliked-lg"):
            out[name] = PRESETS[name]
            # RANSAC threshold in bare pixels (4 px, the pre-issue-12 rule) instead of a fraction.
            out[f"{name} px4"] = PRESETS[name].replaced(geometry=GeometryConfig())
        out["aliked n16"] = PRESETS["aliked"].replaced(
            features=PRESETS["aliked"].features.replaced(aliked_model="aliked-n16")
        )
        out["aliked k2000"] = PRESETS["aliked"].replaced(
            features=PRESETS["aliked"].features.replaced(max_keypoints=2000)
        )
    return out


def issue12_variants() -> dict[str, RecognizerConfig]:
    """Issue 12: real imagery years apart. The dense method's parameters, and SIFT's resolution."""
    out: dict[str, RecognizerConfig] = {"sift": PRESETS["sift"], "dense": PRESETS["dense"]}
    out["sift px4"] = PRESETS["sift"].replaced(geometry=GeometryConfig())
    out["sift w128"] = PRESETS["sift"].replaced(
        features=PRESETS["sift"].features.replaced(extraction_width_px=128)
    )
    dense = PRESETS["dense"]
    base = dense.dense
    for width in (128, 192, 320, 384):
        out[f"dense w{width}"] = dense.replaced(dense=base.replaced(analysis_width_px=width))
    for power in (0.0, 0.25, 1.0):
        out[f"dense p{power:g}"] = dense.replaced(dense=base.replaced(magnitude_power=power))
    for sigma_px in (0.5, 2.0, 3.0):
        out[f"dense s{sigma_px:g}"] = dense.replaced(dense=base.replaced(smoothing_fraction=sigma_px / 256.0))
    for ratio in (1.2, 1.3, 1.4, 1.6, 1.8, 2.0):
        out[f"dense r{ratio:g}"] = dense.replaced(min_peak_ratio=ratio)
    for margin in (1.0, 1.1, 1.4):
        out[f"dense m{margin:g}"] = dense.replaced(dense_min_margin=margin)
    out["dense x0.04"] = dense.replaced(dense=base.replaced(peak_exclusion_fraction=0.04))
    # The search around the priors: none (trust compass and altimeter exactly), 3 or 7 steps per axis.
    out["dense exact"] = dense.replaced(dense=base.replaced(search_steps=1))
    for steps in (3, 7):
        out[f"dense n{steps}"] = dense.replaced(dense=base.replaced(search_steps=steps))
    out["dense c96"] = dense.replaced(dense=base.replaced(coarse_width_px=96))
    # Issue 14: answer the supporting candidate whose cell holds the vehicle when only neighbours'
    # tiles are strong (the 3D snow frames: roofs lean, the landmark's own peak weakens).
    # (`dense` itself has it on; this is dense before.)
    out["dense no-support"] = dense.replaced(answer_from_support=False)
    return out


def issue21_variants() -> dict[str, RecognizerConfig]:
    """Issue 21: drone scale, another date and season. The calibrated decision against the
    thresholds it replaced, and dense correlation of structure rather than texture."""
    dense = PRESETS["dense"]
    base = dense.dense
    out: dict[str, RecognizerConfig] = {
        "dense": dense,
        "dense-thresholds": PRESETS["dense-thresholds"],
        "sift": PRESETS["sift"],
        "sift-thresholds": PRESETS["sift"].replaced(decision="thresholds"),
    }
    # The structure tensor: orientations averaged over 2 or 4 analysis pixels, weighted by coherence.
    for rho in (2, 4):
        for power in (1.0, 2.0):
            out[f"dense coh{rho}q{power:g}"] = dense.replaced(
                dense=base.replaced(integration_fraction=rho / 256.0, coherence_power=power)
            )
    # Strong edges only: heavier smoothing and |g|^1.
    out["dense s3p1"] = dense.replaced(
        dense=base.replaced(smoothing_fraction=3.0 / 256.0, magnitude_power=1.0)
    )
    # What the SIFT fallback after a dense refusal earns for its cost (the p90 of a decision).
    out["dense-only"] = PRESETS["dense-only"]
    # More context from altitude: frames up to twice the tile (with --altitude-scale above 1.3).
    out["dense wide"] = dense.replaced(dense=base.replaced(max_frame_scale=2.0))
    # A field learned on the simulator's frames (uasnav.vision.field_training) instead of the
    # orientation field; --field-weights names other weights.
    out["dense-learned"] = PRESETS["dense-learned"]
    out["dense-only learned"] = PRESETS["dense-learned"].replaced(dense_fallback=False)
    for name in ("xfeat", "xfeat-lg", "aliked-lg"):
        out[name] = PRESETS[name]
        out[f"{name}-thresholds"] = PRESETS[name].replaced(decision="thresholds")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--world")
    parser.add_argument("--mosaic-a")
    parser.add_argument("--mosaic-b", action="append", help="a flight date (repeat for several)")
    parser.add_argument(
        "--conditions", default="summer-noon-clear,winter-snow-evening-haze,summer-noon-sensor"
    )
    parser.add_argument("--samples", type=int, default=12)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--heading-free", action="store_true")
    parser.add_argument("--compass", action="store_true", help="give the recogniser the true heading")
    parser.add_argument("--altimeter", action="store_true", help="give the recogniser the frame's GSD")
    parser.add_argument("--no-learned", action="store_true")
    parser.add_argument("--compass-error-deg", type=float, default=0.0, help="std of the given heading")
    parser.add_argument("--altimeter-error", type=float, default=0.0, help="relative std of the given GSD")
    parser.add_argument("--variants", default=None, help="comma-separated subset of the variant names")
    parser.add_argument(
        "--field-weights",
        default=None,
        help="the 'learned' variants' weights (.npz from uasnav.vision.field_training; default: the shipped ones)",
    )
    parser.add_argument("--per-condition", action="store_true", help="also print top-1 per condition")
    parser.add_argument(
        "--cascades", default="", help="comma-separated two-stage cascades of variants, e.g. 'dense>sift'"
    )
    parser.add_argument(
        "--tile-px", type=int, nargs=2, default=None, help="with --world: orthophoto tiles of W x H px"
    )
    parser.add_argument("--pair-tile-px", type=int, nargs=2, default=(256, 192), help="with --mosaic-a")
    parser.add_argument("--altitude-scale", type=float, nargs=2, default=(0.8, 1.2))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.world:
        from uasnav.world import load_world

        conditions = tuple(args.conditions.split(","))
        world = load_world(args.world)
        if args.tile_px:
            source = source_from_world_mosaics(world, conditions, tile_size_px=tuple(args.tile_px))
        else:
            source = source_from_world(world, conditions)
    else:
        source = source_from_mosaics(
            args.mosaic_a, args.mosaic_b or [], tile_size_px=tuple(args.pair_tile_px)
        )
        conditions = source.conditions
    sweep = variants(not args.no_learned)
    if args.field_weights:
        for name, config in list(sweep.items()):
            if config.dense.field == "learned":
                sweep[name] = config.replaced(dense=config.dense.replaced(field_weights=args.field_weights))
    if args.variants:
        wanted = [v.strip() for v in args.variants.split(",")]
        unknown = [v for v in wanted if v not in sweep]
        if unknown:
            parser.error(f"unknown variants {unknown}; known: {list(sweep)}")
        sweep = {v: sweep[v] for v in wanted}
    config = BenchConfig(
        backends=tuple(sweep),
        conditions=conditions,
        samples=args.samples,
        heading_free=args.heading_free,
        compass=args.compass,
        altimeter=args.altimeter,
        relocalise_every=0,
        threads=args.threads,
        extra_presets=sweep,
        compass_sigma_rad=math.radians(args.compass_error_deg),
        altimeter_sigma_fraction=args.altimeter_error,
        scale_range=tuple(args.altitude_scale),
        seed=args.seed,
    )
    outcomes, metadata = run_benchmark(source, config)
    for cascade in filter(None, (c.strip() for c in args.cascades.split(","))):
        first, second = cascade.split(">")
        outcomes += derive_cascade(outcomes, first, second)
    print(
        f"source {metadata['source']}; conditions {', '.join(conditions)}; {args.samples} samples each; "
        f"threads {metadata['threads']}; load {metadata['load_average_1min_at_start']} -> "
        f"{metadata['load_average_1min_at_end']}; compass {args.compass}, altimeter {args.altimeter}; tiles "
        f"{scale_label(source.tile_gsd_m, source.tile_footprint_m)}; altitude x{args.altitude_scale[0]:g}.."
        f"{args.altitude_scale[1]:g}"
    )
    print(
        f"{'variant':28s} {'top1':>6s} {'best':>6s} {'worst':>6s} {'FA':>5s} {'wrong':>5s} {'err50':>6s} {'err95':>6s} {'ext ms':>7s} "
        f"{'match ms':>8s} {'total':>6s} {'x sift':>6s}"
    )
    gaps = metadata.get("condition_gap_years") or {}
    per_condition = summarise(outcomes, gap_years=gaps, tile_gsd_m=source.tile_gsd_m)
    overall = summarise(outcomes, group_by_condition=False)
    sift_ms = next((s.decision_ms for s in overall if s.backend == "sift"), math.nan)
    for s in overall:
        worst = min(p.top1_4n for p in per_condition if p.backend == s.backend)
        err50 = "nan" if math.isnan(s.centre_error_median_m) else f"{s.centre_error_median_m:.2f}"
        err95 = "nan" if math.isnan(s.centre_error_p95_m) else f"{s.centre_error_p95_m:.2f}"
        print(
            f"{s.backend:28s} {100 * s.top1_4n:5.1f}% {100 * s.top1_max_inliers:5.1f}% {100 * worst:5.1f}% "
            f"{100 * s.false_accept:4.1f}% "
            f"{100 * s.wrong_place:4.1f}% {err50:>6s} {err95:>6s} "
            f"{s.extract_ms:7.1f} {s.match_ms:8.1f} {s.decision_ms:6.1f} {s.decision_ms / sift_ms:6.2f}"
        )
    if gaps:
        print("top-1 / false accept per flight date (gap in years):")
        names = list(dict.fromkeys(o.backend for o in outcomes))
        for condition in conditions:
            cells = [
                f"{100 * p.top1_4n:5.1f}%/{100 * p.false_accept:3.1f}%"
                for name in names
                for p in per_condition
                if p.backend == name and p.condition == condition
            ]
            print(f"  {condition:12s} ({gaps[condition]:4.1f} y) " + "  ".join(cells))
    if args.per_condition:
        print("top-1 4-nbr / false accept per condition:")
        for condition in conditions:
            cells = [
                f"{100 * p.top1_4n:5.1f}%/{100 * p.false_accept:3.1f}%"
                for name in sweep
                for p in per_condition
                if p.backend == name and p.condition == condition
            ]
            print(f"  {condition:28s} " + "  ".join(cells))


if __name__ == "__main__":
    main()
