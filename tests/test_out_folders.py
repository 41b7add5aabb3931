"""Every command that writes a folder (``--out``, ``--log-dir``) or a file (``--preview``) follows the
one results-folder rule (``uasnav/results_folder.py``): a folder holding a user's file is refused,
naming it, with or without ``--force``, and the file stays as it was; an unwritable place is one
line and exit 2; only a folder the tool marked as its own is replaced, and only its own files.

The base module is imported inside the tests that need it, so that the command cases also run
(and fail) on a uasnav without it. The commands are stopped cheaply: their other arguments name inputs that do not exist, which
they read only after the folder is decided, so a case takes milliseconds (the refusal) or fails
on the missing input (the old code, which decided nothing).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from data_safety_helpers import checksums
from uasnav.cli import EXIT_USER_ERROR, main
from uasnav.errors import ConfigError

Argv = Callable[[str, Path], list[str]]

#: each command, with inputs that are missing (read only after its output folder is decided)
COMMANDS: dict[str, Argv] = {
    "train": lambda out, tmp: ["train", "--world", str(tmp / "no-world"), "--out", out],
    "eval": lambda out, tmp: ["eval", str(tmp / "no-checkpoint"), "--out", out],
    "bench vision": lambda out, tmp: ["bench", "vision", "--world", str(tmp / "no-world"), "--out", out],
    "bench realism": lambda out, tmp: ["bench", "realism", "--world", str(tmp / "no-world"), "--out", out],
    "sim --log-dir": lambda out, tmp: ["sim", "--no-camera", "--world", str(tmp / "no-world"), "--log-dir", out],
    "world build": lambda out, tmp: ["world", "build", "--mosaic", str(tmp / "no.tif"), "--out", out],
    "locate": lambda out, tmp: ["locate", str(tmp / "no.jpg"), "--world", str(tmp / "no-world"), "--out", out],
    "bench photos": lambda out, tmp: [
        "bench", "photos", str(tmp / "no-photos"), "--world", str(tmp / "no-world"), "--out", out,
    ],
    "replay": lambda out, tmp: [
        "replay", "--video", str(tmp / "no.mp4"), "--telemetry", str(tmp / "no.tlog"),
        "--world", str(tmp / "no-world"), "--hfov-deg", "77.3", "--out", out,
    ],
}  # fmt: skip


def _one_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``uasnav argv`` in-process: exit 2 and one line on stderr, no traceback; that line."""
    capsys.readouterr()
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = int(exit_.code or 0)
    err = capsys.readouterr().err
    assert code == EXIT_USER_ERROR, f"exit {code} for {argv}: {err}"
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err and len(lines) == 1 and lines[0].startswith("uasnav"), err
    return lines[0]


def _users_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "mine"
    (folder / "sub").mkdir(parents=True)
    (folder / "notes.txt").write_text("my notes\n")
    (folder / "sub" / "data.bin").write_bytes(bytes(range(256)))
    return folder


