"""Per-frame recognition accuracy inside missions, against ground truth, and what fusion did with it.

Reads lockstep run folders (``result.json``, ``navigation.json``, ``ground_truth.csv``; a sweep's
``runs/*``) and prints one row per run:

* **recognised**: frames with an answer, of the frames recognition was asked about;
* **wrong**: answers whose implied position (the navigator's tilt-corrected position from the
  landmark's centre and the match's offset) lies more than half a grid spacing from the true
  position at that moment (a wrong landmark: one spacing off), of the answers;
* **wrong acted on**: wrong answers the navigator took as a fix;
* **outvoted**: answers the fused evidence outvoted, and how many of them were right (the
  price of fusion: a right frame not used) — with fusion off there are none;
* **weak fixes**: fixes from frames refused alone (their placement agreed with the fused belief),
  with their position error against the ground truth (p50, p95, max, in metres), and the
  relocalisations (how often the vehicle was lost);
* the mission's success, final error, path ratio and mission time, and the per-frame recognition
  latency (p50, p90 of the wall clock: say the machine's load beside it) and, where the run
  recorded it, its CPU time on the navigator's thread (p50, p90: the cost on an idle core).

Lockstep only: there the navigator's clock is the simulator's, so each recognition's time
indexes the ground truth (SITL runs the agent on the wall clock).

    python benchmarks/mission_frames.py results/sweep-fused/runs/* [--csv out.csv]
"""

from __future__ import annotations

import argparse
import bisect
import csv
import json
import math
import sys
from pathlib import Path
from typing import Any


def _truth(path: Path) -> tuple[list[float], list[tuple[float, float]]]:
    times, positions = [], []
    with path.open(newline="", encoding="utf-8") as handle:
        for row in csv.DictReader(handle):
            times.append(float(row["time_s"]))
            positions.append((float(row["east_m"]), float(row["north_m"])))
    return times, positions


def _at(times: list[float], positions: list[tuple[float, float]], t: float) -> tuple[float, float]:
    index = min(max(bisect.bisect_left(times, t), 0), len(times) - 1)
    return positions[index]


def _finite(*values: Any) -> bool:
    return all(isinstance(v, int | float) and math.isfinite(v) for v in values)


def _implied(record: dict[str, Any], grid: Any) -> tuple[float, float]:
    """Where the answer places the vehicle: the navigator's tilt-corrected position when recorded
    (or its fix), else the landmark's centre + the image-centre offset (off by the tilt)."""
    if _finite(record.get("position_east_m"), record.get("position_north_m")):
        return record["position_east_m"], record["position_north_m"]
    if record.get("used", True) and _finite(record.get("estimate_east_m"), record.get("estimate_north_m")):
        return record["estimate_east_m"], record["estimate_north_m"]
    centre = grid.landmark(record["landmark_id"])
    return centre.center_east_m + record["offset_east_m"], centre.center_north_m + record["offset_north_m"]


