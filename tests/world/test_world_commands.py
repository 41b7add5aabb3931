"""`uasnav world ...`: builds and shows worlds; bad input is exit code 2 and one line naming the value."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from world_helpers import textured_image

from uasnav.cli import main
from uasnav.world.folder import load_world
from uasnav.world.mosaic_io import write_image_rgb

SMALL_GRID = [
    "--set", "grid.rows=3", "--set", "grid.cols=3",
    "--set", "grid.spacing_east_m=20", "--set", "grid.spacing_north_m=15",
    "--set", "margin_m=14",
    "--set", "tiles.raw_size_px=[64,36]", "--set", "tiles.raw_footprint_m=[32,18]",
    "--set", "tiles.match_size_px=[48,36]", "--set", "tiles.match_footprint_m=[24,18]",
]  # fmt: skip


def _mosaic_file(tmp_path: Path) -> Path:
    path = write_image_rgb(textured_image(240, 200), tmp_path / "area.jpg")
    (tmp_path / "area.json").write_text(
        json.dumps(
            {
                "gsd_m": 0.5,
                "origin_latitude_deg": 40.0,
                "origin_longitude_deg": -83.02,
                "origin_pixel": [120, 100],
            }
        )
    )
    return path


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("uasnav: error: ")
    assert "Traceback" not in err[0]
    return err[0]


def test_build_from_mosaic_then_show(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mosaic = _mosaic_file(tmp_path)
    out = tmp_path / "world"
    assert main(["world", "build", "--mosaic", str(mosaic), *SMALL_GRID, "--out", str(out)]) == 0
    assert "written to" in capsys.readouterr().out
    world = load_world(out)
    assert world.grid.size == 9 and world.manifest.source_kind == "mosaic"
    (out / "preview.png").unlink()
    assert main(["world", "show", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "grid         3 x 3 landmarks, 20 m east-west x 15 m north-south" in printed
    assert "at 0.5 m/px" in printed and "lat 40.00000" in printed and "lon -83.02000" in printed
    assert (out / "preview.png").is_file()
    # Rebuilding needs --force.
    assert main(["world", "build", "--mosaic", str(mosaic), *SMALL_GRID, "--out", str(out)]) == 2
    assert "--force" in _one_line_error(capsys)
    assert main(["world", "build", "--mosaic", str(mosaic), *SMALL_GRID, "--force", "--out", str(out)]) == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--preset", "nope"], "unknown world preset 'nope'"),
        (["--mosaic", "missing.tif"], "mosaic file 'missing.tif' does not exist"),
        (["--set", "grid.rowz=3"], "unknown key 'grid.rowz' (misspelt?)"),
        (["--set", "area_width_m=100"], "larger than the area 100 m x 300 m"),
        (["--set", "gsd_m=-0.1"], "gsd_m: Input should be greater than 0"),
        (["--conditions", "summer-noon-clear,spring-dusk-clear"], "unknown conditions ['spring-dusk-clear']"),
        (["--tiles", "http://127.0.0.1:9/{z}/{x}/{y}.png"], "--tiles needs --bbox S,W,N,E and --zoom Z"),
        (["--bbox", "1,2,3,4"], "--bbox and --zoom go with --tiles URL"),
        (
            ["--tiles", "http://127.0.0.1:9/{z}/{x}.png", "--bbox", "40,-83.1,40.01,-83.0", "--zoom", "17"],
            "lacks {y}",
        ),
        (
            [
                "--tiles",
                "http://127.0.0.1:9/{z}/{x}/{y}.png",
                "--bbox",
                "40.1,-83.1,40.0,-83.0",
                "--zoom",
                "17",
            ],
            "south < north",
        ),
    ],
)
def test_bad_build_input_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    assert main(["world", "build", *args, "--out", str(tmp_path / "w")]) == 2
    assert message in _one_line_error(capsys)
    assert not (tmp_path / "w").exists()


def test_missing_sidecar_via_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_image_rgb(textured_image(100, 80), tmp_path / "bare.png")
    assert main(["world", "build", "--mosaic", str(path), "--out", str(tmp_path / "w")]) == 2
    assert "bare.json' does not exist" in _one_line_error(capsys)


def test_show_a_folder_that_is_not_a_world(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["world", "show", str(tmp_path)]) == 2
    assert "has no world.json" in _one_line_error(capsys)


def test_presets_listed(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["world", "presets"]) == 0
    assert "residential-block: 10x10 grid, 31 conditions, source procedural" in capsys.readouterr().out


def test_help_on_each_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    for sub in (["world"], ["world", "build"], ["world", "show"]):
        with pytest.raises(SystemExit) as info:
            main([*sub, "--help"])
        assert info.value.code == 0
    assert "--tiles URL" in capsys.readouterr().out


def _coarse_image(tmp_path: Path) -> Path:
    """A 400 x 300 px PNG at 5 m/px (2 km x 1.5 km), like the shared NAIP mosaic's resolution."""
    rng = np.random.default_rng(4)
    path = write_image_rgb(rng.integers(0, 255, (300, 400, 3), dtype=np.uint8), tmp_path / "coarse.png")
    (tmp_path / "coarse.json").write_text(
        json.dumps({"gsd_m": 5.0, "origin_latitude_deg": 47.0, "origin_longitude_deg": -99.0})
    )
    return path


def test_coarse_imagery_error_says_what_fits(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """5 m/px imagery cannot give 0.15 m/px landmark tiles; the suggested settings do build."""
    image = _coarse_image(tmp_path)
    assert main(["world", "build", "--mosaic", str(image), "--out", str(tmp_path / "w")]) == 2
    message = _one_line_error(capsys)
    assert "imagery at 5 m/px is too coarse" in message and "magnified 33.3x" in message
    assert "or use imagery of at most 0.6 m/px" in message
    suggested = re.search(r"what fits: (.*?) \(", message)
    assert suggested is not None
    args = [a for a in suggested.group(1).split() if a != "--set"]
    assert any(a.startswith("tiles.match_footprint_m=") for a in args)
    overrides = [x for a in args for x in ("--set", a)]
    out = tmp_path / "fits"
    assert main(["world", "build", "--mosaic", str(image), *overrides, "--out", str(out)]) == 0
    world = load_world(out)
    tiles = world.manifest.tiles
    assert 5.0 / min(tiles.match_gsd_m) <= 4.0
    assert world.grid.size >= 4


def test_grid_larger_than_area_error_is_short(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A whole-spec check names the problem without echoing the whole spec back."""
    assert main(["world", "build", "--set", "grid.rows=40", "--out", str(tmp_path / "w")]) == 2
    message = _one_line_error(capsys)
    assert "grid 40 x 10 at 40 m x 30 m covers 400 m x 1200 m" in message
    assert "{" not in message and len(message) < 300
