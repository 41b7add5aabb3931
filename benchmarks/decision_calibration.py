"""Calibrate the recogniser's decision: every candidate's evidence against its chance level.

For seeded frames of a bench source (a world's conditions and epochs, its orthophotos at smaller
tiles, or real dates), every candidate of the navigator's set (``P`` and its 4 neighbours) and of
the wrong-place set (the true landmark's neighbours without it) is verified once, and one row per
candidate is written: its evidence (inliers or peak ratio), its chance level (the same against the
tile mirrored, :attr:`uasnav.vision.records.MatchResult.chance`), whether its fit passed the
priors, and whether its placement is right (within ``--right-fraction`` of the tile width of the
true vehicle position). ``--fit`` then prints the null model's spread (``uasnav.vision.evidence``)
that makes the chance-normalised excess of wrong placements standard, and the rates the decision
would give at several acceptance levels.

    python benchmarks/decision_calibration.py --world WORLD --conditions a,b --samples 20 \
        --presets dense,sift --out rows.csv [--tile-px 256 192]
    python benchmarks/decision_calibration.py --mosaic-a REF.tif --mosaic-b B.tif ... --out rows.csv
    python benchmarks/decision_calibration.py --fit rows.csv [rows2.csv ...]
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

FIELDS = (
    "source",
    "scene",
    "preset",
    "condition",
    "sample",
    "set",
    "landmark",
    "truth",
    "method",
    "evidence",
    "chance",
    "verified",
    "plausible",
    "right",
    "placement_error_m",
    "tile_width_m",
    "east_m",
    "north_m",
    "placed_east_m",
    "placed_north_m",
    "offset_east_m",
    "offset_north_m",
    "spacing_east_m",
    "spacing_north_m",
    "tile_gsd_m",
)


def _source(args: argparse.Namespace) -> Any:
    from uasnav.vision.bench import source_from_mosaics, source_from_world
    from uasnav.vision.bench.sources import source_from_world_mosaics

    conditions = tuple(args.conditions.split(",")) if args.conditions else None
    if args.world:
        from uasnav.world import load_world

        world = load_world(args.world)
        if args.tile_px:
            return source_from_world_mosaics(world, conditions, tile_size_px=tuple(args.tile_px))
        return source_from_world(world, conditions)
    return source_from_mosaics(args.mosaic_a, args.mosaic_b, tile_size_px=tuple(args.tile_px or (256, 192)))


def dump(args: argparse.Namespace) -> None:
    from uasnav.vision.bench import BenchConfig, draw_samples
    from uasnav.vision.bench.scoring import _priors
    from uasnav.vision.recognizer import LandmarkRecognizer, preset
    from uasnav.vision.threads import set_threads

    set_threads(args.threads)
    source = _source(args)
    config = BenchConfig(compass=True, altimeter=True, seed=args.seed)
    recognizers = {
        name: LandmarkRecognizer.from_tiles(
            source.load_tile_rgb,
            [lm.id for lm in source.grid.landmarks],
            gsd_m=source.tile_gsd_m,
            config=preset(name).replaced(
                decision="calibrated",
                cell_half_extent_m=(source.grid.spacing_east_m / 2.0, source.grid.spacing_north_m / 2.0),
            ),
            centers_enu_m={lm.id: lm.center_enu_m for lm in source.grid.landmarks},
            cache_dir=source.cache_dir,
            source_key=source.source_key,
        )
        for name in args.presets.split(",")
    }
    conditions = source.conditions
    root = np.random.SeedSequence(args.seed)
    out = Path(args.out)
    tile_width_m = source.tile_footprint_m[0]
    with out.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=FIELDS)
        writer.writeheader()
        for condition, seed in zip(conditions, root.spawn(len(conditions)), strict=True):
            rng = np.random.default_rng(seed.spawn(1)[0])
            samples = draw_samples(source.grid, condition, args.samples, rng, heading_free=False)
            frame_rng = np.random.default_rng(seed.spawn(2)[1])
            mosaic = source.flight_mosaic(condition) if source.render_frame is None else None
            for sample in samples:
                frame = source.frame(
                    sample.east_m,
                    sample.north_m,
                    sample.heading_ned_rad,
                    sample.scale,
                    condition,
                    mosaic,
                    frame_rng,
                )
                heading, gsd_m = _priors(config, sample, source.tile_gsd_m)
                for name, recognizer in recognizers.items():
                    prepared, _ = recognizer.prepare(frame, heading_ned_rad=heading, gsd_m=gsd_m)
                    if prepared is None:
                        continue
                    fallback = None
                    if prepared.dense is not None:
                        # The features the dense preset falls back to, on the same frame.
                        fallback = recognizer.prepare(frame, heading_ned_rad=heading, gsd_m=None)[0]
                    for which, candidates in (
                        ("true", sample.candidates),
                        ("false", sample.false_candidates),
                    ):
                        if prepared.dense is not None:
                            prepared.dense.hypothesis = None  # chosen on this candidate set
                        rows = _rows(recognizer, prepared, candidates, heading, gsd_m, sample, source)
                        if fallback is not None:
                            rows += _rows(recognizer, fallback, candidates, heading, gsd_m, sample, source)
                        for row in rows:
                            writer.writerow(
                                {
                                    "source": source.name,
                                    "scene": source.scene,
                                    "preset": name,
                                    "condition": condition,
                                    "sample": sample.index,
                                    "set": which,
                                    "truth": sample.landmark_id,
                                    "tile_width_m": tile_width_m,
                                    "east_m": sample.east_m,
                                    "north_m": sample.north_m,
                                    "spacing_east_m": source.grid.spacing_east_m,
                                    "spacing_north_m": source.grid.spacing_north_m,
                                    "tile_gsd_m": source.tile_gsd_m,
                                    **row,
                                }
                            )
                handle.flush()
                print(f"{condition} {sample.index}", file=sys.stderr, flush=True)


def _rows(
    recognizer: Any, prepared: Any, candidates: Any, heading: Any, gsd_m: Any, sample: Any, source: Any
) -> list[dict[str, Any]]:
    rows = []
    for result in recognizer.match_candidates(prepared, candidates):
        center = source.grid.landmark(result.landmark_id).center_enu_m
        error = math.hypot(
            center[0] + result.offset_east_m - sample.east_m,
            center[1] + result.offset_north_m - sample.north_m,
        )
        rows.append(
            {
                "landmark": result.landmark_id,
                "method": "dense" if prepared.dense is not None else "features",
                "evidence": result.evidence,
                "chance": result.chance,
                "verified": result.verified,
                "plausible": recognizer._plausible(result, heading, gsd_m),
                "right": bool(result.verified and error <= 0.04 * source.tile_footprint_m[0]),
                "placement_error_m": error,
                "placed_east_m": center[0] + result.offset_east_m,
                "placed_north_m": center[1] + result.offset_north_m,
                "offset_east_m": result.offset_east_m,
                "offset_north_m": result.offset_north_m,
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--world")
    parser.add_argument("--mosaic-a")
    parser.add_argument("--mosaic-b", action="append")
    parser.add_argument("--conditions", default=None)
    parser.add_argument("--tile-px", type=int, nargs=2, default=None)
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--presets", default="dense,sift")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out")
    parser.add_argument("--fit", nargs="+", default=None, help="CSV files written by a dump run")
    args = parser.parse_args()
    if args.fit:
        fit(args.fit)
    else:
        if not args.out:
            parser.error("--out is required for a dump run")
        dump(args)


# --- fit and replay ------------------------------------------------------------------------------

#: Placements closer than this fraction of the tile width agree (RecognizerConfig.consistency_fraction).
CONSISTENCY_FRACTION = 25.0 / 640.0


def _read(paths: list[str]) -> dict[tuple[str, ...], list[dict[str, Any]]]:
    """Rows grouped per (source, condition, sample, set, preset, method): one candidate set of one frame."""
    frames: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for path in paths:
        with open(path, encoding="utf-8") as handle:
            for row in csv.DictReader(handle):
                for key in ("verified", "plausible", "right"):
                    row[key] = row[key] == "True"
                for key in FIELDS[9:11] + FIELDS[14:]:
                    if key in row and key not in ("verified", "plausible", "right"):
                        row[key] = float(row[key])
                frames.setdefault(
                    (
                        row["source"],
                        row["condition"],
                        row["sample"],
                        row["set"],
                        row["preset"],
                        row["method"],
                    ),
                    [],
                ).append(row)
    return frames


def _kind(method: str) -> Any:
    return "peak_ratio" if method == "dense" else "inliers"


def fit_null(frames: dict[tuple[str, ...], list[dict[str, Any]]], kind: str) -> Any:
    """The null model of one kind of evidence from leave-one-out chance draws (module docstring)."""
    from scipy import stats

    from uasnav.vision.evidence import NullModel, transformed

    levels, residuals = [], []
    for key, rows in frames.items():
        if _kind(key[5]) != kind:
            continue
        draws = np.array([transformed(r["chance"], kind) for r in rows if math.isfinite(r["chance"])])
        n = draws.size
        if n < 3:
            continue
        for j in range(n):
            rest = np.delete(draws, j).mean()
            # A new draw against the mean of n - 1 others spreads sqrt(n / (n - 1)) wider than one draw.
            residuals.append((draws[j] - rest) * math.sqrt((n - 1) / n))
            levels.append(draws.mean())
    levels_a, residuals_a = np.array(levels), np.array(residuals)
    # Spread against level: robust (MAD) spread in level quintiles, a straight line through them.
    edges = np.quantile(levels_a, np.linspace(0, 1, 6))
    centres, spreads = [], []
    for low, high in zip(edges[:-1], edges[1:], strict=True):
        sel = (levels_a >= low) & (levels_a <= high)
        centres.append(float(levels_a[sel].mean()))
        spreads.append(1.4826 * float(np.median(np.abs(residuals_a[sel] - np.median(residuals_a[sel])))))
    slope, intercept = np.polyfit(centres, spreads, 1)
    if kind == "inliers" or slope < 0:
        slope, intercept = 0.0, float(np.median(spreads))
    intercept = max(float(intercept), 1e-3)
    z = residuals_a / (intercept + slope * np.maximum(levels_a, 0.0))
    dof = float(stats.t.fit(z, floc=0.0, fscale=1.0)[0])
    print(
        f"{kind}: {z.size} chance draws; spread {intercept:.4f} + {slope:.3f} x level "
        f"(levels {edges[0]:.3f}..{edges[-1]:.3f}); t tail dof {dof:.2f}; "
        + ", ".join(f"P(z>{t}) {np.mean(z > t):.4f} (t: {stats.t.sf(t, dof):.4f})" for t in (2, 3, 4))
    )
    return NullModel(spread=intercept, spread_per_level=float(slope), tail_dof=min(max(dof, 1.0), 30.0))


def replay(rows: list[dict[str, Any]], calibration: Any, rule: str, preset: str) -> tuple[str, bool]:
    """The decision on one frame's candidate rows: (answered landmark or "", right)."""
    from uasnav.vision.evidence import chance_level, likelihood_ratio, placement_posterior

    method = rows[0]["method"]
    kind = _kind(method)
    plausible = [r for r in rows if r["plausible"] and r["verified"]]
    if not plausible:
        return "", False
    tolerance_m = CONSISTENCY_FRACTION * rows[0]["tile_width_m"]

    def agree(a: dict[str, Any], b: dict[str, Any]) -> bool:
        return (
            a["landmark"] == b["landmark"]
            or math.hypot(a["placed_east_m"] - b["placed_east_m"], a["placed_north_m"] - b["placed_north_m"])
            <= tolerance_m
        )

    if rule == "calibrated":
        level = chance_level([r["chance"] for r in rows], kind)
        for r in plausible:
            r["lr"] = likelihood_ratio(r["evidence"], level, kind, calibration)
        anchor = max(plausible, key=lambda r: r["lr"])
        rivals = [r["lr"] for r in plausible if not agree(anchor, r)]
        if placement_posterior(anchor["lr"], rivals, calibration.none_weight) < calibration.accept_posterior:
            return "", False
        strength = "lr"
    else:  # the thresholds rule of the presets
        min_evidence, margin = (
            (1.5, 1.2)
            if kind == "peak_ratio"
            else ((5, 2.0) if preset.startswith(("dense", "sift")) else (20, 2.0))
        )
        anchor = max(plausible, key=lambda r: r["evidence"])
        rival = max((r["evidence"] for r in plausible if not agree(anchor, r)), default=0.0)
        if anchor["evidence"] < min_evidence or anchor["evidence"] / max(rival, 1.0) < margin:
            return "", False
        strength = "evidence"
    half_e, half_n = rows[0]["spacing_east_m"] / 2.0, rows[0]["spacing_north_m"] / 2.0
    inside = [
        r
        for r in plausible
        if agree(anchor, r) and abs(r["offset_east_m"]) <= half_e and abs(r["offset_north_m"]) <= half_n
    ]
    if not inside:
        return "", False
    answer = max(inside, key=lambda r: r[strength])
    # Right: the vehicle is within the answered landmark's cell, to one tile pixel.
    cx = answer["placed_east_m"] - answer["offset_east_m"]
    cy = answer["placed_north_m"] - answer["offset_north_m"]
    tol = rows[0]["tile_gsd_m"]
    right = abs(answer["east_m"] - cx) <= half_e + tol and abs(answer["north_m"] - cy) <= half_n + tol
    return answer["landmark"], right


