"""``--out`` never mixes a new run with an earlier one (issue 11, #6): refuse, or swap in with --force."""

from __future__ import annotations

from pathlib import Path

import pytest

from uasnav.errors import ConfigError
from uasnav.missions.results_folder import results_folder


def _earlier(folder: Path) -> Path:
    folder.mkdir()
    for name in ("result.json", "camera.mp4", "ground_truth.csv", "navigation.json", "trajectory.png"):
        (folder / name).write_text(f"old {name}")
    return folder


def test_a_new_or_empty_folder_is_used_as_it_is(tmp_path: Path) -> None:
    with results_folder(tmp_path / "new") as out:
        assert out == tmp_path / "new"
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
    assert sorted(p.name for p in folder.iterdir()) == ["navigation.json", "result.json"]
    assert (folder / "result.json").read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["run"], "no staging folder left"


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
    with pytest.raises(ConfigError, match="holds other files"), results_folder(folder, force=True):
        pytest.fail("must not be entered")
    assert (folder / "thesis.tex").read_text() == "precious"
