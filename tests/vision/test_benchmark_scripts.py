"""The decision's benchmark scripts report what a choice needs (issue 21 phase 3).

* ``benchmarks/decision_calibration.py --fit``: a refit is adopted only when it does better than
  the calibration it would replace on the same candidate sets, so it replays both: its "committed"
  rows must be the decision of :class:`uasnav.vision.evidence.EvidenceCalibration`'s defaults.
* ``benchmarks/decision_latency.py``: the p90 of a decision over every condition together, and
  how many decisions fell back to features (the p90's suspect), per preset.
"""

from __future__ import annotations

import csv
import importlib.util
import math
import re
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from uasnav.vision.evidence import EvidenceCalibration

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
SPACING_M = (40.0, 30.0)
TILE_WIDTH_M = 96.0


def _script(name: str = "decision_calibration") -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _candidate_sets(path: Path, frames: int, seed: int) -> None:
    """Seeded candidate sets of one dense preset (dense peak ratios and SIFT inliers): the true
    landmark places the vehicle within a metre, four rivals 20-30 m off, their evidence overlapping."""
    rng = np.random.default_rng(seed)
    script = _script()
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=script.FIELDS)
        writer.writeheader()
        for index in range(frames):
            east, north = 2.0 + rng.uniform(-3, 3), 1.0 + rng.uniform(-3, 3)
            for method in ("dense", "features"):
                for k in range(5):
                    centre = (SPACING_M[0] * k, 0.0)
                    right = k == 0
                    if right:
                        placed = (east + rng.normal(0, 0.5), north + rng.normal(0, 0.5))
                    else:
                        angle = rng.uniform(0, 2 * math.pi)
                        distance = rng.uniform(20.0, 30.0)
                        placed = (east + distance * math.cos(angle), north + distance * math.sin(angle))
                    if method == "dense":
                        evidence = math.exp(rng.normal(0.35 if right else 0.05, 0.15))
                        chance = math.exp(abs(rng.normal(0.03, 0.03)))
                    else:
                        evidence = float(max(0, round(rng.normal(14 if right else 5, 4))))
                        chance = float(max(0, round(rng.normal(4, 1.5))))
                    writer.writerow(
                        {
                            "source": "synthetic",
                            "scene": "flat",
                            "preset": "dense",
                            "condition": "c",
                            "sample": index,
                            "set": "true",
                            "landmark": f"r0c{k}",
                            "truth": "r0c0",
                            "method": method,
                            "evidence": evidence,
                            "chance": chance,
                            "verified": True,
                            "plausible": True,
                            "right": right,
                            "placement_error_m": math.hypot(placed[0] - east, placed[1] - north),
                            "tile_width_m": TILE_WIDTH_M,
                            "east_m": east,
                            "north_m": north,
                            "placed_east_m": placed[0],
                            "placed_north_m": placed[1],
                            "offset_east_m": placed[0] - centre[0],
                            "offset_north_m": placed[1] - centre[1],
                            "spacing_east_m": SPACING_M[0],
                            "spacing_north_m": SPACING_M[1],
                            "tile_gsd_m": 0.15,
                        }
                    )


def _rows(output: str, rule: str) -> list[tuple[int, int]]:
    """(right, frames) of every row of one rule in the printed table."""
    found = re.findall(rf"^{re.escape(rule)}\s+synthetic\s+dense\s+(\d+)/(\d+)", output, re.MULTILINE)
    return [(int(a), int(b)) for a, b in found]


def test_fit_replays_the_committed_constants_beside_the_refit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    script = _script()
    path = tmp_path / "rows.csv"
    _candidate_sets(path, frames=80, seed=5)
    script.fit([str(path)])
    output = capsys.readouterr().out
    committed = _rows(output, "committed p>=0.95")
    assert len(committed) == 1, output
    # Exactly the decision of the tree's constants on the same candidate sets.
    frames: Any = script._read([str(path)])
    counts = script.evaluate(frames, EvidenceCalibration(), "calibrated")
    true = counts[("synthetic", "dense", "true")]
    assert committed[0] == (true[2], true[0])
    assert 0 < true[2] <= true[0] == 80
    # And the refit's own rows are still printed (five acceptance levels), beside the thresholds.
    assert len(_rows(output, "thresholds")) == 1
    assert len(re.findall(r"^calibrated p>=", output, re.MULTILINE)) == 5


def test_latency_pools_every_condition_and_counts_the_fallbacks(
    tiny_world: Any, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    script = _script("decision_latency")
    argv = ["decision_latency.py", "--world", str(tiny_world.root), "--conditions", "reference"]
    argv += ["--presets", "dense,dense-only", "--samples", "3", "--repeats", "2"]
    monkeypatch.setattr("sys.argv", argv)
    script.main()
    output = capsys.readouterr().out
    pooled = output.split("every condition together")[1]
    lines = {line.split()[0]: line for line in pooled.splitlines() if "decisions" in line}
    assert set(lines) == {"dense", "dense-only"}, output
    for line in lines.values():
        assert " 6 decisions" in line  # 3 frames x 2 repeats x 1 condition
        p50, p90 = (float(v) for v in re.findall(r"p(?:50|90)\s+([\d.]+) /", line))
        assert 0.0 < p50 <= p90
    # dense-only never falls back to features; dense says how often it did, when it did.
    assert "fell back" not in lines["dense-only"]


def test_the_decision_rule_at_another_tile_size_counts_the_wrong_places(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``benchmarks/decision_rule.py``: the decision-rule test's trials on a block of other tiles."""
    code = _script("decision_rule").main(
        ["--tile-px", "256", "192", "--trials", "3", "--presets", "dense-only"]
    )
    out = capsys.readouterr().out
    assert code == 0, out
    assert "256 x 192 px tiles over 38.4 x 28.8 m, landmarks 16.0 x 12.0 m apart" in out, out
    assert re.search(r"dense-only \d of 3 wrong-place frames accepted", out), out