@pytest.mark.parametrize("force", [False, True], ids=["plain", "force"])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_folder_holding_a_users_files_is_refused_naming_them(
    command: str, force: bool, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _users_folder(tmp_path)
    before = checksums(folder)
    argv = COMMANDS[command](str(folder), tmp_path) + (["--force"] if force else [])
    line = _one_line(argv, capsys)
    assert "notes.txt" in line and "sub/data.bin" in line, f"{command}: the refusal names the files: {line}"
    assert "pass --force" not in line, "no hint that leads to deleting them"
    assert checksums(folder) == before
    assert sorted(p.name for p in folder.iterdir()) == ["notes.txt", "sub"], "nothing written into it"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"], "no staging folder beside it"


@pytest.mark.parametrize("place", ["/proc/x", "/proc/x/y", "/sys/x"])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_unwritable_out_is_one_line(
    command: str, place: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = _one_line(COMMANDS[command](place, tmp_path), capsys)
    assert repr(place) in line and "system file system" in line, line


def test_an_out_that_is_a_file_or_under_a_file_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    afile = tmp_path / "a.txt"
    afile.write_text("mine\n")
    for command in ("train", "bench vision", "sim --log-dir", "world build"):
        assert "is a file" in _one_line(COMMANDS[command](str(afile / "x"), tmp_path), capsys)
        assert "not a folder" in _one_line(COMMANDS[command](str(afile), tmp_path), capsys)
    assert afile.read_text() == "mine\n"


# --- world show --preview PATH: a file, marked in its PNG -------------------------------------


def test_world_show_never_replaces_a_users_picture(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import cv2
    import numpy as np

    picture = tmp_path / "holiday.png"
    cv2.imwrite(str(picture), np.full((8, 8, 3), 200, np.uint8))
    before = picture.read_bytes()
    show = ["world", "show", str(tmp_path / "no-world"), "--preview", str(picture)]
    for force in ([], ["--force"]):
        line = _one_line([*show, *force], capsys)
        assert "holiday.png" in line and "did not write" in line, line
    assert picture.read_bytes() == before
    for place in ("/proc/x.png", "/sys/x.png"):
        assert "system file system" in _one_line(["world", "show", str(tmp_path), "--preview", place], capsys)


def test_world_show_replaces_its_own_preview_only_with_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import numpy as np
    from PIL import Image

    from uasnav.world.preview import is_uasnav_preview, write_preview

    preview = write_preview(np.zeros((6, 9, 3), np.uint8), tmp_path / "preview-a.png")
    assert is_uasnav_preview(preview)
    with Image.open(preview) as image:  # the mark is a valid chunk (CRC checked)
        image.verify()
    assert Image.open(preview).info.get("Software") == "uasnav world preview"
    show = ["world", "show", str(tmp_path / "no-world"), "--preview", str(preview)]
    assert "holds an earlier preview; pass --force" in _one_line(show, capsys)
    # With --force the preview check passes: the missing world is what stops it now.
    assert "no-world" in _one_line([*show, "--force"], capsys)


# --- the rule itself, on the base layer ---------------------------------------------------------


def test_force_replaces_a_kinds_own_output_and_keeps_a_users_file(tmp_path: Path) -> None:
    from uasnav.results_folder import BENCH_VISION, RUN_MARKER, TRAIN, read_run_marker, results_folder

    out = tmp_path / "bench"
    with results_folder(out, BENCH_VISION) as folder:
        (folder / "summary.md").write_text("first\n")
        (folder / "mine.txt").write_text("put there by the user while it ran\n")
    marker = read_run_marker(out)
    assert marker is not None and marker["kind"] == "bench-vision" and marker["files"] == ["summary.md"]
    with (
        pytest.raises(ConfigError, match=r"not its own \(mine.txt\)"),
        results_folder(out, BENCH_VISION, force=True),
    ):
        pytest.fail("must not be entered")
    (out / "mine.txt").unlink()
    with (
        pytest.raises(ConfigError, match=r"holds an earlier run \(summary.md\).*pass --force"),
        results_folder(out, BENCH_VISION),
    ):
        pytest.fail("must not be entered")
    with results_folder(out, BENCH_VISION, force=True) as folder:
        assert folder != out, "written beside it, swapped in at the end"
        (folder / "result.json").write_text("{}")
    assert sorted(p.name for p in out.iterdir()) == [RUN_MARKER, "result.json"], "the old output's files gone"
    (out / "notes.txt").write_text("mine\n")
    with (
        pytest.raises(ConfigError, match=r"not its own \(notes.txt\); --force never deletes them"),
        results_folder(out, BENCH_VISION, force=True),
    ):
        pytest.fail("must not be entered")
    # Another command's output is never taken, not even with --force.
    (out / "notes.txt").unlink()
    with (
        pytest.raises(
            ConfigError, match=r"holds a vision benchmark \(uasnav bench vision --out\), not a training run"
        ),
        results_folder(out, TRAIN, force=True),
    ):
        pytest.fail("must not be entered")
    assert sorted(p.name for p in out.iterdir()) == [RUN_MARKER, "result.json"]


def test_logs_written_in_place_record_only_their_own_names(tmp_path: Path) -> None:
    """``sim --log-dir`` writes where the user reads: a file the user adds meanwhile stays the user's."""
    from uasnav.results_folder import SIM_LOGS, read_run_marker, results_folder

    logs = tmp_path / "logs"
    with results_folder(logs, SIM_LOGS) as folder:
        assert folder == logs
        (folder / "flight.tlog").write_bytes(b"first")
        (folder / "example.out").write_text("the user's example output\n")
    marker = read_run_marker(logs)
    assert marker is not None and marker["files"] == ["flight.tlog"]
    with (
        pytest.raises(ConfigError, match=r"not its own \(example.out\)"),
        results_folder(logs, SIM_LOGS, force=True),
    ):
        pytest.fail("must not be entered")
    (logs / "example.out").unlink()
    with results_folder(logs, SIM_LOGS, force=True) as folder:
        assert folder == logs and not (logs / "flight.tlog").exists(), (
            "the earlier logs deleted by name first"
        )
        (folder / "flight.tlog").write_bytes(b"second")
    assert (logs / "flight.tlog").read_bytes() == b"second"


def test_an_unfinished_output_counts_only_its_kinds_names_as_its_own(tmp_path: Path) -> None:
    """A training run killed before it recorded its files (``kill -9``): --force replaces what a
    training run writes, never anything else."""
    from uasnav.results_folder import TRAIN, results_folder, write_run_marker

    out = tmp_path / "run"
    (out / "checkpoint").mkdir(parents=True)
    (out / "checkpoint" / "weights.pt").write_bytes(b"w")
    (out / "result.json").write_text("{}")
    write_run_marker(out, finished=False, kind="train")
    (out / "thesis.tex").write_text("mine")
    with (
        pytest.raises(ConfigError, match=r"not its own \(thesis.tex\)"),
        results_folder(out, TRAIN, force=True),
    ):
        pytest.fail("must not be entered")
    (out / "thesis.tex").unlink()
    with results_folder(out, TRAIN, force=True) as folder:
        (folder / "result.json").write_text('{"new": true}')
    assert not (out / "checkpoint").exists() and (out / "result.json").read_text() == '{"new": true}'


def test_train_refuses_its_earlier_run_without_force_and_replaces_it_with_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The whole path through a real command (two 2-episode trainings: a few seconds)."""
    from uasnav.results_folder import read_run_marker

    out = tmp_path / "run"
    train = ["train", "--episodes", "2", "--seed", "1", "--out", str(out)]
    assert main(train) == 0
    marker = read_run_marker(out)
    assert marker is not None and marker["kind"] == "train" and "checkpoint/weights.pt" in marker["files"]
    assert "holds an earlier run (result.json, checkpoint)" in _one_line(train, capsys)
    first = (out / "result.json").read_bytes()
    assert main([*train, "--force", "--seed", "2"]) == 0
    assert (out / "result.json").read_bytes() != first, "replaced"
    (out / "checkpoint" / "mine.txt").write_text("mine\n")
    assert "checkpoint/mine.txt" in _one_line([*train, "--force"], capsys)
    assert (out / "checkpoint" / "mine.txt").read_text() == "mine\n"
    assert "holds a training run" in _one_line(["eval", str(out / "checkpoint"), "--out", str(out)], capsys)


def test_recorded_data_outputs_are_their_own_kinds_not_a_mission_runs(tmp_path: Path) -> None:
    from uasnav.missions.results_folder import (
        LOCATE,
        REPLAY,
        check_output_folder,
        check_run_folder,
        output_folder,
        read_run_marker,
    )

    located = tmp_path / "located"
    with output_folder(located, LOCATE) as out:
        (out / "locate.csv").write_text("file,status\n")
        (out / "result.json").write_text("{}")
    marker = read_run_marker(located)
    assert marker is not None and marker.get("kind") == "locate"
    # A mission run's --force does not take a photo location for one of its runs, nor a replay's.
    with pytest.raises(ConfigError, match="photo location"):
        check_run_folder(located, force=True)
    with pytest.raises(ConfigError, match="photo location"):
        check_output_folder(located, REPLAY, force=True)
    before = checksums(located)
    assert check_output_folder(located, LOCATE, force=True) == located  # its own kind: replaceable
    assert checksums(located) == before  # the check writes nothing
