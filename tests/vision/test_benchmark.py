"""The benchmark's sampling, scoring and report on the small synthetic world."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from vision_synthetic import TILE_FOOTPRINT_M, TILE_SIZE_PX, SmallWorld

from uasnav.perturbation import CONDITIONS
from uasnav.vision.benchmark import (
    BenchConfig,
    BenchSource,
    draw_samples,
    run_benchmark,
    summarise,
    write_report,
)


def _source(world: SmallWorld) -> BenchSource:
    return BenchSource(
        name="small synthetic world",
        grid=world.grid,
        tile_footprint_m=TILE_FOOTPRINT_M,
        tile_size_px=TILE_SIZE_PX,
        load_tile_rgb=world.tile,
        flight_mosaic=lambda name: world.flight,
        image_effects=lambda name: CONDITIONS[name].image,
        conditions=("summer-noon-haze", "summer-noon-sensor"),
        source_key="small-world-7",
    )


def test_samples_respect_the_protocol(small_world: SmallWorld) -> None:
    grid = small_world.grid
    samples = draw_samples(grid, "x", 200, np.random.default_rng(0), heading_free=True)
    for s in samples:
        lm = grid.landmark(s.landmark_id)
        assert (
            abs(s.true_offset_east_m) <= grid.spacing_east_m / 2
            and abs(s.true_offset_north_m) <= grid.spacing_north_m / 2
        )
        assert s.east_m - lm.center_east_m == pytest.approx(s.true_offset_east_m)
        assert grid.nearest(s.east_m, s.north_m).id == s.landmark_id
        assert s.landmark_id in s.candidates and s.landmark_id not in s.false_candidates
        assert 0.8 <= s.scale <= 1.2 and -math.pi <= s.heading_ned_rad <= math.pi
    headings = np.array([s.heading_ned_rad for s in samples])
    assert headings.min() < -2.5 and headings.max() > 2.5  # really heading-free
    again = draw_samples(grid, "x", 200, np.random.default_rng(0), heading_free=True)
    assert again == samples


def test_benchmark_scores_and_reports(small_world: SmallWorld, tmp_path) -> None:
    config = BenchConfig(backends=("sift",), samples=6, seed=3, threads=1, progress=False, relocalise_every=3)
    outcomes, metadata = run_benchmark(_source(small_world), config)
    assert len(outcomes) == 12
    for o in outcomes:
        if o.decision_correct:
            assert o.centre_error_m < 1.0 and o.heading_error_rad < 0.05
        else:
            assert math.isnan(o.centre_error_m)
        assert o.extract_s > 0 and o.match_s > 0
    (overall,) = summarise(outcomes, group_by_condition=False)
    assert overall.top1_4n >= 0.8 and overall.false_accept <= 0.1
    assert overall.relocalise_samples == 4
    out = write_report(outcomes, metadata, tmp_path / "bench")
    for name in (
        "samples.csv",
        "summary.csv",
        "summary.md",
        "result.json",
        "top1_by_condition.png",
        "latency.png",
    ):
        assert (out / name).is_file()
    with (out / "summary.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert {r["condition"] for r in rows} == {"summer-noon-haze", "summer-noon-sensor", "all"}
    assert "| sift | all | 12 |" in (out / "summary.md").read_text()


def test_a_condition_that_cannot_render_is_skipped_not_fatal(small_world: SmallWorld, tmp_path) -> None:
    from uasnav.errors import WorldError

    source = _source(small_world)

    def flight(name: str):
        if name == "summer-noon-sensor":
            raise WorldError("layout raster missing")
        return small_world.flight

    source.flight_mosaic = flight
    config = BenchConfig(backends=("sift",), samples=2, threads=1, progress=False, relocalise_every=0)
    outcomes, metadata = run_benchmark(source, config)
    assert {o.condition for o in outcomes} == {"summer-noon-haze"}
    assert "summer-noon-sensor" in metadata["skipped_conditions"]
    assert (
        "Skipped condition summer-noon-sensor"
        in (write_report(outcomes, metadata, tmp_path) / "summary.md").read_text()
    )
