"""Calibrate the recogniser's decision: every candidate's evidence against its chance level.

For seeded frames of a bench source (a world's conditions and epochs, its orthophotos at smaller
tiles, or real dates), every candidate of the navigator's set (``P`` and its 4 neighbours) and of
the wrong-place set (the true landmark's neighbours without it) is verified once, and one row per
candidate is written: its evidence (inliers or peak ratio), its chance level (the same against the
tile mirrored, :attr:`uasnav.vision.records.MatchResult.chance`), whether its fit passed the
priors, and whether its placement is right (within ``--right-fraction`` of the tile width of the
true vehicle position). ``--fit`` then prints the null model's spread (``uasnav.vision.evidence``)
that makes the chance-normalised excess of wrong placements standard, and the rates the decision
would give at several acceptance levels, beside those of the constants in the tree ("committed").

    python benchmarks/decision_calibration.py --world WORLD --conditions a,b --samples 20 \
        --presets dense,sift --out rows.csv [--tile-px 256 192]
    python benchmarks/decision_calibration.py --mosaic-a REF.tif --mosaic-b B.tif ... --out rows.csv
    python benchmarks/decision_calibration.py --fit rows.csv [rows2.csv ...]
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import os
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
    parser.add_argument(
        "--evaluate",
        nargs="+",
        default=None,
        help="replay the fitted decision on these CSV files instead (held out)",
    )
    args = parser.parse_args()
    if args.fit:
        fit(args.fit, evaluate_paths=args.evaluate)
    else:
        if not args.out:
            parser.error("--out is required for a dump run")
        dump(args)


# --- fit and replay ------------------------------------------------------------------------------

#: Placements closer than this fraction of the tile width agree (RecognizerConfig.consistency_fraction).
CONSISTENCY_FRACTION = 25.0 / 640.0
#: A placement this far from the truth (x the tile width: a lot or a street away) is wrong; one
#: this close is right (an epoch's misregistration and lean move the truth by a metre or so).
WRONG_FRACTION = 0.2
RIGHT_FRACTION = 0.08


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


def _matcher(key: tuple[str, ...]) -> str:
    """The matcher of a candidate set: "dense", or the preset's feature matcher (a dense preset's
    fallback features are its own, SIFT)."""
    from uasnav.vision.evidence import matcher_name
    from uasnav.vision.recognizer import PRESETS

    if key[5] == "dense":
        return "dense"
    config = PRESETS[key[4]]
    return matcher_name(config.features.backend, config.matching.algorithm)


def _kind(method: str) -> Any:
    return "peak_ratio" if method == "dense" else "inliers"


def _placements(
    frames: dict[tuple[str, ...], list[dict[str, Any]]], kind: str, matcher: str | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(transformed evidence, frame chance level, right, wrong) of every plausible placement."""
    from uasnav.vision.evidence import chance_level, transformed

    values, levels, right, wrong = [], [], [], []
    for key, rows in frames.items():
        if _kind(key[5]) != kind or (matcher is not None and _matcher(key) != matcher):
            continue
        if sum(math.isfinite(r["chance"]) for r in rows) < 2:
            continue
        level = chance_level([r["chance"] for r in rows], kind)
        for r in rows:
            if not (r["plausible"] and r["verified"]):
                continue
            error = r["placement_error_m"] / r["tile_width_m"]
            values.append(transformed(r["evidence"], kind))
            levels.append(level)
            right.append(error <= RIGHT_FRACTION)
            wrong.append(error > WRONG_FRACTION)
    return np.array(values), np.array(levels), np.array(right, bool), np.array(wrong, bool)


#: A matcher is fitted on its own only with this many wrong placements; else the pooled model.
MIN_WRONG_PLACEMENTS = 50


def _enough(frames: dict[tuple[str, ...], list[dict[str, Any]]], matcher: str) -> bool:
    wrong = _placements(frames, "inliers", matcher)[3]
    if wrong.sum() < MIN_WRONG_PLACEMENTS:
        print(
            f"inliers ({matcher}): {int(wrong.sum())} wrong placements, too few to fit alone: the pooled model"
        )
        return False
    return True


