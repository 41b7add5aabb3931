"""The benchmark on the real co-registered NAIP pair (skipped when the shared data are absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

from uasnav.vision.benchmark import BenchConfig, run_benchmark, source_from_mosaic_pair

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "naip-two-dates"
A = DATA / "m_4709963_se_14_1_20200831.tif"
B = DATA / "m_4709963_se_14_1_20160816.tif"

pytestmark = pytest.mark.skipif(
    not (A.is_file() and B.is_file()), reason=f"NAIP pair not found under {DATA} (shared data absent)"
)


def test_pair_grid_and_same_date_recognition() -> None:
    source = source_from_mosaic_pair(A, B)
    assert source.tile_gsd_m == pytest.approx(5.0, abs=0.01)
    assert source.grid.rows >= 3 and source.grid.cols >= 3
    # Tiles spaced by tile / 2.4 like the default world (96 m tiles on a 40 m grid).
    assert source.grid.spacing_east_m == pytest.approx(source.tile_footprint_m[0] / 2.4)
    config = BenchConfig(
        backends=("sift",), conditions=("date-a",), samples=4, threads=1, progress=False, relocalise_every=0
    )
    outcomes, _ = run_benchmark(source, config)
    assert sum(o.decision_correct for o in outcomes) >= 3
    assert not any(o.false_accept for o in outcomes)
    assert all(o.centre_error_m < 2.5 for o in outcomes if o.decision_correct)  # half a 5 m pixel
