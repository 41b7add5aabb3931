"""The realism benchmark: synthetic epochs against epoch 0, real dates against each other, verdicts."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from vision_synthetic import build_drone_scale_block

from uasnav.cli import main
from uasnav.errors import ConfigError
from uasnav.vision.bench.sources import year_from_name
from uasnav.vision.features import learned_backends_available
from uasnav.vision.realism import RealismConfig, RealismRow, synthetic_rows, verdicts

SHARED_DATA = Path(__file__).parents[2] / ".." / "shared" / "data"
NAIP = {
    2020: SHARED_DATA / "naip-two-dates" / "m_4709963_se_14_1_20200831.tif",
    2016: SHARED_DATA / "naip-two-dates" / "m_4709963_se_14_1_20160816.tif",
    2010: SHARED_DATA / "naip-more-dates" / "m_4709963_se_14_1_20100629.tif",
}
ROW_KEYS = {"matcher", "kind", "condition", "gap_years", "ratio", "median_inliers", "frames"}


@pytest.fixture(scope="module")
def tiny_world(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """A procedural block of 3 x 3 landmarks with 320 x 240 px matching tiles (0.15 m/px)."""
    return build_drone_scale_block(
        tmp_path_factory.mktemp("realism"), name="tiny-realism", seed=2, rows=3, cols=3, margin_m=24.0
    )


def _ratios(rows: list[RealismRow], matcher: str) -> dict[int, float]:
    return {r.gap_years: r.ratio for r in rows if r.matcher == matcher and r.condition == "reference"}


def test_inlier_ratios_fall_as_the_epoch_grows(tiny_world: Any) -> None:
    matchers = ("sift", "xfeat") if learned_backends_available() else ("sift",)
    config = RealismConfig(matchers=matchers, epochs=(0, 2, 10), frames=6)
    rows = synthetic_rows(tiny_world, config)
    for matcher in matchers:
        ratio = _ratios(rows, matcher)
        assert ratio[0] == 1.0
        assert ratio[2] < 0.8, (matcher, ratio)
        assert ratio[10] < ratio[2], (matcher, ratio)
    baseline = next(r for r in rows if r.matcher == "sift" and r.gap_years == 0)
    assert baseline.median_inliers > 100, "the same-date baseline matches plenty"


def test_the_bench_runs_on_a_tiny_world(tiny_world: Any, tmp_path: Path) -> None:
    out = tmp_path / "bench"
    code = main(
        [
            "bench",
            "realism",
            "--world",
            str(tiny_world.root),
            "--matchers",
            "sift,sift-fast",
            "--conditions",
            "reference,winter-snow-noon-clear",
            "--epochs",
            "0,3",
            "--frames",
            "4",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    result = json.loads((out / "result.json").read_text())
    assert result["kind"] == "realism-benchmark" and result["schema_version"] == 1
    rows = result["rows"]
    assert {(r["matcher"], r["condition"], r["gap_years"]) for r in rows} == {
        (m, c, n)
        for m in ("sift", "sift-fast")
        for c in ("reference", "winter-snow-noon-clear")
        for n in (0, 3)
    }
    for row in rows:
        assert set(row) >= ROW_KEYS and row["kind"] == "synthetic" and row["frames"] == 4
    assert all(v["inside"] is None for v in result["verdicts"])  # no real data given
    assert "synthetic:sift" in result["metadata"]["chance_inliers"]
    assert (out / "ratio_vs_gap.png").stat().st_size > 5000
    assert "| sift | 3 |" in (out / "table.md").read_text()


def test_bad_input_is_one_clear_error(
    tiny_world: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(
            [
                "bench",
                "realism",
                "--world",
                str(tiny_world.root),
                "--matchers",
                "surf",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert "unknown matcher 'surf'" in capsys.readouterr().err
    assert (
        main(
            ["bench", "realism", "--world", str(tiny_world.root), "--epochs", "0,20", "--out", str(tmp_path)]
        )
        == 2
    )
    assert "epoch_years must be a whole number from 0 to 15" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="no date in the file name"):
        year_from_name("mosaic.tif")
    assert year_from_name("m_4709963_se_14_1_20160816.tif") == 2016
    assert year_from_name("naip-2014-ortho.tif") == 2014  # a year alone will do
    with pytest.raises(ConfigError, match=r"'20161350' in 'm_20161350.tif' is not a valid date; use --years"):
        year_from_name("m_20161350.tif")


def test_verdicts_compare_with_the_median_of_the_real_pairings() -> None:
    def row(kind: str, gap: int, ratio: float) -> RealismRow:
        return RealismRow("sift", kind, "reference", gap, ratio, 10.0, 5, 100.0)  # type: ignore[arg-type]

    rows = [row("synthetic", 2, 0.11), row("synthetic", 4, 0.2), row("synthetic", 6, 0.1)]
    rows += [row("real", 2, 0.08), row("real", 2, 0.10), row("real", 2, 0.12), row("real", 4, 0.1)]
    by_gap = {v.gap_years: v for v in verdicts(rows)}
    assert by_gap[2].real_ratio == pytest.approx(0.10) and by_gap[2].real_pairings == 3
    assert by_gap[2].inside is True and by_gap[2].relative_error == pytest.approx(0.1)
    assert by_gap[4].inside is False and by_gap[4].label == "OUTSIDE ±25 %"
    assert by_gap[6].inside is None and by_gap[6].label == "no real data"


@pytest.mark.skipif(
    not all(p.is_file() for p in NAIP.values()),
    reason=f"real NAIP imagery not found under {SHARED_DATA.resolve()} (the shared data folder is absent)",
)
def test_the_bench_runs_on_the_shared_naip_dates(tiny_world: Any, tmp_path: Path) -> None:
    out = tmp_path / "naip"
    code = main(
        [
            "bench",
            "realism",
            "--world",
            str(tiny_world.root),
            "--real",
            *(str(NAIP[y]) for y in (2020, 2016, 2010)),
            "--matchers",
            "sift",
            "--epochs",
            "0,4,10",
            "--frames",
            "4",
            "--real-frames",
            "6",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    result = json.loads((out / "result.json").read_text())
    real = [r for r in result["rows"] if r["kind"] == "real"]
    assert {(r["reference"][-12:-4], r["gap_years"]) for r in real} == {("20200831", 4), ("20200831", 10)}
    for r in real:
        # Years of real change: a small fraction of the same-date inliers survives, more than chance.
        assert 0.0 < r["ratio"] < 0.5 and r["baseline_median_inliers"] > 200
    # Both at the world's tile size (equal pixel counts); a verdict wherever the gaps meet.
    assert result["metadata"]["real"]["tile_px"] == [320, 240]
    verdict = {v["gap_years"]: v for v in result["verdicts"]}
    assert isinstance(verdict[4]["inside"], bool) and isinstance(verdict[10]["inside"], bool)
    assert verdict[4]["real_pairings"] == 1


def test_sigterm_writes_the_rows_measured_so_far(tiny_world: Any, tmp_path: Path) -> None:
    out = tmp_path / "stopped"
    command = [sys.executable, "-u", "-m", "uasnav.cli", "bench", "realism", "--world", str(tiny_world.root)]
    command += ["--matchers", "sift", "--epochs", ",".join(str(n) for n in range(16)), "--frames", "4"]
    process = subprocess.Popen(
        [*command, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert process.stdout is not None
        deadline = time.monotonic() + 240.0
        for line in process.stdout:  # bounded: the bench prints one line per epoch, then ends
            if line.startswith("reference+1y:") or time.monotonic() > deadline:
                break
        process.send_signal(signal.SIGTERM)
        code = process.wait(timeout=120.0)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=30.0)
    assert code == 128 + signal.SIGTERM, process.stderr.read() if process.stderr else ""
    result = json.loads((out / "result.json").read_text())
    assert result["metadata"]["interrupted"] is True
    gaps = {r["gap_years"] for r in result["rows"]}
    assert 0 in gaps and gaps != set(range(16)), "the rows so far, not all of them"
    assert "Interrupted" in (out / "table.md").read_text()


def test_synthetic_tiles_at_a_real_pairs_ground_sample_distance(tiny_world: Any) -> None:
    """--synthetic-gsd: the synthetic tiles cover what a real pair's tiles of that GSD cover."""
    from uasnav.vision.realism.measure import synthetic_tiles

    lm = tiny_world.grid.landmarks[4]
    own_px, own_footprint, own_tile = synthetic_tiles(tiny_world, RealismConfig())
    assert own_px == (320, 240) and own_footprint == pytest.approx((48.0, 36.0))
    px, footprint, tile_of = synthetic_tiles(tiny_world, RealismConfig(synthetic_gsd_m=0.18))
    assert px == own_px and footprint == pytest.approx((57.6, 43.2))
    assert tile_of(lm).shape == (240, 320, 3)
    px, footprint, tile_of = synthetic_tiles(
        tiny_world, RealismConfig(tile_px=(160, 120), synthetic_gsd_m=0.3)
    )
    assert px == (160, 120) and footprint == pytest.approx((48.0, 36.0))
    # The same ground as the world's own tile, at half the pixels: their means agree, their detail not.
    small, own = tile_of(lm).astype(float), own_tile(lm).astype(float)
    assert abs(small.mean() - own.mean()) < 3.0
    with pytest.raises(ValueError, match="synthetic_gsd_m"):
        RealismConfig(synthetic_gsd_m=0.0)
