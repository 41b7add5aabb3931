"""Summaries, tables, aims and plots of a vision benchmark run.

The aims (issue 12) are checked per (backend, condition): on real imagery, whose conditions
carry a year gap, top-1 >= 98 % up to 4 years, >= 90 % at 6 years, >= 75 % at 10 years, false
accepts <= 0.5 %, median centre error <= 1.5 tile pixels; on a world, top-1 >= 99 % and false
accepts < 1 %; everywhere <= 150 ms per decision (an idle-machine aim: the table says the load).
Fused over 5 frames: >= 99.5 % correct up to 6 years, >= 95 % at 10 years, <= 0.1 % false.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uasnav.errors import VisionError
from uasnav.vision.bench.scoring import SampleOutcome, SequenceOutcome

AIM_WORLD_TOP1 = 0.99
AIM_WORLD_FALSE_ACCEPT = 0.01
AIM_REAL_FALSE_ACCEPT = 0.005
AIM_REAL_CENTRE_ERROR_PX = 1.5
AIM_LATENCY_S = 0.150
AIM_FUSED_FALSE_ACCEPT = 0.001
#: The ground sample distances a drone's camera sees at 40-100 m (issue 21: 0.05-0.3 m/px); a
#: figure measured at a coarser GSD (the 5 m/px NAIP dates) says little about a drone.
DRONE_SCALE_MAX_GSD_M = 0.3


def scale_label(tile_gsd_m: float, tile_footprint_m: tuple[float, float] | None = None) -> str:
    """``96 x 72 m @ 0.15 m/px (drone scale)``: the tile's footprint, its GSD and whether a drone sees it."""
    if not math.isfinite(tile_gsd_m):
        return "scale unknown"
    footprint = (
        "" if tile_footprint_m is None else f"{tile_footprint_m[0]:.4g} x {tile_footprint_m[1]:.4g} m @ "
    )
    kind = "drone scale" if tile_gsd_m <= DRONE_SCALE_MAX_GSD_M else "not drone scale"
    return f"{footprint}{tile_gsd_m:.3g} m/px ({kind})"


def aim_real_top1(gap_years: float) -> float:
    """Single-frame top-1 aim at a year gap (4 years: 98 %, 6: 90 %, 10: 75 %)."""
    if gap_years <= 4.5:
        return 0.98
    if gap_years <= 6.5:
        return 0.90
    return 0.75


def aim_fused_correct(gap_years: float) -> float:
    """Fused-decision aim at a year gap (6 years: 99.5 %, 10: 95 %)."""
    return 0.995 if gap_years <= 6.5 else 0.95


@dataclass(frozen=True)
class Summary:
    backend: str
    condition: str
    gap_years: float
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
    centre_error_median_px: float
    heading_error_median_rad: float
    heading_error_p95_rad: float
    extract_ms: float
    match_ms: float
    decision_ms: float
    tile_gsd_m: float = math.nan
    tile_footprint_m: tuple[float, float] = (math.nan, math.nan)
    #: Accepted answers of the wrong place (WRONG_PLACE_FRACTION of a spacing off), on the
    #: 4-neighbour and on the false candidate sets: what the issue-21 aim of <= 0.5 % counts.
    wrong_place: float = 0.0

    @property
    def scale(self) -> str:
        """The tile footprint and GSD this row was measured at, and whether that is a drone's scale."""
        return scale_label(self.tile_gsd_m, self.tile_footprint_m)

    @property
    def real(self) -> bool:
        return math.isfinite(self.gap_years)

    @property
    def aims_met(self) -> dict[str, bool]:
        if self.real:
            return {
                "top1": self.top1_4n >= aim_real_top1(self.gap_years),
                "false_accept": self.false_accept <= AIM_REAL_FALSE_ACCEPT,
                "centre_error": not self.centre_error_median_px > AIM_REAL_CENTRE_ERROR_PX,
                "latency": self.decision_ms <= AIM_LATENCY_S * 1e3,
            }
        return {
            "top1": self.top1_4n >= AIM_WORLD_TOP1,
            "false_accept": self.false_accept < AIM_WORLD_FALSE_ACCEPT,
            "latency": self.decision_ms <= AIM_LATENCY_S * 1e3,
        }


def _nan_percentile(values: list[float], q: float) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.percentile(finite, q)) if finite else math.nan


