"""``uasnav locate`` and ``uasnav bench photos`` on photos the simulator's 3D camera took at known poses.

The photos are rendered over the small block's 3D scene (houses, trees and cars as geometry) by
the simulator's camera with its mount pitched to -90, -70 and -60 deg, written as files, and
located through the command line: the camera's ground position must come back within 1 m.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from mission_helpers import use_shared_world_cache
from PIL import Image

from uasnav.cli import main

pytest.importorskip("uasnav.sim.simulator")

SMALL_WORLD = {"area_width_m": 120.0, "area_height_m": 90.0, "grid": {"rows": 3, "cols": 3}}
CSV_HEADER = "file,fx_px,fy_px,cx_px,cy_px,roll_deg,pitch_deg,yaw_deg,height_m,east_m,north_m"
#: (pitch_deg, east_m, north_m, heading_deg): over different cells, looking along the longer axis or
#: across it, so that the tilted views stay on the map
POSES = [
    (-90.0, -40.0, 0.0, 90.0),
    (-70.0, -45.0, 5.0, 90.0),
    (-60.0, -50.0, -3.0, 90.0),
    (-70.0, 40.0, 0.0, -90.0),
    (-60.0, 0.0, -30.0, 0.0),
]


@pytest.fixture(scope="module")
def small_world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    monkeypatch = pytest.MonkeyPatch()
    use_shared_world_cache(tmp_path_factory, monkeypatch)
    from uasnav.world.cache import resolve_world

    try:
        yield resolve_world("residential-block", SMALL_WORLD)
    finally:
        monkeypatch.undo()


def _render(
    world_dir: Path, pitch_deg: float, east_m: float, north_m: float, heading_deg: float, *, hfov_deg=None
):
    from uasnav.sim.camera import CameraConfig
    from uasnav.sim.world_scene import SceneRenderer, nadir_state
    from uasnav.world import load_world

    camera = (
        CameraConfig(pitch_deg=pitch_deg)
        if hfov_deg is None
        else CameraConfig(pitch_deg=pitch_deg, hfov_deg=hfov_deg)
    )
    with SceneRenderer(
        load_world(world_dir), None, scene="3d", renderer="auto", camera=camera, effects=False
    ) as views:
        state = nadir_state(east_m, north_m, altitude_m=60.0, heading_ned_rad=math.radians(heading_deg))
        return views.render(state).image_bgr, camera.intrinsics


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def oblique_photos(small_world: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("photos")
    lines = [CSV_HEADER]
    for i, (pitch, east, north, heading) in enumerate(POSES):
        image, intrinsics = _render(small_world, pitch, east, north, heading)
        name = f"oblique_{i}_{int(-pitch)}.png"
        cv2.imwrite(str(folder / name), image)
        f = intrinsics.focal_px
        lines.append(
            f"{name},{f},{f},{intrinsics.cx_px},{intrinsics.cy_px},0,{pitch},{heading},60,{east},{north}"
        )
    cameras = folder.parent / f"{folder.name}-cameras.csv"
    cameras.write_text("\n".join(lines) + "\n")
    return folder, cameras


def test_locate_places_the_camera_of_oblique_3d_photos_within_a_metre(
    small_world: Path, oblique_photos: tuple[Path, Path], tmp_path: Path
) -> None:
    folder, cameras = oblique_photos
    out = tmp_path / "located"
    photos = sorted(str(p) for p in folder.iterdir())
    assert (
        main(["locate", *photos, "--world", str(small_world), "--camera", str(cameras), "--out", str(out)])
        == 0
    )
    rows = {row["file"]: row for row in _rows(out / "locate.csv")}
    assert list(_rows(out / "locate.csv")[0]) == [
        "file",
        "status",
        "landmark",
        "east_m",
        "north_m",
        "lat",
        "lon",
        "confidence",
        "error_m",
    ]
    for i, (pitch, east, north, _) in enumerate(POSES):
        row = rows[f"oblique_{i}_{int(-pitch)}.png"]
        assert row["status"] == "located", (pitch, row)
        # The camera's own position, not the centre of the view 25-50 m ahead of it.
        assert math.hypot(float(row["east_m"]) - east, float(row["north_m"]) - north) <= 1.0, (pitch, row)
        assert float(row["error_m"]) <= 1.0
        assert (out / "overlays" / f"oblique_{i}_{int(-pitch)}.png").stat().st_size > 2000
    result = json.loads((out / "result.json").read_text())
    assert result["schema_version"] == 1 and result["kind"] == "locate"
    assert result["summary"]["located"] == len(POSES) and result["summary"]["right"] == len(POSES)
    # lat/lon is the ENU position through the world's georeference.
    from uasnav.world import load_world

    georef = load_world(small_world).georef
    first = rows["oblique_0_90.png"]
    east, north, _ = georef.enu_from_geodetic(float(first["lat"]), float(first["lon"]))
    assert math.hypot(east - float(first["east_m"]), north - float(first["north_m"])) < 0.01


def test_locate_near_a_landmark_and_bench_photos(
    small_world: Path, oblique_photos: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, cameras = oblique_photos
    out = tmp_path / "bench"
    assert (
        main(
            [
                "bench",
                "photos",
                str(folder),
                "--world",
                str(small_world),
                "--camera",
                str(cameras),
                "--near",
                "r1c1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert f"located right (<= 5 m): {len(POSES)}" in printed and "refused:                 0" in printed
    assert (out / "summary.md").is_file() and (out / "locate.csv").is_file()


def _dji_jpeg(
    path: Path,
    image_bgr: np.ndarray,
    *,
    focal_35: int,
    pitch: float,
    yaw: float,
    height: float,
    lat: float,
    lon: float,
) -> None:
    """A JPEG as a DJI drone writes it: EXIF 35 mm focal length and DJI XMP attitude, height and GPS."""
    xmp = (
        '<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
        '<rdf:Description rdf:about="DJI Meta Data" xmlns:drone-dji="http://www.dji.com/drone-dji/1.0/" '
        f'drone-dji:GpsLatitude="{lat:+.9f}" drone-dji:GpsLongitude="{lon:+.9f}" '
        f'drone-dji:RelativeAltitude="{height:+.2f}" drone-dji:GimbalRollDegree="+0.00" '
        f'drone-dji:GimbalPitchDegree="{pitch:+.2f}" drone-dji:GimbalYawDegree="{yaw:+.2f}" '
        'drone-dji:FlightYawDegree="+0.00"/></rdf:RDF></x:xmpmeta>'
    ).encode()
    exif = Image.Exif()
    exif[271], exif[272] = "DJI", "FC3582"
    exif.get_ifd(0x8769)[41989] = focal_35
    Image.fromarray(image_bgr[:, :, ::-1]).save(path, quality=95, exif=exif, xmp=xmp)


def test_locate_reads_the_camera_of_a_dji_jpeg_from_its_metadata(small_world: Path, tmp_path: Path) -> None:
    from uasnav.world import load_world

    # A 27 mm equivalent on a 640 px frame: f = 27 / 36 * 640 = 480 px (hfov 2 atan(320 / 480)).
    hfov = math.degrees(2.0 * math.atan(320.0 / 480.0))
    east, north, pitch, yaw = 38.0, -2.0, -75.0, -90.0
    image, _ = _render(small_world, pitch, east, north, yaw, hfov_deg=hfov)
    lat, lon, _ = load_world(small_world).georef.geodetic_from_enu_point(east, north, 0.0)
    folder = tmp_path / "dji"
    folder.mkdir()
    _dji_jpeg(
        folder / "DJI_0042.JPG", image, focal_35=27, pitch=pitch, yaw=yaw, height=60.0, lat=lat, lon=lon
    )
    out = tmp_path / "out"
    assert main(["locate", str(folder), "--world", str(small_world), "--out", str(out)]) == 0
    row = _rows(out / "locate.csv")[0]
    assert row["status"] == "located", row
    assert float(row["error_m"]) <= 1.0  # against the photo's own GPS
    photo = json.loads((out / "result.json").read_text())["photos"][0]
    assert (
        photo["camera_source"] == "metadata (exif 35 mm equivalent)"
        and photo["truth_source"] == "photo GPS (xmp)"
    )


def _error_line(capsys: pytest.CaptureFixture[str]) -> str:
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    return lines[0]


def test_bad_inputs_give_one_line_and_exit_2_and_write_nothing(
    small_world: Path, oblique_photos: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, cameras = oblique_photos
    photo = sorted(folder.iterdir())[0]
    out = tmp_path / "out"
    # A photo without metadata and no CSV row.
    assert main(["locate", str(photo), "--world", str(small_world), "--out", str(out)]) == 2
    line = _error_line(capsys)
    assert photo.name in line and "--camera" in line and "focal length" in line
    # An unreadable photo.
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(b"\xff\xd8\xff\xe0 this is not a photo")
    assert (
        main(
            ["locate", str(broken), "--world", str(small_world), "--camera", str(cameras), "--out", str(out)]
        )
        == 2
    )
    assert "broken.jpg" in _error_line(capsys)
    # A CSV with a bad value.
    bad = tmp_path / "bad.csv"
    bad.write_text(CSV_HEADER + f"\n{photo.name},400,400,319.5,239.5,0,-90,north,60,,\n")
    assert (
        main(["locate", str(photo), "--world", str(small_world), "--camera", str(bad), "--out", str(out)])
        == 2
    )
    assert "column yaw_deg = 'north' is not a number" in _error_line(capsys)
    assert not out.exists(), "nothing is written before the inputs are checked"
    # A folder of the user's own files is never written into, an earlier run only with --force.
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    assert (
        main(
            ["locate", str(photo), "--world", str(small_world), "--camera", str(cameras), "--out", str(mine)]
        )
        == 2
    )
    assert "holds files that are not a uasnav run's (notes.txt)" in _error_line(capsys)
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    earlier = tmp_path / "earlier"
    assert (
        main(
            [
                "locate",
                str(photo),
                "--world",
                str(small_world),
                "--camera",
                str(cameras),
                "--out",
                str(earlier),
                "--no-overlays",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert (
        main(
            [
                "locate",
                str(photo),
                "--world",
                str(small_world),
                "--camera",
                str(cameras),
                "--out",
                str(earlier),
            ]
        )
        == 2
    )
    assert "--force" in _error_line(capsys)


def test_sigterm_ends_locate_with_the_photos_so_far_written(
    small_world: Path, oblique_photos: tuple[Path, Path], tmp_path: Path
) -> None:
    import os
    import shutil
    import signal
    import subprocess
    import sys
    import time

    folder, cameras = oblique_photos
    source = sorted(folder.iterdir())[0]
    row = next(line for line in cameras.read_text().splitlines() if line.startswith(source.name))
    many = tmp_path / "many"
    many.mkdir()
    lines = [CSV_HEADER]
    for i in range(40):
        shutil.copyfile(source, many / f"copy_{i:02d}.png")
        lines.append(row.replace(source.name, f"copy_{i:02d}.png", 1))
    (tmp_path / "many.csv").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "uasnav.cli", "locate", str(many), "--world", str(small_world)]
    argv += ["--camera", str(tmp_path / "many.csv"), "--out", str(out), "--no-overlays"]
    process = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=dict(os.environ)
    )
    try:
        assert process.stdout is not None
        deadline = time.monotonic() + 240.0
        while time.monotonic() < deadline:  # the first photo located: the loop is running
            line = process.stdout.readline()
            if not line or line.startswith("copy_00.png"):
                break
        process.send_signal(signal.SIGTERM)
        process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=30)
    assert process.returncode == 128 + signal.SIGTERM
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "interrupted" and result["signal"] == "SIGTERM"
    written = _rows(out / "locate.csv")
    assert 1 <= len(written) < 40 and len(result["photos"]) == len(written)


@pytest.mark.parametrize("command", ["locate", "bench photos"])
def test_a_sigterm_the_moment_the_folder_is_locked_still_writes_an_interrupted_result(
    small_world: Path, oblique_photos: tuple[Path, Path], tmp_path: Path, command: str
) -> None:
    """Before the loop's own handling (the recogniser's build), a signal left an empty folder."""
    from process_helpers import sigterm_once_locked

    folder, cameras = oblique_photos
    out = tmp_path / "out"
    head = ["locate", str(folder)] if command == "locate" else ["bench", "photos", str(folder)]
    sigterm_once_locked(
        [*head, "--world", str(small_world), "--camera", str(cameras), "--out", str(out)], out
    )
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "interrupted" and result["signal"] == "SIGTERM", result
    assert len(result["photos"]) == len(_rows(out / "locate.csv")) < len(POSES)
    if command == "bench photos":
        assert (out / "summary.md").is_file()
