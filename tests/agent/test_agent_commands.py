"""`uasnav train` / `uasnav eval`: files written, checkpoint usable, user errors are one line (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uasnav.agent.checkpoint import load_checkpoint
from uasnav.cli import main


def test_train_then_eval(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert (
        main(
            ["train", "--episodes", "2", "--seed", "3", "--actions", "8", "--goal", "r9c9", "--out", str(out)]
        )
        == 0
    )
    for name in ("training_curve.png", "policy.png", "result.json", "checkpoint/checkpoint.json"):
        assert (out / name).is_file(), name
    assert any((out / "tensorboard").iterdir())
    result = json.loads((out / "result.json").read_text())
    assert result["episodes"] == 2 and result["config"]["env"]["actions"] == 8
    assert result["final"]["episodes"] == 99  # every start to the fixed goal
    checkpoint = load_checkpoint(out / "checkpoint")
    assert checkpoint.config.env.goal == "r9c9" and checkpoint.config.seed == 3
    capsys.readouterr()
    assert (
        main(
            [
                "eval",
                str(out / "checkpoint"),
                "--all-starts",
                "--no-fly",
                "r5c5",
                "--out",
                str(tmp_path / "ev"),
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    summary = json.loads(printed[: printed.rindex("}") + 1])
    assert summary["episodes"] == 98  # 99 starts minus the no-fly cell
    evaluation = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert len(evaluation["per_start"]) == 98 and (tmp_path / "ev" / "policy.png").is_file()


def test_user_errors_exit_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", "--goal", "r12c0", "--episodes", "1", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "r12c0" in err[0]
    assert main(["eval", str(tmp_path / "missing")]) == 2
    assert "not a checkpoint folder" in capsys.readouterr().err