def summarise(
    outcomes: Sequence[SampleOutcome],
    group_by_condition: bool = True,
    *,
    gap_years: dict[str, float] | None = None,
    tile_gsd_m: float = math.nan,
    tile_footprint_m: tuple[float, float] = (math.nan, math.nan),
) -> list[Summary]:
    """One summary per (backend, condition), or per backend over all conditions."""
    gaps = gap_years or {}
    groups: dict[tuple[str, str], list[SampleOutcome]] = {}
    for o in outcomes:
        key = (o.backend, o.condition if group_by_condition else "all")
        groups.setdefault(key, []).append(o)
    summaries = []
    for (backend, condition), items in groups.items():
        n = len(items)
        relocalised = [o for o in items if o.relocalise_id != ""]
        median_m = _nan_percentile([o.centre_error_m for o in items], 50)
        summaries.append(
            Summary(
                backend=backend,
                condition=condition,
                gap_years=gaps.get(condition, math.nan),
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
                centre_error_median_m=median_m,
                centre_error_p95_m=_nan_percentile([o.centre_error_m for o in items], 95),
                centre_error_median_px=median_m / tile_gsd_m,
                heading_error_median_rad=_nan_percentile([o.heading_error_rad for o in items], 50),
                heading_error_p95_rad=_nan_percentile([o.heading_error_rad for o in items], 95),
                extract_ms=1e3 * float(np.median([o.extract_s for o in items])),
                match_ms=1e3 * float(np.median([o.match_s for o in items])),
                decision_ms=1e3 * float(np.median([o.extract_s + o.match_s for o in items])),
                tile_gsd_m=tile_gsd_m,
                tile_footprint_m=(float(tile_footprint_m[0]), float(tile_footprint_m[1])),
                wrong_place=sum(o.wrong_place or o.false_wrong_place for o in items) / n,
            )
        )
    return summaries


def _pct(value: float) -> str:
    return "" if math.isnan(value) else f"{100 * value:.1f} %"


def _aims(summary: Summary) -> str:
    missed = [k for k, ok in summary.aims_met.items() if not ok]
    return "met" if not missed else "NOT MET: " + ", ".join(missed)


