"""``uasnav bench photos``: a folder of photos with truth, located and scored.

Each photo is located as ``uasnav locate`` does; a located photo is **right** when its camera
lies within :data:`~.locate.RIGHT_RADIUS_M` (5 m) of the truth (``--camera`` truth columns, or
the photo's GPS), **wrong** beyond; **refused** photos gave no answer. The error percentiles
are over the located photos. A photo without truth is located but not scored.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from uasnav.missions.recorded.locate import RIGHT_RADIUS_M, LocateReport


def summary_table(report: LocateReport, right_radius_m: float = RIGHT_RADIUS_M) -> str:
    """The scores as a few lines of text (what the command prints)."""
    s = report.summary(right_radius_m)
    errors, times = s["error_m"], s["time_per_photo_s"]

    def metres(value: float | None) -> str:
        return "-" if value is None else f"{value:.2f}"

    lines = [
        f"photos {s['photos']} ({s['with_truth']} with truth), preset {report.preset}"
        + (f", near {report.near}" if report.near else ", over the whole map"),
        f"  located right (<= {right_radius_m:g} m): {s['right']}"
        + (
            f" ({100 * s['right_fraction']:.1f} % of those with truth)"
            if s["right_fraction"] is not None
            else ""
        ),
        f"  located wrong (> {right_radius_m:g} m):  {s['wrong']}",
        f"  refused:                 {s['refused']}",
        f"  error m: p50 {metres(errors['p50'])}  p90 {metres(errors['p90'])}  p95 {metres(errors['p95'])}  "
        f"max {metres(errors['max'])}",
        f"  time per photo s: p50 {metres(times['p50'])}  max {metres(times['max'])} "
        f"(+{report.build_s:.1f} s to load the map)",
    ]
    return "\n".join(lines)


def write_bench_summary(out: Path, report: LocateReport) -> Path:
    """``summary.md`` beside the locate results."""
    path = out / "summary.md"
    path.write_text("# uasnav bench photos\n\n```\n" + summary_table(report) + "\n```\n", encoding="utf-8")
    return path


def bench_result(report: LocateReport) -> dict[str, Any]:
    return report.summary()


__all__ = ["bench_result", "summary_table", "write_bench_summary"]
