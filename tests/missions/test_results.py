"""Results folder pieces: path length, percentiles, result.json round trip, plots and video."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from uasnav.errors import MissionError
from uasnav.missions.results import (
    RESULT_SCHEMA_VERSION,
    MissionResult,
    TruthSample,
    VideoRecorder,
    horizontal_path_length_m,
    latency_percentiles,
    plot_trajectory,
    read_result_json,
    read_truth_csv,
    write_result_json,
    write_truth_csv,
)


def test_path_length_counts_horizontal_travel_in_the_air_only() -> None:
    samples = [TruthSample(0.0, 0.0, 0.0, 0.0), TruthSample(1.0, 0.0, 0.0, 30.0)]  # climb: 0 m
    samples += [TruthSample(1.0 + i, 3.0 * i, 4.0 * i, 30.0) for i in range(1, 11)]  # 10 x 5 m
    rng = np.random.default_rng(0)
    samples += [
        TruthSample(20.0 + i * 0.02, 30.0 + rng.normal(0, 0.005), 40.0, 30.0) for i in range(500)
    ]  # hover jitter
    samples.append(TruthSample(40.0, 100.0, 100.0, 0.0))  # on the ground: not counted
    assert math.isclose(horizontal_path_length_m(samples), 50.0, abs_tol=0.2)


def test_latency_percentiles() -> None:
    stats = latency_percentiles([0.1] * 98 + [1.0, 2.0])
    assert stats["p50"] == pytest.approx(0.1) and stats["max"] == 2.0 and 0.1 < stats["p99"] <= 2.0  # type: ignore[operator]
    assert latency_percentiles([])["p50"] is None


def test_result_json_round_trip_and_schema_check(tmp_path: Path) -> None:
    result = MissionResult(
        mission="m", mode="lockstep", condition="summer-noon-clear", seed=3, final_error_m=math.nan
    )
    path = write_result_json(tmp_path, result)
    data = read_result_json(path)
    assert (
        data["schema_version"] == RESULT_SCHEMA_VERSION
        and data["final_error_m"] is None
        and data["seed"] == 3
    )
    path.write_text(json.dumps({**data, "schema_version": 999}))
    with pytest.raises(MissionError, match="schema_version"):
        read_result_json(path)


def test_truth_csv_round_trip(tmp_path: Path) -> None:
    samples = [TruthSample(0.1 * i, float(i), -float(i), 60.0, 1.0, -1.0, 0.0, 0.0) for i in range(5)]
    write_truth_csv(tmp_path / "t.csv", samples)
    back = read_truth_csv(tmp_path / "t.csv")
    assert [round(s.east_m, 3) for s in back] == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_trajectory_png_and_video(tmp_path: Path) -> None:
    truth = [TruthSample(i, 2.0 * i, i, 30.0) for i in range(20)]
    plot_trajectory(
        tmp_path / "trajectory.png",
        truth=truth,
        landmarks_enu_m=[("r0c0", 0.0, 0.0), ("r0c1", 40.0, 0.0)],
        recognitions_enu_m=[(1.0, 1.0)],
        start_id="r0c0",
        goal_id="r0c1",
    )
    assert (tmp_path / "trajectory.png").stat().st_size > 5000
    video = VideoRecorder(tmp_path / "camera.mp4", every_n=2, width_px=160)
    for i in range(10):
        video.add(np.full((120, 160, 3), 20 * i, np.uint8), [f"frame {i}"])
    assert video.close() == "camera.mp4"
    assert video.frames_written == 5
    import cv2

    capture = cv2.VideoCapture(str(tmp_path / "camera.mp4"))
    count = 0
    while capture.read()[0]:
        count += 1
    capture.release()
    assert count == 5