def markdown_table(summaries: Sequence[Summary]) -> str:
    """The full table (world conditions)."""
    header = (
        "| backend | condition | tile footprint @ GSD | n | top-1 4-nbr | accepted | raw-match rule | max-evidence rule | "
        "false accept | wrong place | reloc top-1 | centre err median / p95 (m) | heading err median / p95 (deg) | "
        "extract / match / total (ms) | aims |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for s in summaries:
        reloc = (
            ""
            if math.isnan(s.relocalise_top1)
            else f"{100 * s.relocalise_top1:.0f} % ({s.relocalise_samples})"
        )
        rows.append(
            f"| {s.backend} | {s.condition} | {s.scale} | {s.samples} | {_pct(s.top1_4n)} | {_pct(s.accepted)} | "
            f"{_pct(s.top1_raw_matches)} | {_pct(s.top1_max_inliers)} | {_pct(s.false_accept)} | "
            f"{_pct(s.wrong_place)} | {reloc} | "
            f"{s.centre_error_median_m:.2f} / {s.centre_error_p95_m:.2f} | "
            f"{math.degrees(s.heading_error_median_rad):.2f} / {math.degrees(s.heading_error_p95_rad):.2f} | "
            f"{s.extract_ms:.0f} / {s.match_ms:.0f} / {s.decision_ms:.0f} | {_aims(s)} |"
        )
    return header + "\n".join(rows) + "\n"


def gap_table(summaries: Sequence[Summary]) -> str:
    """Per backend and year gap (real dates): the issue's columns, sorted by backend then gap."""
    header = (
        "| backend | flight date | gap (years) | tile footprint @ GSD | n | top-1 | accepted | false accepts | "
        "wrong place | centre err median (m / px) | extract / match / total (ms) | aims |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for s in sorted(summaries, key=lambda s: (s.backend, s.gap_years)):
        rows.append(
            f"| {s.backend} | {s.condition} | {s.gap_years:.1f} | {s.scale} | {s.samples} | {_pct(s.top1_4n)} | "
            f"{_pct(s.accepted)} | {_pct(s.false_accept)} | {_pct(s.wrong_place)} | "
            f"{s.centre_error_median_m:.2f} / {s.centre_error_median_px:.2f} | "
            f"{s.extract_ms:.0f} / {s.match_ms:.0f} / {s.decision_ms:.0f} | {_aims(s)} |"
        )
    return header + "\n".join(rows) + "\n"


def write_report(outcomes: Sequence[SampleOutcome], metadata: dict[str, Any], out_dir: str | Path) -> Path:
    """CSV of samples and summaries, ``summary.md``, ``result.json`` and plots under ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not outcomes:
        raise VisionError("the benchmark produced no outcomes to report")
    _write_csv(out / "samples.csv", [asdict(o) for o in outcomes])
    gaps = metadata.get("condition_gap_years") or {}
    gsd = float(metadata.get("tile_gsd_m", math.nan))
    footprint = tuple(metadata.get("tile_footprint_m", (math.nan, math.nan)))
    per_condition = summarise(outcomes, gap_years=gaps, tile_gsd_m=gsd, tile_footprint_m=footprint)  # type: ignore[arg-type]
    overall = summarise(outcomes, group_by_condition=False, tile_gsd_m=gsd, tile_footprint_m=footprint)  # type: ignore[arg-type]
    _write_csv(
        out / "summary.csv",
        [
            {
                **asdict(s),
                "scale": s.scale,
                "aims_missed": ";".join(k for k, ok in s.aims_met.items() if not ok),
            }
            for s in [*per_condition, *overall]
        ],
    )
    real = bool(gaps)
    body = (
        f"## Per year gap\n\n{gap_table(per_condition)}\n"
        if real
        else f"## Overall\n\n{markdown_table(overall)}\n## Per condition\n\n{markdown_table(per_condition)}\n"
    )
    text = (
        f"# Vision benchmark: {metadata['source']}\n\n{_run_line(metadata)}\n\n{body}"
        f"## Aims\n\n{_aims_text(per_condition)}\n"
        + "".join(
            f"\n**Skipped condition {name}**: {why}\n"
            for name, why in metadata.get("skipped_conditions", {}).items()
        )
    )
    (out / "summary.md").write_text(text, encoding="utf-8")
    result = {
        "schema_version": 2,
        "kind": "vision-benchmark",
        "metadata": metadata,
        "overall": [asdict(s) | {"aims_met": s.aims_met} for s in overall],
        "per_condition": [asdict(s) | {"aims_met": s.aims_met} for s in per_condition],
    }
    (out / "result.json").write_text(json.dumps(result, indent=2, default=float), encoding="utf-8")
    _plots(outcomes, per_condition, out)
    if real:
        _gap_plot(per_condition, out / "top1_vs_gap.png")
    return out


def _run_line(metadata: dict[str, Any]) -> str:
    return (
        f"{metadata.get('scene', 'flat')} scene, {metadata['samples_per_condition']} samples per condition, heading "
        f"{'free (±180°)' if metadata['heading_free'] else 'north-up (±5°)'}, "
        f"{'compass heading given' if metadata['compass'] else 'no compass'}, "
        f"{'altimeter GSD given' if metadata.get('altimeter') else 'no altimeter'}, seed {metadata['seed']}, "
        f"threads {metadata['threads']}, load average {metadata.get('load_average_1min_at_start')} -> "
        f"{metadata.get('load_average_1min_at_end')} on {metadata.get('cpus')} CPUs; tiles "
        + scale_label(
            float(metadata.get("tile_gsd_m", math.nan)),
            tuple(metadata.get("tile_footprint_m", (math.nan, math.nan))),  # type: ignore[arg-type]
        )
        + f", decision {metadata.get('decision', 'preset')}."
    )


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _aims_text(per_condition: Sequence[Summary]) -> str:
    lines = []
    for backend in sorted({s.backend for s in per_condition}):
        rows = [s for s in per_condition if s.backend == backend]
        keys = list(rows[0].aims_met)
        failing = {k: [s.condition for s in rows if not s.aims_met.get(k, True)] for k in keys}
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


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _gap_plot(per_condition: Sequence[Summary], path: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for backend in sorted({s.backend for s in per_condition}):
        rows = sorted((s for s in per_condition if s.backend == backend), key=lambda s: s.gap_years)
        ax.plot([s.gap_years for s in rows], [100 * s.top1_4n for s in rows], marker="o", label=backend)
    gaps = np.linspace(0, max(s.gap_years for s in per_condition) + 0.5, 200)
    ax.step(
        gaps,
        [100 * aim_real_top1(g) for g in gaps],
        where="post",
        color="k",
        linestyle="--",
        linewidth=0.8,
        label="aim",
    )
    ax.set_xlabel("years between reference and flight imagery")
    ax.set_ylabel("top-1 among 5 candidates (%)")
    ax.set_ylim(0, 101)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plots(outcomes: Sequence[SampleOutcome], per_condition: Sequence[Summary], out: Path) -> None:
    plt = _pyplot()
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
    ax.axhline(AIM_LATENCY_S * 1e3, color="k", linestyle="--", linewidth=0.8, label="aim 150 ms")
    ax.set_ylabel("median ms per decision")
    ax.tick_params(axis="x", labelrotation=30)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "latency.png", dpi=110)
    plt.close(fig)


# --- fused sequences ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SequenceSummary:
    backend: str
    condition: str
    gap_years: float
    transits: int
    frames: int
    fused_correct: float
    fused_false_accept: float
    single_correct: float
    single_false_accept: float
    frames_recognised: float
    fused_position_error_median_m: float
    scale: str = "scale unknown"

    @property
    def aims_met(self) -> dict[str, bool]:
        gap = self.gap_years if math.isfinite(self.gap_years) else 0.0
        return {
            "fused_correct": self.fused_correct >= aim_fused_correct(gap),
            "fused_false_accept": self.fused_false_accept <= AIM_FUSED_FALSE_ACCEPT,
        }


def summarise_sequences(
    outcomes: Sequence[SequenceOutcome],
    *,
    gap_years: dict[str, float] | None = None,
    scale: str = "scale unknown",
) -> list[SequenceSummary]:
    gaps = gap_years or {}
    groups: dict[tuple[str, str], list[SequenceOutcome]] = {}
    for o in outcomes:
        groups.setdefault((o.backend, o.condition), []).append(o)
    out = []
    for (backend, condition), items in groups.items():
        n = len(items)
        out.append(
            SequenceSummary(
                backend=backend,
                condition=condition,
                gap_years=gaps.get(condition, math.nan),
                transits=n,
                frames=items[0].frames,
                fused_correct=sum(o.fused_correct for o in items) / n,
                fused_false_accept=sum(o.fused_false_accept for o in items) / n,
                single_correct=sum(o.single_correct for o in items) / n,
                single_false_accept=sum(o.single_false_accept for o in items) / n,
                frames_recognised=float(np.mean([o.frames_recognised / o.frames for o in items])),
                fused_position_error_median_m=float(np.median([o.fused_position_error_m for o in items])),
                scale=scale,
            )
        )
    return out


def sequence_table(summaries: Sequence[SequenceSummary]) -> str:
    header = (
        "| backend | condition | gap (years) | tile footprint @ GSD | transits x frames | fused correct | "
        "fused false accepts | last frame alone correct | last frame alone false | frames recognised | "
        "fused position err median (m) | aims |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for s in sorted(
        summaries, key=lambda s: (s.backend, s.gap_years if math.isfinite(s.gap_years) else 0, s.condition)
    ):
        missed = [k for k, ok in s.aims_met.items() if not ok]
        gap = "" if math.isnan(s.gap_years) else f"{s.gap_years:.1f}"
        rows.append(
            f"| {s.backend} | {s.condition} | {gap} | {s.scale} | {s.transits} x {s.frames} | {_pct(s.fused_correct)} | "
            f"{_pct(s.fused_false_accept)} | {_pct(s.single_correct)} | {_pct(s.single_false_accept)} | "
            f"{_pct(s.frames_recognised)} | {s.fused_position_error_median_m:.2f} | "
            f"{'met' if not missed else 'NOT MET: ' + ', '.join(missed)} |"
        )
    return header + "\n".join(rows) + "\n"


def write_sequence_report(
    outcomes: Sequence[SequenceOutcome], metadata: dict[str, Any], out_dir: str | Path
) -> Path:
    """``sequences.csv``, ``sequence_summary.md`` and ``sequence_result.json`` under ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not outcomes:
        raise VisionError("the sequence benchmark produced no outcomes to report")
    _write_csv(out / "sequences.csv", [asdict(o) for o in outcomes])
    summaries = summarise_sequences(
        outcomes,
        gap_years=metadata.get("condition_gap_years"),
        scale=scale_label(
            float(metadata.get("tile_gsd_m", math.nan)),
            tuple(metadata.get("tile_footprint_m", (math.nan, math.nan))),  # type: ignore[arg-type]
        ),
    )
    text = (
        f"# Fused decisions over {metadata['sequence']} frames: {metadata['source']}\n\n{_run_line(metadata)}\n\n"
        f"{sequence_table(summaries)}"
    )
    (out / "sequence_summary.md").write_text(text, encoding="utf-8")
    result = {
        "schema_version": 1,
        "kind": "vision-sequence-benchmark",
        "metadata": metadata,
        "per_condition": [asdict(s) | {"aims_met": s.aims_met} for s in summaries],
    }
    (out / "sequence_result.json").write_text(json.dumps(result, indent=2, default=float), encoding="utf-8")
    return out


__all__ = [
    "DRONE_SCALE_MAX_GSD_M",
    "SequenceSummary",
    "Summary",
    "aim_fused_correct",
    "aim_real_top1",
    "gap_table",
    "markdown_table",
    "scale_label",
    "sequence_table",
    "summarise",
    "summarise_sequences",
    "write_report",
    "write_sequence_report",
]
