"""The default preset on real imagery years older than the flight (skipped without the shared data).

Reference 2020, flights 2016 (4 years) and 2010 (10 years), compass and altimeter priors as the
navigator has them; floors under the measured figures (docs/vision-benchmark.md) with room for
the sample noise of 24 frames per gap.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from uasnav.vision.bench import BenchConfig, run_benchmark, source_from_mosaics, summarise
from uasnav.vision.recognizer import DEFAULT_PRESET

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
REFERENCE = DATA / "naip-two-dates" / "m_4709963_se_14_1_20200831.tif"
FOUR_YEARS = DATA / "naip-two-dates" / "m_4709963_se_14_1_20160816.tif"
TEN_YEARS = DATA / "naip-more-dates" / "m_4709963_se_14_1_20100629.tif"

pytestmark = pytest.mark.skipif(
    not all(p.is_file() for p in (REFERENCE, FOUR_YEARS, TEN_YEARS)),
    reason=f"NAIP dates 2010/2016/2020 not found under {DATA} (shared data absent)",
)

#: (gap, least top-1 among the 5 candidates, most false accepts) over 24 frames per gap.
FLOORS = {"2016-08-16": (0.875, 1), "2010-06-29": (0.80, 1)}


def test_default_preset_registers_maps_four_and_ten_years_old() -> None:
    source = source_from_mosaics(REFERENCE, [FOUR_YEARS, TEN_YEARS], same_date=False)
    assert source.condition_gap_years == pytest.approx({"2016-08-16": 4.04, "2010-06-29": 10.17}, abs=0.01)
    config = BenchConfig(
        backends=(DEFAULT_PRESET,),
        samples=24,
        compass=True,
        altimeter=True,
        relocalise_every=0,
        threads=1,
        progress=False,
        seed=12,
    )
    outcomes, _ = run_benchmark(source, config)
    by_date = {
        s.condition: s for s in summarise(outcomes, gap_years=source.condition_gap_years, tile_gsd_m=5.0)
    }
    for date, (top1_floor, max_false) in FLOORS.items():
        summary = by_date[date]
        assert summary.top1_4n >= top1_floor, f"{date}: top-1 {summary.top1_4n:.3f} < {top1_floor}"
        false_accepts = sum(o.false_accept for o in outcomes if o.condition == date)
        assert false_accepts <= max_false, f"{date}: {false_accepts} false accepts"
        assert summary.centre_error_median_px <= 1.5
