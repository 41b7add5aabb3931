"""Signals to ``uasnav mission run`` and ``uasnav fly`` lose nothing and leave nothing running (issue 11, #2, #3).

Each test starts the real command as a user would, waits for a point in the run's own log (the
navigator's "arrived over" lines, or its take-off), sends the signal, and checks the results
folder (``interrupted``, the landmarks visited, steps, frames, a playable video, ground truth,
navigation log, trajectory), the exit code (128 + the signal) and that no process it started
is left (``/proc``: its process tree, and whatever holds a file of the run open).
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
from mission_helpers import SMALL_MISSION, use_shared_world_cache
from process_helpers import CORNER_TO_CORNER, UasnavProcess, descendants, processes_holding, wait_gone

pytest.importorskip("uasnav.sim.simulator")

#: wall seconds a whole run may take on a loaded machine (a few tens when idle)
RUN_BOUND_S = 400.0
#: wall seconds from the signal to the process's exit (a few when idle: plots, video, teardown)
STOP_BOUND_S = 90.0


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    use_shared_world_cache(tmp_path_factory, monkeypatch)


def _mission_run(out: Path, mode: str, overrides: list[str]) -> UasnavProcess:
    args = ["mission", "run", "residential-block", "--mode", mode, "--no-progress", "--out", str(out)]
    for item in overrides:
        args += ["--set", item]
    return UasnavProcess(args)


def _video_frames(path: Path) -> int:
    import cv2

    capture = cv2.VideoCapture(str(path))
    try:
        assert capture.isOpened(), f"{path} does not open"
        frames = 0
        while capture.read()[0]:
            frames += 1
        return frames
    finally:
        capture.release()


def _assert_kept_what_it_gathered(out: Path, signum: int, *, visited_at_least: int) -> dict:
    data = json.loads((out / "result.json").read_text())
    assert data["status"] == "interrupted" and data["signal"] == signal.Signals(signum).name, data["reason"]
    assert data["success"] is False and data["reason"].startswith("interrupted by")
    assert len(data["landmarks_visited"]) >= visited_at_least, data["landmarks_visited"]
    assert data["frames_processed"] > 0 and data["mission_time_s"] > 0
    assert data["final_error_m"] is not None, "evaluated against the ground truth gathered so far"
    for name in ("navigation.json", "trajectory.png", "ground_truth.csv", "camera.mp4"):
        assert (out / name).is_file(), name
    assert _video_frames(out / "camera.mp4") >= 2, "the video is finalised and playable"
    navigation = json.loads((out / "navigation.json").read_text())
    assert navigation["visited"] == data["landmarks_visited"]
    assert len(navigation["actions"]) == data["steps"]
    assert len((out / "ground_truth.csv").read_text().splitlines()) > 100
    return data


def _assert_nothing_left(run: UasnavProcess, started: list[int], out: Path) -> None:
    assert wait_gone(started, 30.0) == [], f"processes it started still run: {started}"
    assert processes_holding(out) == [], "nobody holds a file of the run open"


@pytest.mark.parametrize(
    ("signum", "after_visits"),
    [(signal.SIGTERM, 2), (signal.SIGINT, 2), (signal.SIGHUP, 2)],
    ids=["SIGTERM-in-flight", "SIGINT-in-flight", "SIGHUP-in-flight"],  # SIGHUP: a closed terminal (issue 18)
)
def test_lockstep_mission_interrupted_in_flight_keeps_everything(
    tmp_path: Path, signum: int, after_visits: int
) -> None:
    out = tmp_path / "run"
    run = _mission_run(out, "lockstep", CORNER_TO_CORNER)
    try:
        run.wait_for(
            lambda lines: sum("arrived over" in x for x in lines) >= after_visits, RUN_BOUND_S, "visits"
        )
        run.send(signum)
        assert run.finish(STOP_BOUND_S) == 128 + signum
    finally:
        run.kill_tree()
    data = _assert_kept_what_it_gathered(out, signum, visited_at_least=after_visits)
    assert data["landmarks_visited"][:2] == ["r2c0", "r1c0"] and data["steps"] >= 1
    assert "in flight" in data["reason"]
    assert processes_holding(out) == []


def test_lockstep_mission_interrupted_while_taking_off_writes_its_folder(tmp_path: Path) -> None:
    out = tmp_path / "run"
    run = _mission_run(out, "lockstep", CORNER_TO_CORNER)
    try:
        run.wait_for(lambda lines: any("-> taking_off" in x for x in lines), RUN_BOUND_S, "the take-off")
        run.send(signal.SIGINT)
        assert run.finish(STOP_BOUND_S) == 128 + signal.SIGINT
    finally:
        run.kill_tree()
    data = json.loads((out / "result.json").read_text())
    assert data["status"] == "interrupted" and data["signal"] == "SIGINT"
    assert "interrupted (SIGINT)" in "\n".join(run.lines)  # the CLI's one line
    navigation = json.loads((out / "navigation.json").read_text())
    assert navigation["transitions"][0]["target"] == "taking_off"
    assert (out / "trajectory.png").is_file() and (out / "ground_truth.csv").is_file()


@pytest.mark.sitl
def test_sitl_mission_sigterm_in_flight_keeps_everything_and_stops_the_simulator(tmp_path: Path) -> None:
    out = tmp_path / "run"
    run = _mission_run(out, "sitl", CORNER_TO_CORNER)
    started: list[int] = []
    try:
        run.wait_for(lambda lines: sum("arrived over" in x for x in lines) >= 2, RUN_BOUND_S, "two visits")
        started = descendants(run.pid)
        assert started, "the simulator runs as a child process"
        run.send(signal.SIGTERM)
        assert run.finish(STOP_BOUND_S) == 128 + signal.SIGTERM
    finally:
        run.kill_tree()
    _assert_kept_what_it_gathered(out, signal.SIGTERM, visited_at_least=2)
    assert (out / "telemetry.tlog").stat().st_size > 0
    log = (out / "sim.log").read_text()
    assert "stopped by SIGINT" in log, "the bounded teardown stopped the simulator (SIGINT first)"
    assert "simulator process stopped (exit code 0)" in "\n".join(run.lines)
    _assert_nothing_left(run, started, out)


@pytest.mark.sitl
def test_kill_9_of_the_agent_ends_the_simulator_child(tmp_path: Path) -> None:
    """No orphan: the simulator gets SIGTERM from the kernel when its agent dies, and closes its logs."""
    out = tmp_path / "run"
    run = _mission_run(out, "sitl", SMALL_MISSION)
    try:
        run.wait_for(lambda lines: any("-> taking_off" in x for x in lines), RUN_BOUND_S, "the take-off")
        started = descendants(run.pid)
        assert started, "the simulator runs as a child process"
        run.send(signal.SIGKILL)
        assert run.finish(30.0) == -signal.SIGKILL
        killed_at = time.monotonic()
        left = wait_gone(started, 30.0)
        # Its stop deadline (sim_process.STOP_DEADLINE_S, 20 s) writes its stacks to sim.log.
        assert left == [], f"the simulator outlived its agent; sim.log ends: {_tail(out / 'sim.log')}"
        gone_after_s = time.monotonic() - killed_at
    finally:
        run.kill_tree()
    assert gone_after_s < 30.0
    # It stopped as on SIGTERM (not by its deadline: that would be a teardown that hung).
    assert "stopped by SIGTERM" in (out / "sim.log").read_text(), _tail(out / "sim.log")
    truth = (out / "sim" / "ground_truth.csv").read_text()
    assert truth.endswith("\n"), "ground truth closed on a whole row"
    size = (out / "sim" / "ground_truth.csv").stat().st_size
    time.sleep(1.0)
    assert (out / "sim" / "ground_truth.csv").stat().st_size == size, "nothing writes it any more"
    assert processes_holding(out) == []


def _tail(path: Path, chars: int = 4000) -> str:
    return path.read_text(errors="replace")[-chars:] if path.is_file() else "(no log)"


@pytest.mark.sitl
def test_kill_9_of_the_simulator_is_an_error_naming_it(tmp_path: Path) -> None:
    """Issue 18 #8: the simulator child killed in flight; the result said the link was lost (``failed``)."""
    out = tmp_path / "run"
    # In flight as soon as the navigator flies (its loop runs): a 20 m climb, not the mission's 60 m.
    run = _mission_run(out, "sitl", [*SMALL_MISSION, "altitude_m=20"])
    try:
        run.wait_for(lambda lines: any("-> confirming_start" in x for x in lines), RUN_BOUND_S, "the flight")
        (simulator,) = [
            p for p in descendants(run.pid) if "sim_process" in Path(f"/proc/{p}/cmdline").read_text()
        ]
        os.kill(simulator, signal.SIGKILL)
        assert run.finish(STOP_BOUND_S) == 1
    finally:
        run.kill_tree()
    data = json.loads((out / "result.json").read_text())
    assert data["status"] == "error" and data["success"] is False, data["reason"]
    assert (
        "the simulator process exited during the flight (exit code -9, killed by SIGKILL)" in data["reason"]
    )
    assert "link to the vehicle lost" not in data["reason"]
    assert (out / "navigation.json").is_file() and (out / "ground_truth.csv").is_file()
    assert processes_holding(out) == []