def fit_model(
    frames: dict[tuple[str, ...], list[dict[str, Any]]], kind: str, matcher: str | None = None
) -> Any:
    """The evidence model of one kind (``uasnav.vision.evidence``).

    The null's offset and spread: the median of wrong placements' evidence above the frame's
    chance level, and a line through their robust (MAD) spreads in five level bins. The
    likelihood ratio: a logistic regression of right (placed within RIGHT_FRACTION of the tile
    width of the truth) against wrong placements on the excess, its intercept less the sample's
    prior log odds (a density ratio, not a posterior).
    """
    from scipy import optimize

    from uasnav.vision.evidence import EvidenceCalibration, EvidenceModel, excess

    values, levels, right, wrong = _placements(frames, kind, matcher)
    if wrong.sum() < 5 or right.sum() < 20:
        raise SystemExit(
            f"{kind}: {right.sum()} right and {wrong.sum()} wrong placements; measure more frames"
        )
    res, lev = values[wrong] - levels[wrong], levels[wrong]
    offset = float(np.median(res))
    edges = np.quantile(lev, np.linspace(0, 1, 6))
    centres, spreads = [], []
    for low, high in itertools.pairwise(edges):
        sel = (lev >= low) & (lev <= high)
        centres.append(float(lev[sel].mean()))
        spreads.append(1.4826 * float(np.median(np.abs(res[sel] - np.median(res[sel])))))
    slope_level, intercept = np.polyfit(centres, spreads, 1)
    if kind == "inliers" or slope_level < 0:
        slope_level, intercept = 0.0, float(np.median(spreads))
    standard = EvidenceModel(
        offset=offset,
        spread=max(float(intercept), 1e-3),
        spread_per_level=float(slope_level),
        slope=1.0,
        even_excess=0.0,
    )
    calibration = EvidenceCalibration(**{kind: standard})
    sel = right | wrong
    # Inverse transform is not needed: excess() takes the raw evidence, so rebuild it from x.
    raw = (np.exp(values) if kind == "peak_ratio" else (values / 2.0) ** 2 - 0.375)[sel]
    z = np.array(
        [excess(float(v), float(m), kind, calibration) for v, m in zip(raw, levels[sel], strict=True)]
    )
    y = right[sel].astype(float)

    def loss(params: np.ndarray) -> float:
        logit = params[0] * (z - params[1])
        return float(np.sum(np.logaddexp(0.0, logit) - y * logit))

    a, b = optimize.minimize(loss, [0.5, 1.0], method="Nelder-Mead").x
    prior_log_odds = math.log(y.sum() / (len(y) - y.sum()))
    # ln LR = a (z - b) - prior_log_odds = a (z - even), even = b + prior_log_odds / a.
    even = float(b + prior_log_odds / a)
    print(
        f"{kind} ({matcher or 'pooled'}): {int(right.sum())} right, {int(wrong.sum())} wrong placements; null offset {offset:.4f}, spread "
        f"{standard.spread:.4f} + {slope_level:.3f} x level (levels {edges[0]:.3f}..{edges[-1]:.3f}); "
        f"ln LR = {a:.3f} (z - {even:.2f}) (prior odds {math.exp(prior_log_odds):.2f})"
    )
    for low, high in ((-1e9, 0), (0, 2), (2, 4), (4, 6), (6, 8), (8, 12), (12, 1e9)):
        inside = (z > low) & (z <= high)
        if inside.any():
            n_right, n_wrong = int(y[inside].sum()), int(inside.sum() - y[inside].sum())
            mid = float(np.median(z[inside]))
            print(
                f"   z {max(low, -99):4.0f}..{min(high, 99):<4.0f} right {n_right:4d} wrong {n_wrong:4d}: empirical LR "
                f"{(n_right + 0.5) / (n_wrong + 0.5) / math.exp(prior_log_odds):8.2f}, model {math.exp(a * (mid - even)):8.2f}"
            )
    return standard.replaced(slope=float(a), even_excess=even)


def key_of(row: dict[str, Any]) -> tuple[str, ...]:
    return (row["source"], row["condition"], row["sample"], row["set"], row["preset"], row["method"])


