"""Signals to ``uasnav sweep`` and resuming it (issue 11, #4, #10).

The sweep runs as a user runs it (``uasnav sweep FILE --out DIR``, a subprocess); its runs are
``sweep_helpers:slow_run``, which lasts ``SWEEP_RUN_S`` seconds unless a stop signal ends it
``interrupted`` (as a mission does), logs every execution, and marks its folder when it starts:
the tests wait for that, not for a fixed time. One slow test sweeps real lockstep missions.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from process_helpers import UasnavProcess, descendants, wait_gone

from uasnav.missions.sweep_exec import MARKER_NAME, Holder, read_marker, run_lock, this_process

HERE = Path(__file__).parent
SIGNAL_BOUND_S = 120.0  # from the signal to the sweep's exit, on a loaded machine (seconds when idle)


def _sweep_file(
    tmp_path: Path, *, workers: int, backend: str = "local", jobs: int = 6, **changes: object
) -> Path:
    conditions = ["summer-noon-clear", "spring-noon-clear", "autumn-noon-clear"]
    spec = {
        "mission": "residential-block",
        "mode": "lockstep",
        "conditions": conditions,
        "seeds": list(range(jobs // len(conditions))),
        "run_function": "sweep_helpers:slow_run",
        "backend": backend,
        "workers": workers,
        **changes,
    }
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _env(run_s: float) -> dict[str, str]:
    path = os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])
    return {"PYTHONPATH": path, "SWEEP_RUN_S": str(run_s)}


def _executions(out: Path) -> list[str]:
    log = out / "executions.log"
    return [line.split()[0] for line in log.read_text().splitlines()] if log.exists() else []


def _started(out: Path) -> list[Path]:
    return sorted(out.glob("runs/*/started"))


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "sweep.csv").open() as handle:
        return list(csv.DictReader(handle))


def _wait_started(sweep: UasnavProcess, out: Path, count: int) -> None:
    sweep.wait_for(lambda _: len(_started(out)) >= count, 180.0, f"{count} runs under way")


def _sweep_to_the_end(spec: Path, out: Path, run_s: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uasnav.cli", "sweep", str(spec), "--out", str(out)],
        env={**os.environ, **_env(run_s)},
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_ends_the_sweep_and_its_workers_and_the_sweep_resumes(tmp_path: Path, signum: int) -> None:
    spec, out = _sweep_file(tmp_path, workers=2), tmp_path / "out"
    sweep = UasnavProcess(["sweep", str(spec), "--out", str(out)], env=_env(120.0))
    try:
        _wait_started(sweep, out, 2)
        workers = descendants(sweep.pid)
        assert len(workers) >= 2
        sweep.send(signum)
        assert sweep.finish(SIGNAL_BOUND_S) == 128 + signum
    finally:
        sweep.kill_tree()
    assert wait_gone(workers, 30.0) == [], "no worker outlives the sweep"
    # No queued run started after the signal; the two that ran were interrupted and say so.
    assert len(_executions(out)) == 2
    rows = _rows(out)
    assert len(rows) == 2 and {r["status"] for r in rows} == {"interrupted"}
    assert not list(out.glob(f"runs/*/{MARKER_NAME}")), "every run folder was released"
    assert f"interrupted by {signal.Signals(signum).name}" in "\n".join(sweep.lines)

    # Resume: the interrupted runs and the never-started ones run, once each.
    resumed = _sweep_to_the_end(spec, out, run_s=0.1)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    rows = _rows(out)
    assert len(rows) == 6 and {r["status"] for r in rows} == {"success"}
    runs = _executions(out)
    interrupted_first = set(runs[:2])
    assert sorted(runs[2:]) == sorted(r["job_id"] for r in rows), "each unfinished run ran once more"
    assert all(runs.count(job) == 2 for job in interrupted_first)
    # A finished sweep resumed again runs nothing.
    again = _sweep_to_the_end(spec, out, run_s=0.1)
    assert again.returncode == 0 and len(_executions(out)) == len(runs)


def test_a_resume_beside_a_live_sweep_never_runs_its_locked_run(tmp_path: Path) -> None:
    spec, out = _sweep_file(tmp_path, workers=1), tmp_path / "out"
    first = UasnavProcess(["sweep", str(spec), "--out", str(out)], env=_env(120.0))
    try:
        _wait_started(first, out, 1)
        live = _started(out)[0].parent.name
        marker = read_marker(out / "runs" / live)
        assert marker is not None and marker.pid == first.pid  # in process: the sweep holds it
        # A second sweep on the same folder while the first one runs: it leaves the live run alone.
        second = _sweep_to_the_end(spec, out, run_s=0.1)
        assert second.returncode == 1, second.stderr[-2000:]
        assert "no result yet" in second.stdout
        assert _executions(out).count(live) == 1, "the locked run was not run a second time"
        assert len(_rows(out)) == 5
        first.send(signal.SIGTERM)
        assert first.finish(SIGNAL_BOUND_S) == 128 + signal.SIGTERM
    finally:
        first.kill_tree()
    third = _sweep_to_the_end(spec, out, run_s=0.1)
    assert third.returncode == 0, third.stderr[-2000:]
    runs = _executions(out)
    assert runs.count(live) == 2 and all(runs.count(job) == 1 for job in set(runs) - {live})
    assert len(_rows(out)) == 6


def test_kill_9_of_a_sweep_ends_its_workers(tmp_path: Path) -> None:
    spec, out = _sweep_file(tmp_path, workers=2), tmp_path / "out"
    sweep = UasnavProcess(["sweep", str(spec), "--out", str(out)], env=_env(120.0))
    try:
        _wait_started(sweep, out, 2)
        workers = descendants(sweep.pid)
        sweep.send(signal.SIGKILL)
        assert sweep.finish(30.0) == -signal.SIGKILL
        assert wait_gone(workers, 30.0) == [], "the workers died with the sweep (PR_SET_PDEATHSIG)"
    finally:
        sweep.kill_tree()
    time.sleep(0.5)
    assert len(_executions(out)) == 2, "no orphaned worker went on with queued runs"
    resumed = _sweep_to_the_end(spec, out, run_s=0.1)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert len(_rows(out)) == 6


def test_the_sweep_checks_its_missions_before_the_first_run(tmp_path: Path) -> None:
    for name, changes in {
        "override": {"overrides": ["altitude_m=2"]},
        "landmark": {"pairs": [["r0c0", "r99c99"]]},
        "mission": {"mission": "no-such-mission"},
        "world_overrides": {"overrides": ["world_overrides={grid: {rows: 0}}"]},
    }.items():
        case = tmp_path / name
        case.mkdir()
        spec, out = _sweep_file(case, workers=1, **changes), case / "out"
        started = time.monotonic()
        result = _sweep_to_the_end(spec, out, run_s=0.1)
        assert result.returncode == 2, (name, result.stderr)
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("uasnav: error: "), (name, result.stderr)
        assert not (out / "runs").exists() and time.monotonic() - started < 60.0, name


def test_a_sweep_with_a_crashed_run_exits_non_zero(tmp_path: Path) -> None:
    spec = _sweep_file(tmp_path, workers=1, jobs=3, run_function="sweep_helpers:crashing_run")
    result = _sweep_to_the_end(spec, tmp_path / "out", run_s=0.1)
    assert result.returncode == 1 and "3 runs crashed" in result.stderr
    assert {r["status"] for r in _rows(tmp_path / "out")} == {"crashed"}


# --- the run-folder lock ------------------------------------------------------------------------------


def test_a_marker_of_a_live_process_refuses_the_folder(tmp_path: Path) -> None:
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        time.sleep(0.2)
        live = Holder(sleeper.pid, _ticks(sleeper.pid), this_process().boot_id, this_process().host)
        (tmp_path / MARKER_NAME).write_text(json.dumps(live.__dict__))
        with run_lock(tmp_path) as holder:
            assert holder == live
        assert read_marker(tmp_path) == live, "a refused lock leaves the live marker alone"
        # The same pid with another start time: the pid was reused, the marker is stale.
        reused = Holder(sleeper.pid, live.start_ticks - 1, live.boot_id, live.host)
        (tmp_path / MARKER_NAME).write_text(json.dumps(reused.__dict__))
        with run_lock(tmp_path) as holder:
            marker = read_marker(tmp_path)
            assert holder is None and marker is not None and marker.pid == os.getpid()
    finally:
        sleeper.kill()
        sleeper.wait()


def _ticks(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19])


def test_a_marker_of_a_dead_process_or_garbage_is_taken_over_and_released(tmp_path: Path) -> None:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    me = this_process()
    for content in (json.dumps(Holder(dead.pid, 1, me.boot_id, me.host).__dict__), "not json", ""):
        (tmp_path / MARKER_NAME).write_text(content)
        with run_lock(tmp_path) as holder:
            assert holder is None
            marker = read_marker(tmp_path)
            assert marker is not None and marker.pid == os.getpid() and marker.start_ticks == me.start_ticks
        assert not (tmp_path / MARKER_NAME).exists(), "released on the way out"


@pytest.mark.slow
def test_sigterm_to_a_ray_sweep_cancels_its_tasks(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    spec, out = _sweep_file(tmp_path, workers=2, backend="ray"), tmp_path / "out"
    sweep = UasnavProcess(["sweep", str(spec), "--out", str(out)], env=_env(120.0))
    try:
        _wait_started(sweep, out, 2)
        sweep.send(signal.SIGTERM)
        assert sweep.finish(SIGNAL_BOUND_S) == 128 + signal.SIGTERM
    finally:
        sweep.kill_tree()
    assert len(_executions(out)) == 2, "cancelled tasks never started"
    assert {r["status"] for r in _rows(out)} == {"interrupted"}


@pytest.mark.slow
def test_sigterm_to_a_sweep_of_real_missions_keeps_what_they_gathered(
    tmp_path: Path, tmp_path_factory: pytest.TempPathFactory
) -> None:
    from mission_helpers import SMALL_MISSION

    cache = os.environ.get("UASNAV_TEST_CACHE", str(tmp_path_factory.getbasetemp() / "uasnav-cache"))
    spec = _sweep_file(
        tmp_path,
        workers=2,
        jobs=4,
        run_function="uasnav.missions.runner:run_sweep_job",
        overrides=[o for o in SMALL_MISSION if not o.startswith(("start=", "goal="))],
        pairs=[["r1c0", "r0c0"]],
        conditions=["summer-noon-clear", "spring-noon-clear"],
        seeds=[0, 1],
    )
    out = tmp_path / "out"
    sweep = UasnavProcess(["sweep", str(spec), "--out", str(out)], env={"UASNAV_CACHE": cache})
    try:
        sweep.wait_for(lambda _: len(list(out.glob("runs/*/camera.mp4"))) >= 2, 400.0, "two missions flying")
        sweep.send(signal.SIGTERM)
        assert sweep.finish(SIGNAL_BOUND_S) == 128 + signal.SIGTERM
    finally:
        sweep.kill_tree()
    rows = _rows(out)
    assert rows and {r["status"] for r in rows} <= {"interrupted", "success", "failed"}
    for row in rows:
        if row["status"] == "interrupted":
            data = json.loads((out / "runs" / row["job_id"] / "result.json").read_text())
            assert data["signal"] == "SIGTERM" and data["frames_processed"] > 0
