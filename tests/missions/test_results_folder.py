"""``--out`` never mixes a new run with an earlier one (issue 11, #6), and ``--force`` replaces only a
folder uasnav wrote (issue 18, #1): refuse, or swap in; every user file intact."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from process_helpers import sigterm_once_locked

from uasnav.errors import ConfigError
from uasnav.missions.results_folder import RUN_MARKER, results_folder, write_run_marker


def _earlier(folder: Path) -> Path:
    """A finished run's folder as a run leaves it: its files, and its marker recording them."""
    folder.mkdir()
    for name in ("result.json", "camera.mp4", "ground_truth.csv", "navigation.json", "trajectory.png"):
        (folder / name).write_text(f"old {name}")
    (folder / "sim").mkdir()
    (folder / "sim" / "flight.tlog").write_text("old tlog")
    write_run_marker(folder, finished=True)
    return folder


def checksums(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (relative path -> sha256)."""
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_a_new_or_empty_folder_is_used_as_it_is_and_marked(tmp_path: Path) -> None:
    with results_folder(tmp_path / "new") as out:
        assert out == tmp_path / "new"
        (out / "result.json").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == [RUN_MARKER, "result.json"]
    (tmp_path / "empty").mkdir()
    with results_folder(tmp_path / "empty") as out:
        assert out == tmp_path / "empty"


def test_an_earlier_run_is_refused_without_force(tmp_path: Path) -> None:
    folder = _earlier(tmp_path / "run")
    with pytest.raises(ConfigError, match="holds an earlier run"), results_folder(folder):
        pytest.fail("must not be entered")
    assert (folder / "camera.mp4").read_text() == "old camera.mp4"


def test_force_swaps_the_new_run_in_once_it_is_written(tmp_path: Path) -> None:
    folder = _earlier(tmp_path / "run")
    with results_folder(folder, force=True) as out:
        assert out != folder and out.parent == folder.parent
        assert (folder / "camera.mp4").exists(), "the earlier run stays until the new one is written"
        (out / "result.json").write_text("new")
        (out / "navigation.json").write_text("new")
    assert sorted(p.name for p in folder.iterdir()) == [RUN_MARKER, "navigation.json", "result.json"]
    assert (folder / "result.json").read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["run"], "no staging folder left"
    with results_folder(folder, force=True) as out:  # the new run is the tool's own in turn
        (out / "result.json").write_text("newer")
    assert (folder / "result.json").read_text() == "newer"


def test_a_forced_run_that_wrote_nothing_leaves_the_earlier_one(tmp_path: Path) -> None:
    folder = _earlier(tmp_path / "run")
    with pytest.raises(RuntimeError), results_folder(folder, force=True):
        raise RuntimeError("failed before writing anything")
    assert (folder / "camera.mp4").read_text() == "old camera.mp4"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_a_folder_of_other_files_is_refused_even_with_force(tmp_path: Path) -> None:
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "thesis.tex").write_text("precious")
    with (
        pytest.raises(ConfigError, match=r"not a uasnav run's \(thesis.tex\)"),
        results_folder(folder, force=True),
    ):
        pytest.fail("must not be entered")
    assert (folder / "thesis.tex").read_text() == "precious"


def test_a_refused_folder_is_refused_before_its_lock_is_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The lock (``running.json``) goes only into a folder a run may take: a ``kill -9`` between
    writing it and refusing would otherwise leave it among a user's files."""
    import contextlib

    from uasnav.missions import results_folder as module

    taken: list[Path] = []

    @contextlib.contextmanager
    def recording_lock(folder: Path):  # type: ignore[no-untyped-def]
        taken.append(folder)
        yield None

    monkeypatch.setattr(module, "run_lock", recording_lock)
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "thesis.tex").write_text("precious")
    with pytest.raises(ConfigError, match="not a uasnav run's"), results_folder(folder, force=True):
        pytest.fail("must not be entered")
    assert taken == [] and sorted(p.name for p in folder.iterdir()) == ["thesis.tex"]