def replay(rows: list[dict[str, Any]], calibration: Any, rule: str, preset: str) -> tuple[str, bool, bool]:
    """The decision on one frame's candidate rows: (answered landmark or "", right, wrong place).

    Right: the vehicle is inside the answered landmark's cell (to one tile pixel), as the bench
    scores it. Wrong place: the answer places the vehicle more than RIGHT_FRACTION of the tile
    width from the truth (a recognition failure, not a cell edge missed by a metre).
    """
    from uasnav.vision.evidence import chance_level, likelihood_ratio, placement_posterior, placement_weight

    method = rows[0]["method"]
    kind = _kind(method)
    plausible = [r for r in rows if r["plausible"] and r["verified"]]
    if not plausible:
        return "", False, False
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
            r["lr"] = likelihood_ratio(r["evidence"], level, kind, calibration, _matcher(key_of(rows[0])))
        clusters: list[list[dict[str, Any]]] = []
        for r in sorted(plausible, key=lambda r: -r["lr"]):
            home = next((c for c in clusters if agree(c[0], r)), None)
            if home is None:
                clusters.append([r])
            else:
                home.append(r)
        weights = [
            placement_weight(c[0]["lr"], [r["lr"] for r in c[1:]], calibration.support_power)
            for c in clusters
        ]
        best_index = int(np.argmax(weights))
        anchor = clusters[best_index][0]
        rivals = [w for k, w in enumerate(weights) if k != best_index]
        if (
            placement_posterior(weights[best_index], rivals, calibration.none_weight)
            < calibration.accept_posterior
        ):
            return "", False, False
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
            return "", False, False
        strength = "evidence"
    half_e, half_n = rows[0]["spacing_east_m"] / 2.0, rows[0]["spacing_north_m"] / 2.0
    inside = [
        r
        for r in plausible
        if agree(anchor, r) and abs(r["offset_east_m"]) <= half_e and abs(r["offset_north_m"]) <= half_n
    ]
    if not inside:
        return "", False, False
    answer = max(inside, key=lambda r: r[strength])
    # Right: the vehicle is within the answered landmark's cell, to one tile pixel.
    cx = answer["placed_east_m"] - answer["offset_east_m"]
    cy = answer["placed_north_m"] - answer["offset_north_m"]
    tol = rows[0]["tile_gsd_m"]
    right = abs(answer["east_m"] - cx) <= half_e + tol and abs(answer["north_m"] - cy) <= half_n + tol
    return answer["landmark"], right, answer["placement_error_m"] > RIGHT_FRACTION * answer["tile_width_m"]


def evaluate(
    frames: dict[tuple[str, ...], list[dict[str, Any]]], calibration: Any, rule: str
) -> dict[Any, list[int]]:
    """Per (source, preset, set): [frames, accepted, right, wrong place] (dense falls back to features)."""
    counts: dict[Any, list[int]] = {}
    keys = sorted({k[:5] for k in frames})
    for key in keys:
        preset = key[4]
        methods = ["dense", "features"] if preset.startswith("dense") else ["features"]
        answer, right, wrong_place = "", False, False
        for method in methods:
            rows = frames.get((*key, method))
            if rows:
                answer, right, wrong_place = replay(rows, calibration, rule, preset)
                if answer:
                    break
        cell = counts.setdefault((key[0], preset, key[3]), [0, 0, 0, 0])
        cell[0] += 1
        cell[1] += bool(answer)
        cell[2] += bool(answer) and right
        cell[3] += bool(answer) and wrong_place
    return counts


def fit(
    paths: list[str],
    accept_levels: tuple[float, ...] = (0.9, 0.95, 0.99, 0.995, 0.999),
    evaluate_paths: list[str] | None = None,
) -> None:
    from uasnav.vision.evidence import EvidenceCalibration

    frames = _read(paths)
    print(
        f"{sum(len(v) for v in frames.values())} candidate rows, {len(frames)} candidate sets, {len(paths)} files"
    )
    matchers = sorted({_matcher(k) for k in frames if k[5] != "dense"})
    calibration = EvidenceCalibration(
        peak_ratio=fit_model(frames, "peak_ratio"),
        inliers=fit_model(frames, "inliers"),
        inliers_by_matcher={m: fit_model(frames, "inliers", m) for m in matchers if _enough(frames, m)},
        max_likelihood_ratio=float(os.environ.get("MAX_LR", EvidenceCalibration().max_likelihood_ratio)),
    )
    print(f"fitted: {calibration.model_dump_json()}")
    if evaluate_paths:
        frames = _read(evaluate_paths)
        print(f"replayed on {len(frames)} held-out candidate sets of {len(evaluate_paths)} files")
    rules: list[tuple[str, str, Any]] = [("thresholds", "thresholds", calibration)]
    # The constants in the tree, replayed on the same candidate sets: what a refit changes.
    rules.append(("committed p>=0.95", "calibrated", EvidenceCalibration()))
    rules += [
        (f"calibrated p>={p}", "calibrated", calibration.replaced(accept_posterior=p)) for p in accept_levels
    ]
    print(
        f"{'rule':24s} {'source':40s} {'preset':8s} {'right (true set)':>18s} {'wrong / place':>13s} "
        f"{'false accepts / place':>22s}"
    )
    for name, rule, cal in rules:
        counts = evaluate(frames, cal, rule)
        for source, preset in sorted({(k[0], k[1]) for k in counts}):
            true = counts.get((source, preset, "true"), [0, 0, 0, 0])
            false = counts.get((source, preset, "false"), [0, 0, 0, 0])
            print(
                f"{name:24s} {source[-40:]:40s} {preset:8s} {true[2]:5d}/{true[0]:<5d} {100 * true[2] / max(true[0], 1):5.1f} % "
                f"{true[1] - true[2]:5d} / {true[3]:<5d} {false[1] - false[2]:6d} / {false[3]:<3d} of {false[0]:<5d}"
            )


if __name__ == "__main__":
    main()
