"""`uasnav bench vision` argument handling (user errors are one line and exit 2)."""

from __future__ import annotations

import pytest

from uasnav.cli import main


def test_pair_needs_both_dates(capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    assert main(["bench", "vision", "--mosaic-a", str(tmp_path / "a.tif"), "--out", str(tmp_path)]) == 2
    assert "--mosaic-b" in capsys.readouterr().err


def test_unknown_backend_is_a_user_error(capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    args = ["bench", "vision", "--world", str(tmp_path), "--backends", "surf", "--out", str(tmp_path)]
    assert main(args) == 2
    assert "unknown backend 'surf'" in capsys.readouterr().err


def test_dates_must_match_the_mosaics(capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    args = ["bench", "vision", "--mosaic-a", "a.tif", "--mosaic-b", "b.tif", "--dates", "2020-01-01"]
    assert main([*args, "--out", str(tmp_path)]) == 2
    assert "--dates gives 1 dates for 2 mosaics" in capsys.readouterr().err


def test_bad_altitude_scale_and_tile_options_are_user_errors(
    capsys: pytest.CaptureFixture[str], tmp_path
) -> None:
    base = ["bench", "vision", "--world", str(tmp_path), "--out", str(tmp_path)]
    assert main([*base, "--altitude-scale", "1.7", "1.3"]) == 2
    assert "--altitude-scale 1.7 1.3" in capsys.readouterr().err
    assert main([*base, "--tile-px", "16", "12"]) == 2
    assert "--tile-px 16 12" in capsys.readouterr().err
    assert main([*base, "--tile-px", "256", "192", "--scene", "3d"]) == 2
    assert "--scene flat" in capsys.readouterr().err
    pair = ["bench", "vision", "--mosaic-a", "a.tif", "--mosaic-b", "b.tif", "--tile-px", "256", "192"]
    assert main([*pair, "--out", str(tmp_path)]) == 2
    assert "--tile-px" in capsys.readouterr().err