def analyse(run: Path) -> dict[str, Any] | None:
    """One run's row, or None when the folder is not a finished lockstep run."""
    result_path, nav_path, truth_path = run / "result.json", run / "navigation.json", run / "ground_truth.csv"
    if not (result_path.is_file() and nav_path.is_file() and truth_path.is_file()):
        return None
    result = json.loads(result_path.read_text())
    if result.get("mode") != "lockstep":
        return None
    from uasnav.missions.plan import resolve_plan
    from uasnav.missions.spec import load_mission

    grid = resolve_plan(load_mission(run / "mission.yaml"), progress=False).grid
    times, positions = _truth(truth_path)
    asked = answered = wrong = wrong_used = outvoted = outvoted_right = 0
    weak_errors: list[float] = []
    navigation = json.loads(nav_path.read_text())
    for record in navigation["recognitions"]:
        asked += 1
        weak_fix = record["landmark_id"] is None and record.get("used") and record.get("weak_landmark_id")
        if weak_fix and _finite(record.get("position_east_m"), record.get("position_north_m")):
            true = _at(times, positions, record["time_s"])
            weak_errors.append(
                math.hypot(record["position_east_m"] - true[0], record["position_north_m"] - true[1])
            )
        if record["landmark_id"] is None or record["offset_east_m"] is None:
            continue
        answered += 1
        implied = _implied(record, grid)
        true = _at(times, positions, record["time_s"])
        is_wrong = (
            abs(implied[0] - true[0]) > 0.5 * grid.spacing_east_m
            or abs(implied[1] - true[1]) > 0.5 * grid.spacing_north_m
        )
        used = record.get("used", True)  # runs before fusion acted on every answer
        wrong += is_wrong
        wrong_used += is_wrong and used
        if not used and record.get("fused_landmark_id") is not None:
            outvoted += 1
            outvoted_right += not is_wrong
    cpu = [r["cpu_s"] for r in navigation["recognitions"] if _finite(r.get("cpu_s"))]
    fusion = result.get("extra", {}).get("fusion", {})
    latency = result.get("latency_s") or {}
    return {
        "run": run.name,
        "condition": result.get("condition"),
        "fusion": bool(fusion.get("enabled", False)),
        "success": bool(result.get("success")),
        "final_error_m": result.get("final_error_m"),
        "path_ratio": result.get("path_ratio"),
        "mission_time_s": result.get("mission_time_s"),
        "latency_p50_ms": _ms(latency.get("p50")),
        "latency_p90_ms": _ms(latency.get("p90")),
        "asked": asked,
        "recognised": answered / asked if asked else math.nan,
        "wrong": wrong / answered if answered else math.nan,
        "wrong_acted_on": wrong_used,
        "outvoted": outvoted,
        "outvoted_right": outvoted_right,
        "injected": result.get("extra", {}).get("injected_wrong_recognitions"),
        "weak_fixes": len(weak_errors),
        "weak_fix_error_p50_m": _quantile(weak_errors, 0.5),
        "weak_fix_error_p95_m": _quantile(weak_errors, 0.95),
        "weak_fix_error_max_m": max(weak_errors) if weak_errors else math.nan,
        "lost": sum(t["target"] == "lost" for t in navigation.get("transitions", [])),
        "cpu_p50_ms": _ms(_quantile(cpu, 0.5)),
        "cpu_p90_ms": _ms(_quantile(cpu, 0.9)),
    }


def _quantile(values: list[float], q: float) -> float:
    """The ``q`` quantile of ``values`` (linear between order statistics), NaN for none."""
    if not values:
        return math.nan
    ordered = sorted(values)
    position = q * (len(ordered) - 1)
    low = math.floor(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def _ms(seconds: Any) -> float | None:
    """A per-frame latency (wall clock: depends on the machine's load) in milliseconds."""
    return 1000.0 * seconds if _finite(seconds) else None


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.3f}"
    return "-" if value is None else str(value)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders (a sweep's runs/*)")
    parser.add_argument("--csv", type=Path, default=None, help="also write the rows here")
    args = parser.parse_args()
    rows = [row for row in (analyse(run) for run in sorted(args.runs)) if row is not None]
    if not rows:
        print("no finished lockstep run folders among the arguments", file=sys.stderr)
        return 2
    columns = list(rows[0])
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))
    for row in rows:
        print("| " + " | ".join(_fmt(row[c]) for c in columns) + " |")
    asked = sum(r["asked"] for r in rows)
    answered = sum(round(r["recognised"] * r["asked"]) for r in rows)
    wrong = sum(round(r["wrong"] * round(r["recognised"] * r["asked"])) for r in rows if r["recognised"] > 0)
    print(
        f"\n{len(rows)} runs, {sum(r['success'] for r in rows)} succeeded; frames asked {asked}, "
        f"recognised {answered / max(asked, 1):.1%}, wrong {wrong / max(answered, 1):.2%} of the answers, "
        f"wrong acted on {sum(r['wrong_acted_on'] for r in rows)}, outvoted {sum(r['outvoted'] for r in rows)} "
        f"(of them right {sum(r['outvoted_right'] for r in rows)})"
    )
    if args.csv is not None:
        with args.csv.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