def test_a_users_project_with_a_mission_file_is_never_taken_for_a_run(tmp_path: Path) -> None:
    """Issue 18 #1: ``mission.yaml``, ``precious.txt`` and ``src/main.py`` survive ``--force``."""
    project = tmp_path / "P"
    (project / "src").mkdir(parents=True)
    (project / "mission.yaml").write_text("name: mine\n")
    (project / "precious.txt").write_text("x\n")
    (project / "src" / "main.py").write_text("y\n")
    before = checksums(project)
    for force in (False, True):
        with pytest.raises(ConfigError) as refused, results_folder(project, force=force):
            pytest.fail("must not be entered")
        line = str(refused.value)
        assert "not a uasnav run's" in line and "--force" not in line, "no hint that leads to deleting them"
        for name in ("mission.yaml", "precious.txt", "src/main.py"):
            assert name in line, f"the refusal names {name}"
    assert checksums(project) == before


def test_force_refuses_a_run_folder_holding_a_users_file_and_names_it(tmp_path: Path) -> None:
    folder = _earlier(tmp_path / "run")
    (folder / "notes.md").write_text("my notes on this run")
    (folder / "sim" / "analysis.ipynb").write_text("{}")
    before = checksums(folder)
    with pytest.raises(ConfigError) as refused, results_folder(folder, force=True):
        pytest.fail("must not be entered")
    assert "notes.md" in str(refused.value) and "sim/analysis.ipynb" in str(refused.value)
    assert checksums(folder) == before


def test_an_unfinished_run_is_replaced_only_if_it_holds_run_files(tmp_path: Path) -> None:
    """A run killed before it recorded its files: the names a run writes are its own, nothing else."""
    folder = tmp_path / "killed"
    folder.mkdir()
    write_run_marker(folder, finished=False)
    (folder / "mission.yaml").write_text("spec")
    (folder / "sim").mkdir()
    (folder / "sim" / "ground_truth.csv").write_text("t,e,n,u\n")
    with results_folder(folder, force=True) as out:
        (out / "result.json").write_text("new")
    assert sorted(p.name for p in folder.iterdir()) == [RUN_MARKER, "result.json"]
    killed = tmp_path / "killed-with-mine"
    killed.mkdir()
    write_run_marker(killed, finished=False)
    (killed / "result.json").write_text("old")
    (killed / "mine.txt").write_text("mine")
    with pytest.raises(ConfigError, match=r"mine\.txt"), results_folder(killed, force=True):
        pytest.fail("must not be entered")
    assert (killed / "mine.txt").read_text() == "mine"


# --- the whole command: two runs into one folder, a full disk (issue 18 #3, #9) ----------------------


@pytest.fixture
def _world_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    from mission_helpers import use_shared_world_cache

    use_shared_world_cache(tmp_path_factory, monkeypatch)


def _mission_args(out: Path) -> list[str]:
    from mission_helpers import SMALL_MISSION

    args = ["mission", "run", "residential-block", "--mode", "lockstep", "--no-progress", "--out", str(out)]
    for item in SMALL_MISSION:
        args += ["--set", item]
    return args


@pytest.mark.usefixtures("_world_cache")
def test_a_second_run_into_the_same_out_is_refused_while_the_first_runs(tmp_path: Path) -> None:
    """Issue 18 #3: started 0.3 s apart, both were accepted and wrote into one folder."""
    import json
    import signal
    import time

    from process_helpers import UasnavProcess

    out = tmp_path / "run"
    first = UasnavProcess(_mission_args(out))
    time.sleep(0.3)
    second = UasnavProcess(_mission_args(out))
    try:
        deadline = time.monotonic() + 120.0
        while first.process.poll() is None and second.process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        refused, running = (second, first) if second.process.poll() is not None else (first, second)
        assert refused.finish(30.0) == 2, "\n".join(refused.lines)
        errors = [line for line in refused.lines if line.strip() and not line.startswith("pybullet")]
        assert len(errors) == 1 and "is being written by another run (process" in errors[0], errors
        assert str(running.pid) in errors[0], "the refusal names the run that holds the folder"
        running.send(signal.SIGTERM)  # enough: the refusal is what this test is about
        assert running.finish(90.0) == 128 + signal.SIGTERM
    finally:
        first.kill_tree()
        second.kill_tree()
    data = json.loads((out / "result.json").read_text())
    assert data["status"] == "interrupted", "one run's result, written once"
    assert not (out / "running.json").exists(), "the lock is released"


@pytest.mark.usefixtures("_world_cache")
def test_a_sigterm_the_moment_the_folder_is_locked_still_writes_an_interrupted_result(tmp_path: Path) -> None:
    """The lock is taken before the mission's heavy imports: a SIGTERM then (found by CI on a
    loaded machine, when the test above stopped the run the moment its rival was refused) killed
    the run by the default action (exit -15), with no result.json and its lock left behind."""
    import json

    out = tmp_path / "run"
    sigterm_once_locked(_mission_args(out), out)
    data = json.loads((out / "result.json").read_text())
    assert data["status"] == "interrupted" and data["signal"] == "SIGTERM", data