def _truth_altitude_m(out: Path) -> float:
    """The simulator's latest whole ground-truth row's height (m), or NaN before there is one."""
    path = out / "sim" / "ground_truth.csv"
    if not path.is_file():
        return float("nan")
    rows = [line.split(",") for line in path.read_text().split("\n")[1:-1]]  # the last may be cut
    return float(rows[-1][3]) if rows and len(rows[-1]) > 3 else float("nan")


@pytest.mark.sitl
def test_kill_9_of_the_simulator_during_take_off_ends_the_run_at_once(tmp_path: Path) -> None:
    """The take-off waited out its 90 s timeout after the simulator died; now the wait ends at once,
    and the run is an ``error`` naming the simulator's exit code."""
    out = tmp_path / "run"
    run = _mission_run(out, "sitl", SMALL_MISSION)
    try:
        run.wait_for(lambda lines: any("-> taking_off" in x for x in lines), RUN_BOUND_S, "the take-off")
        run.wait_for(lambda _: _truth_altitude_m(out) > 3.0, RUN_BOUND_S, "the climb")
        assert not any("-> confirming_start" in x for x in run.lines), "still taking off"
        (simulator,) = [
            p for p in descendants(run.pid) if "sim_process" in Path(f"/proc/{p}/cmdline").read_text()
        ]
        os.kill(simulator, signal.SIGKILL)
        killed_at_s = time.monotonic()  # the navigator's clock on a real link (time.monotonic)
        assert run.finish(STOP_BOUND_S) == 1
    finally:
        run.kill_tree()
    data = json.loads((out / "result.json").read_text())
    assert data["status"] == "error" and data["success"] is False, data["reason"]
    assert (
        "the simulator process exited during the flight (exit code -9, killed by SIGKILL)" in data["reason"]
    )
    (aborted,) = json.loads((out / "navigation.json").read_text())["transitions"][-1:]
    assert (aborted["source"], aborted["target"]) == ("taking_off", "aborted")
    assert "the simulator process exited" in aborted["reason"], aborted["reason"]
    # The take-off's timeout is 90 s; the wait now ends within a poll of the exit (bound: load).
    assert aborted["time_s"] - killed_at_s < 30.0, aborted
    assert processes_holding(out) == []


