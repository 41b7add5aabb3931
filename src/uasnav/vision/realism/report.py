"""The realism benchmark's report: ``result.json``, ``rows.csv``, the table (``table.md``) and the plot.

The plot is the ratio against the year gap, synthetic against real, one panel per matcher (log
scale), with the real pairings, their median and the tolerance band, and each kind's chance level.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from uasnav.errors import VisionError
from uasnav.vision.realism.config import TOLERANCE
from uasnav.vision.realism.rows import (
    RealismResult,
    RealismRow,
    Verdict,
    chance_ratios,
    real_summary,
    real_trend,
)

RESULT_SCHEMA_VERSION = 1


def markdown_table(
    rows: Sequence[RealismRow], verdict_list: Sequence[Verdict], tolerance: float = TOLERANCE
) -> str:
    """The calibration table (reference condition, per gap) and the other synthetic conditions."""
    trend = real_trend(rows)
    lines = [
        f"| matcher | gap (years) | synthetic ratio (median inliers) | real ratio: median [min, max] (pairings) | "
        f"synthetic / real - 1 | verdict (±{100 * tolerance:.0f} %) | real trend (all pairings) | "
        "recognised per frame: synthetic / real median |",
        "|---|---|---|---|---|---|---|---|",
    ]
    real_rates: dict[tuple[str, int], list[float]] = {}
    for r in rows:
        if r.kind == "real" and r.recognition_rate is not None:
            real_rates.setdefault((r.matcher, r.gap_years), []).append(r.recognition_rate)
    synthetic = {
        (r.matcher, r.gap_years): r
        for r in rows
        if r.kind == "synthetic" and r.condition == "reference" and r.scene == "flat"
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
            + " | "
            + _rates(syn.recognition_rate if syn else None, real_rates.get((matcher, gap)))
            + " |"
        )
    others = [r for r in rows if r.kind == "synthetic" and (r.condition != "reference" or r.scene != "flat")]
    if others:
        lines += [
            "",
            "| matcher | condition | epoch (years) | scene | ratio | median inliers | recognised per frame |",
            "|---|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {r.matcher} | {r.condition} | {r.gap_years} | {r.scene} | {r.ratio:.3f} | {r.median_inliers:.0f} | "
            + (f"{100 * r.recognition_rate:.0f} %" if r.recognition_rate is not None else "")
            + " |"
            for r in sorted(others, key=lambda r: (r.matcher, r.condition, r.gap_years, r.scene))
        ]
    return "\n".join(lines) + "\n"


def _rates(synthetic: float | None, real: list[float] | None) -> str:
    parts = [
        f"{100 * synthetic:.0f} %" if synthetic is not None else "",
        f"{100 * float(np.median(real)):.0f} %" if real else "",
    ]
    return " / ".join(parts) if any(parts) else ""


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