def evaluate(
    frames: dict[tuple[str, ...], list[dict[str, Any]]], calibration: Any, rule: str
) -> dict[Any, list[int]]:
    """Per (source, preset, set): [frames, accepted, right] (dense presets fall back to features)."""
    counts: dict[Any, list[int]] = {}
    keys = sorted({k[:5] for k in frames})
    for key in keys:
        preset = key[4]
        methods = ["dense", "features"] if preset.startswith("dense") else ["features"]
        answer, right = "", False
        for method in methods:
            rows = frames.get((*key, method))
            if rows:
                answer, right = replay(rows, calibration, rule, preset)
                if answer:
                    break
        cell = counts.setdefault((key[0], preset, key[3]), [0, 0, 0])
        cell[0] += 1
        cell[1] += bool(answer)
        cell[2] += bool(answer) and right
    return counts


def fit(paths: list[str], accept_levels: tuple[float, ...] = (0.9, 0.95, 0.99, 0.995, 0.999)) -> None:
    from uasnav.vision.evidence import EvidenceCalibration

    frames = _read(paths)
    print(
        f"{sum(len(v) for v in frames.values())} candidate rows, {len(frames)} candidate sets, {len(paths)} files"
    )
    calibration = EvidenceCalibration(
        peak_ratio=fit_null(frames, "peak_ratio"), inliers=fit_null(frames, "inliers")
    )
    print(f"fitted: {calibration.model_dump_json()}")
    rules: list[tuple[str, str, Any]] = [("thresholds", "thresholds", calibration)]
    rules += [
        (f"calibrated p>={p}", "calibrated", calibration.replaced(accept_posterior=p)) for p in accept_levels
    ]
    print(
        f"{'rule':24s} {'source':60s} {'preset':8s} {'right (true set)':>18s} {'wrong (true)':>12s} {'false accepts':>14s}"
    )
    for name, rule, cal in rules:
        counts = evaluate(frames, cal, rule)
        for source, preset in sorted({(k[0], k[1]) for k in counts}):
            true = counts.get((source, preset, "true"), [0, 0, 0])
            false = counts.get((source, preset, "false"), [0, 0, 0])
            print(
                f"{name:24s} {source[-60:]:60s} {preset:8s} {true[2]:5d}/{true[0]:<5d} {100 * true[2] / max(true[0], 1):5.1f} % "
                f"{true[1] - true[2]:5d} {false[1] - false[2]:6d}/{false[0]:<5d}"
            )


if __name__ == "__main__":
    main()