@pytest.mark.sitl
@pytest.mark.slow
def test_sitl_mission_sigint_in_flight_keeps_everything(tmp_path: Path) -> None:
    out = tmp_path / "run"
    run = _mission_run(out, "sitl", CORNER_TO_CORNER)
    started: list[int] = []
    try:
        run.wait_for(lambda lines: sum("arrived over" in x for x in lines) >= 3, RUN_BOUND_S, "three visits")
        started = descendants(run.pid)
        run.send(signal.SIGINT)
        assert run.finish(STOP_BOUND_S) == 128 + signal.SIGINT
    finally:
        run.kill_tree()
    _assert_kept_what_it_gathered(out, signal.SIGINT, visited_at_least=3)
    _assert_nothing_left(run, started, out)


@pytest.mark.sitl
@pytest.mark.slow
def test_fly_sigterm_in_flight_lands_and_writes_its_folder(tmp_path: Path) -> None:
    """``uasnav fly`` on the simulator as the drone: SIGTERM holds, lands, and ends ``interrupted``."""
    import socket

    from uasnav.missions.plan import resolve_plan
    from uasnav.missions.sitl import sitl_simulator
    from uasnav.missions.spec import resolve_mission

    spec = resolve_mission("residential-block", CORNER_TO_CORNER)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = int(probe.getsockname()[1])
    (tmp_path / "vehicle").mkdir()
    out = tmp_path / "fly"
    with sitl_simulator(resolve_plan(spec), tmp_path / "vehicle", relay_port=port) as sim:
        args = ["fly", "--connect", f"udpin://127.0.0.1:{port}", "--camera", sim.urls["camera_stream"]]
        args += ["--mission", "residential-block", "--out", str(out), "--no-progress"]
        for item in CORNER_TO_CORNER:
            args += ["--set", item]
        run = UasnavProcess(args)
        try:
            run.wait_for(
                lambda lines: any("arrived over" in x for x in lines), RUN_BOUND_S, "the first visit"
            )
            run.send(signal.SIGTERM)
            assert run.finish(240.0) == 128 + signal.SIGTERM
        finally:
            run.kill_tree()
    data = json.loads((out / "result.json").read_text())
    assert data["status"] == "interrupted" and data["signal"] == "SIGTERM" and data["mode"] == "real"
    assert data["failsafe_engaged"] == "land" and data["landmarks_visited"]
    truth = (tmp_path / "vehicle" / "sim" / "ground_truth.csv").read_text().splitlines()
    assert float(truth[-1].split(",")[3]) < 0.5, "the vehicle landed before the agent exited"
    assert _video_frames(out / "camera.mp4") >= 1, "the video is finalised and playable"
