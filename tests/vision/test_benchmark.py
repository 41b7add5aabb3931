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
    summary = (out / "summary.md").read_text()
    # Every row says the tile footprint and GSD it was measured at, and whether a drone sees that.
    scale = "96 x 72 m @ 0.15 m/px (drone scale)"
    assert f"| sift | all | {scale} | 12 |" in summary
    rows = [line for line in summary.splitlines() if line.startswith("| sift |")]
    assert len(rows) == 3 and all(f"| {scale} |" in line for line in rows)
    assert "tiles 96 x 72 m @ 0.15 m/px (drone scale)" in summary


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


def test_fused_transits_are_scored_against_the_last_frame(small_world: SmallWorld, tmp_path) -> None:
    from uasnav.vision.bench import run_sequences, write_sequence_report

    config = BenchConfig(
        backends=("sift",), samples=3, seed=5, threads=1, progress=False, relocalise_every=0, sequence=3
    )
    outcomes, metadata = run_sequences(_source(small_world), config)
    assert len(outcomes) == 6 and all(o.frames == 3 for o in outcomes)
    for o in outcomes:
        assert not (o.fused_correct and o.fused_false_accept)
        assert 0.0 <= o.fused_probability <= 1.0 and 0 <= o.frames_recognised <= 3
        if o.fused_correct:
            assert o.fused_position_error_m < 5.0
    assert sum(o.fused_correct for o in outcomes) >= 4
    out = write_sequence_report(outcomes, metadata, tmp_path)
    assert "| sift | summer-noon-haze |" in (out / "sequence_summary.md").read_text()


def test_transits_end_in_the_landmarks_cell_and_move_by_the_velocity(small_world: SmallWorld) -> None:
    from uasnav.vision.bench import draw_transits

    grid = small_world.grid
    for transit in draw_transits(grid, "x", 30, 4, np.random.default_rng(1)):
        last = transit.frames[-1]
        assert last.landmark_id == transit.landmark_id == grid.nearest(last.east_m, last.north_m).id
        for a, b in zip(transit.frames, transit.frames[1:], strict=False):
            assert b.east_m - a.east_m == pytest.approx(transit.velocity_en_m_s[0] * transit.dt_s)
            assert b.north_m - a.north_m == pytest.approx(transit.velocity_en_m_s[1] * transit.dt_s)


def test_flight_dates_come_from_file_names() -> None:
    import datetime as dt

    from uasnav.errors import ConfigError
    from uasnav.vision.bench import date_from_name
    from uasnav.vision.bench.sources import gap_years

    assert date_from_name("m_4709963_se_14_1_20160816.tif") == dt.date(2016, 8, 16)
    assert gap_years(dt.date(2020, 8, 31), dt.date(2010, 6, 29)) == pytest.approx(10.17, abs=0.01)
    with pytest.raises(ConfigError, match="--dates"):
        date_from_name("mosaic.tif")


def test_smaller_orthophoto_tiles_keep_the_default_proportions_at_drone_scale(
    small_world: SmallWorld,
) -> None:
    # The issue-21 proxy of a real drone-scale pair: 256 x 192 px tiles at 0.15 m/px cut from the
    # reference mosaic, on a grid of the default tile/spacing proportions (2.4).
    from uasnav.vision.bench.sources import source_over_mosaics

    source = source_over_mosaics(
        name="small world at 256 px",
        reference=small_world.reference,
        flights={"date-b": small_world.flight},
        tile_size_px=(256, 192),
        spacing_tiles=2.4,
        source_key="small-world-7",
        tile_gsd_m=0.15,
    )
    assert source.tile_footprint_m == pytest.approx((38.4, 28.8))
    assert source.tile_gsd_m == pytest.approx(0.15)
    assert source.grid.spacing_east_m == pytest.approx(38.4 / 2.4)
    assert source.grid.rows >= 3 and source.grid.cols >= 3
    assert source.source_key != "small-world-7"  # another tile geometry: other cached features
    lm = source.grid.landmarks[4]
    tile = source.load_tile_rgb(lm.id)
    assert tile.shape == (192, 256, 3)
    expected = small_world.reference.view(
        lm.center_east_m, lm.center_north_m, footprint_m=(38.4, 28.8), size_px=(256, 192)
    )
    assert np.array_equal(tile, expected)
    frame = source.frame(
        lm.center_east_m, lm.center_north_m, 0.0, 1.0, "date-b", None, np.random.default_rng(0)
    )
    assert frame.shape == (192, 256, 3)
