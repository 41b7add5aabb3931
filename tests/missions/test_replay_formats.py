"""``uasnav replay`` of a drone-style recording: a video with DJI SRT subtitles, and with a PX4 ULog.

The video is rendered by the simulator's camera over the small block along a straight pass (gimbal
pitched to -80 deg, looking east); the telemetry is written in each format from the true poses.
"""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import cv2
import pytest
from mission_helpers import use_shared_world_cache

from uasnav.cli import main
from uasnav.frames import quat_wxyz_from_euler_rpy

pytest.importorskip("uasnav.sim.simulator")

SMALL_WORLD = {"area_width_m": 120.0, "area_height_m": 90.0, "grid": {"rows": 3, "cols": 3}}
HFOV_DEG = 77.3196
PITCH_DEG = -80.0
FPS = 2.0
#: the pass: east along the middle row, 3 m/s
POSES = [(-45.0 + 1.5 * i, 2.0) for i in range(24)]


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    monkeypatch = pytest.MonkeyPatch()
    use_shared_world_cache(tmp_path_factory, monkeypatch)
    from uasnav.sim.camera import CameraConfig
    from uasnav.sim.world_scene import SceneRenderer, nadir_state
    from uasnav.world import load_world
    from uasnav.world.cache import resolve_world

    world_dir = resolve_world("residential-block", SMALL_WORLD)
    folder = tmp_path_factory.mktemp("recording")
    camera = CameraConfig(mount="gimbal", pitch_deg=PITCH_DEG)
    writer = cv2.VideoWriter(str(folder / "DJI_0001.MP4"), cv2.VideoWriter.fourcc(*"mp4v"), FPS, (640, 480))
    with SceneRenderer(
        load_world(world_dir), None, scene="flat", renderer="warp", camera=camera, effects=False
    ) as views:
        for east, north in POSES:
            writer.write(
                views.render(nadir_state(east, north, altitude_m=60.0, heading_ned_rad=math.pi / 2)).image_bgr
            )
    writer.release()
    monkeypatch.undo()
    return world_dir, folder


def _geodetic(world_dir: Path) -> list[tuple[float, float]]:
    from uasnav.world import load_world

    georef = load_world(world_dir).georef
    return [georef.geodetic_from_enu_point(e, n, 0.0)[:2] for e, n in POSES]


def _stamp(seconds: float) -> str:
    ms = round(seconds * 1000)
    return f"{ms // 3600000:02d}:{ms // 60000 % 60:02d}:{ms // 1000 % 60:02d},{ms % 1000:03d}"


def test_replay_with_dji_srt_telemetry(recording: tuple[Path, Path], tmp_path: Path) -> None:
    world_dir, folder = recording
    entries = []
    for i, (lat, lon) in enumerate(_geodetic(world_dir)):
        start, end = i / FPS, (i + 1) / FPS
        entries.append(
            f"{i + 1}\n{_stamp(start)} --> {_stamp(end)}\n"
            f"F/2.8, SS 500, ISO 100, EV 0, GPS ({lon:.8f}, {lat:.8f}, 18), D 10.0m, H 60.00m, H.S 3.00m/s, "
            f"V.S 0.00m/s, F.PRY (0.0°, 0.0°, 90.0°), G.PRY ({PITCH_DEG:.1f}°, 0.0°, 90.0°)\n"
        )
    srt = folder / "DJI_0001.SRT"
    srt.write_text("\n".join(entries), encoding="utf-8")
    out = tmp_path / "replay"
    argv = [
        "replay",
        "--video",
        str(folder / "DJI_0001.MP4"),
        "--telemetry",
        str(srt),
        "--world",
        str(world_dir),
    ]
    assert main([*argv, "--hfov-deg", str(HFOV_DEG), "--out", str(out)]) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["telemetry_format"] == "srt" and result["camera"]["mount"] == "log"  # G.PRY: the gimbal's
    summary = result["summary"]
    assert summary["frames_processed"] == len(POSES)
    assert summary["recognition_rate"] >= 0.9
    assert summary["fused_error_m"]["p50"] < 1.0 and summary["frame_error_m"]["p90"] < 1.5


def _ulog(path: Path, world_dir: Path, start_s: float) -> None:
    def message(kind: str, body: bytes) -> bytes:
        return struct.pack("<HB", len(body), ord(kind)) + body

    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 0))
    out += message("B", bytes(40))
    topics = {
        "vehicle_attitude": "uint64_t timestamp;float[4] q;",
        "vehicle_global_position": "uint64_t timestamp;double lat;double lon;float alt;",
        "vehicle_local_position": "uint64_t timestamp;float z;float vx;float vy;float dist_bottom;bool dist_bottom_valid;",
    }
    for name, fields in topics.items():
        out += message("F", f"{name}:{fields}".encode())
    for msg_id, name in enumerate(topics):
        out += message("A", struct.pack("<BH", 0, msg_id) + name.encode())
    q = quat_wxyz_from_euler_rpy(0.0, 0.0, math.pi / 2)  # level, heading east
    for i, (lat, lon) in enumerate(_geodetic(world_dir)):
        t_us = int((start_s + i / FPS) * 1e6)
        out += message("D", struct.pack("<HQ4f", 0, t_us, *q))
        out += message("D", struct.pack("<HQddf", 1, t_us, lat, lon, 300.0))
        out += message("D", struct.pack("<HQ4fB", 2, t_us, -60.0, 0.0, 1.5 * FPS, 60.0, 1))
    path.write_bytes(bytes(out))


def test_replay_with_a_px4_ulog(recording: tuple[Path, Path], tmp_path: Path) -> None:
    world_dir, folder = recording
    log = tmp_path / "flight.ulg"
    _ulog(log, world_dir, start_s=100.0)
    out = tmp_path / "replay"
    argv = [
        "replay",
        "--video",
        str(folder / "DJI_0001.MP4"),
        "--telemetry",
        str(log),
        "--world",
        str(world_dir),
    ]
    argv += ["--hfov-deg", str(HFOV_DEG), "--camera-pitch-deg", str(PITCH_DEG), "--mount", "gimbal"]
    # Without the video's start on the log's clock the replay cannot align them: one line, exit 2.
    assert main([*argv, "--out", str(out)]) == 2
    assert not out.exists()
    assert main([*argv, "--video-start-s", "100", "--out", str(out)]) == 0
    result = json.loads((out / "result.json").read_text())
    summary = result["summary"]
    assert result["telemetry_format"] == "ulog" and summary["velocity_source"] == "telemetry"
    assert summary["recognition_rate"] >= 0.9
    assert summary["fused_error_m"]["p50"] < 1.0