#: A vehicle and a camera nobody serves: the flight never gets past connecting.
_FLY_NOWHERE = ["fly", "--mission", "residential-block", "--connect", "udpin://127.0.0.1:9", "--camera", "0"]


@pytest.mark.usefixtures("_world_cache")
def test_a_sigterm_the_moment_a_dry_run_is_locked_still_writes_its_fly_json(tmp_path: Path) -> None:
    """The dry run's plan, policy and world set-up come before its own signal handling: a SIGTERM
    there unwound with the lock released but wrote no fly.json."""
    import json

    out = tmp_path / "dry"
    sigterm_once_locked([*_FLY_NOWHERE, "--dry-run", "--no-progress", "--out", str(out)], out)
    report = json.loads((out / "fly.json").read_text())
    assert report["dry_run"] and report["interrupted_by"] == "SIGTERM" and not report["ok"], report


@pytest.mark.usefixtures("_world_cache")
def test_a_sigterm_the_moment_a_flight_is_locked_still_writes_an_interrupted_result(tmp_path: Path) -> None:
    import json

    out = tmp_path / "flight"
    sigterm_once_locked([*_FLY_NOWHERE, "--no-progress", "--out", str(out)], out)
    data = json.loads((out / "result.json").read_text())
    assert data["status"] == "interrupted" and data["signal"] == "SIGTERM" and data["mode"] == "real", data


def _mount_works() -> bool:
    import subprocess

    try:
        probe = subprocess.run(
            ["unshare", "-m", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt && umount /mnt"],
            capture_output=True,
            timeout=20,
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return probe.returncode == 0


@pytest.mark.usefixtures("_world_cache")
def test_a_full_disk_is_an_error_naming_the_products_not_written(tmp_path: Path) -> None:
    """Issue 18 #9: ``--out`` on a full file system: ``success`` and exit 0 without ``trajectory.png``.

    The run's ``--out`` is a real tmpfs, mounted in a mount namespace of the run's own (so nothing
    is left mounted whatever happens), sized from the same run flown first onto the ordinary disk:
    room for everything written before the plot and half of the plot. What the run left is read
    back before the tmpfs goes.
    """
    import json
    import shlex
    import subprocess
    import sys

    from uasnav.cli import main

    if not _mount_works():
        pytest.skip("needs root and mount namespaces (unshare -m) for a small tmpfs")
    reference = tmp_path / "reference"
    assert main(_mission_args(reference)) == 0

    def pages(size_bytes: int) -> int:  # what a file takes on a tmpfs
        return -(-size_bytes // 4096) * 4096

    plot_bytes = (reference / "trajectory.png").stat().st_size
    after_plot = {"trajectory.png", "result.json", RUN_MARKER}
    before_plot = sum(
        pages(p.stat().st_size) for p in reference.rglob("*") if p.is_file() and p.name not in after_plot
    )
    size_kib = (before_plot + pages(plot_bytes) // 2) // 1024
    disk = tmp_path / "disk"
    disk.mkdir()
    command = " ".join(
        shlex.quote(a) for a in [sys.executable, "-m", "uasnav.cli", *_mission_args(disk / "run")]
    )
    script = (
        f"mount -t tmpfs -o size={size_kib}k tmpfs {shlex.quote(str(disk))} || exit 99\n"
        f"{command} 2>{shlex.quote(str(tmp_path / 'stderr.txt'))}\n"
        'echo "exit=$?"\n'
        f"cat {shlex.quote(str(disk / 'run' / 'result.json'))}\n"
    )
    done = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stdout + done.stderr
    stdout = done.stdout
    exit_line = next(line for line in stdout.splitlines() if line.startswith("exit="))
    assert exit_line == "exit=1", stdout + (tmp_path / "stderr.txt").read_text()
    data = json.loads(stdout[stdout.index("{") : stdout.rindex("}") + 1])
    assert data["status"] == "error" and data["success"] is False
    assert "results not written: trajectory.png (No space left on device)" in data["reason"]
    assert "trajectory" not in data["files"]
    assert "ERROR: results not written" in stdout
    assert not any(disk.iterdir()), "the tmpfs went with its namespace"
