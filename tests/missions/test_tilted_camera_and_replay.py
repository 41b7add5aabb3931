"""A camera tilted 20 deg on its mount flies the mission, and a flight's results folder replays.

* Lockstep, ``sim.camera_pitch_deg: -70``: the navigator rectifies every frame by the attitude of
  its moment and reaches the goal; ``uasnav replay`` of that folder (its ``camera.mp4`` and
  ``ground_truth.csv``) recognises the same share of frames as the flight did, within 5 %.
* SITL (real MAVLink, the camera stream): the folder's ``camera.mp4``, ``telemetry.tlog`` (GPS-
  denied: attitude and altitude only) and ``ground_truth.csv`` (the truth) replay the same way.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from mission_helpers import SMALL_MISSION, use_shared_world_cache

from uasnav.cli import main
from uasnav.missions.runner import run_mission
from uasnav.missions.spec import resolve_mission

pytest.importorskip("uasnav.sim.simulator")

TILTED = [*SMALL_MISSION, "sim.camera_pitch_deg=-70"]


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    use_shared_world_cache(tmp_path_factory, monkeypatch)


def _flight_rate(folder: Path) -> float:
    recognitions = json.loads((folder / "navigation.json").read_text())["recognitions"]
    return sum(1 for r in recognitions if r["landmark_id"]) / len(recognitions)


def _rates_before_the_final_centring(flight: Path, replay: Path) -> tuple[float, float]:
    """The flight's and the replay's recognition rates over the same frames: every frame the
    navigator decided on before its final centring over the goal.

    camera.mp4 holds every frame the navigator decided on, in order (and may end with one written
    after the last decision), so frame i of the replay is decision i of the flight. Over the goal
    the two choose candidates differently by design (the flight: its route's landmark and 4
    neighbours; the replay, which knows no route: the 8 around its fused estimate), and a tilted
    camera over a corner landmark sees the other cells: there the rates need not agree.
    """
    recognitions = json.loads((flight / "navigation.json").read_text())["recognitions"]
    with (replay / "replay.csv").open(newline="") as stream:
        replayed = list(csv.DictReader(stream))
    assert len(recognitions) <= len(replayed) <= len(recognitions) + 2
    states = [r["state"] for r in recognitions]
    final = len(states)
    while final > 0 and states[final - 1] == "centering":
        final -= 1
    assert final >= 20, f"only {final} decisions before the final centring"
    flight_rate = sum(1 for r in recognitions[:final] if r["landmark_id"]) / final
    replay_rate = sum(1 for r in replayed[:final] if r["status"] == "recognised") / final
    return flight_rate, replay_rate


def _replay(folder: Path, telemetry: str, out: Path) -> dict:
    from uasnav.missions.plan import resolve_plan

    spec = resolve_mission("residential-block", TILTED)
    world_dir = resolve_plan(spec).world_dir
    argv = ["replay", "--video", str(folder / "camera.mp4"), "--telemetry", str(folder / telemetry)]
    argv += ["--world", str(world_dir), "--min-height-m", "55", "--out", str(out)]
    assert main(argv) == 0
    return json.loads((out / "result.json").read_text())


def test_a_lockstep_mission_with_a_20_degree_tilted_camera_reaches_its_goal_and_replays(
    tmp_path: Path,
) -> None:
    spec = resolve_mission("residential-block", TILTED)
    assert spec.sim.camera_pitch_deg == -70.0
    flight = tmp_path / "flight"
    result = run_mission(spec, flight, mode="lockstep", progress=False)
    assert result.success, result.reason
    assert result.final_error_m is not None and result.final_error_m < 3.0
    assert (flight / "camera.srt").is_file()
    replay = _replay(flight, "ground_truth.csv", tmp_path / "replay")
    summary = replay["summary"]
    assert replay["kind"] == "replay" and replay["clock"].startswith("camera.srt")
    assert replay["camera"] == {"hfov_deg": pytest.approx(77.3196), "pitch_deg": -70.0, "mount": "body"}
    assert summary["frames_processed"] >= 0.9 * len(
        json.loads((flight / "navigation.json").read_text())["recognitions"]
    )
    flight_rate, replay_rate = _rates_before_the_final_centring(flight, tmp_path / "replay")
    assert abs(replay_rate - flight_rate) <= 0.05
    assert replay["flight"]["recognition_rate"] == pytest.approx(_flight_rate(flight))
    assert summary["fused_error_m"]["p50"] < 1.0  # the camera's position, tilted 20 deg at 60 m
    assert (tmp_path / "replay" / "replay.png").stat().st_size > 5000
    _a_sigterm_the_moment_the_replay_is_locked_still_writes_its_result(flight, tmp_path / "stopped")


def _a_sigterm_the_moment_the_replay_is_locked_still_writes_its_result(flight: Path, out: Path) -> None:
    """Before the replay's own handling (the recogniser's build), a signal left an empty folder."""
    from process_helpers import sigterm_once_locked

    from uasnav.missions.plan import resolve_plan

    world_dir = resolve_plan(resolve_mission("residential-block", TILTED)).world_dir
    argv = ["replay", "--video", str(flight / "camera.mp4"), "--telemetry", str(flight / "ground_truth.csv")]
    sigterm_once_locked([*argv, "--world", str(world_dir), "--min-height-m", "55", "--out", str(out)], out)
    stopped = json.loads((out / "result.json").read_text())
    assert stopped["status"] == "interrupted" and stopped["signal"] == "SIGTERM", stopped
    assert stopped["kind"] == "replay" and stopped["video"].endswith("camera.mp4")


@pytest.mark.sitl
def test_replay_of_a_sitl_results_folder_reproduces_the_flights_recognition_rate(tmp_path: Path) -> None:
    spec = resolve_mission("residential-block", TILTED)
    flight = tmp_path / "flight"
    run_mission(spec, flight, mode="sitl", progress=False)
    for name in ("camera.mp4", "camera.srt", "telemetry.tlog", "ground_truth.csv"):
        assert (flight / name).is_file(), name
    replay = _replay(flight, "telemetry.tlog", tmp_path / "replay")
    summary = replay["summary"]
    assert replay["telemetry_format"] == "tlog"
    assert replay["truth"].endswith("ground_truth.csv")  # a GPS-denied tlog has no position
    flight_rate, replay_rate = _rates_before_the_final_centring(flight, tmp_path / "replay")
    assert abs(replay_rate - flight_rate) <= 0.05
    decided = len(json.loads((flight / "navigation.json").read_text())["recognitions"])
    assert abs(summary["recognition_rate"] - _flight_rate(flight)) <= 0.05 + 2 / decided
    assert summary["fused_error_m"]["p50"] < 1.0
