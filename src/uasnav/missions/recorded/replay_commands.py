"""``uasnav replay``: parse, find the project's own sidecars, check every input, call the library.

For one of the project's results folders nothing but the three files is needed: ``camera.srt``
beside the video gives each frame's time on the vehicle's clock and the camera (field of view,
mount pitch); a GPS-denied ``telemetry.tlog`` has no position, so ``ground_truth.csv`` beside it is
the truth; ``navigation.json`` gives the flight's own recognition rate to compare with.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from uasnav.errors import ConfigError
from uasnav.signals import signal_exit_code, stop_on_signals


def add_replay_parser(subparsers: argparse._SubParsersAction[Any]) -> None:
    replay = subparsers.add_parser(
        "replay",
        help="a recorded flight's video through the navigator's recognition and fusion, against the log's position",
        description="Replay a video with its telemetry (MAVLink .tlog, PX4 .ulg, DJI .SRT or CSV) frame by frame: "
        "rectified recognition and the navigator's evidence fusion; the log's position is the truth. Writes "
        "replay.csv, replay.png and result.json.",
    )
    replay.add_argument(
        "--video", type=Path, required=True, help="the flight's video (e.g. camera.mp4, DJI_0001.MP4)"
    )
    replay.add_argument("--telemetry", type=Path, required=True, help="tlog, ulg, SRT or CSV")
    replay.add_argument("--world", required=True, help="world folder or preset name")
    replay.add_argument(
        "--truth", type=Path, default=None, help="the truth, when the telemetry has no position"
    )
    replay.add_argument(
        "--video-start-s",
        type=float,
        default=None,
        help="the video's first frame on the telemetry's clock (s); not needed with a uasnav camera.srt or a DJI SRT",
    )
    replay.add_argument("--hfov-deg", type=float, default=None, help="the camera's horizontal field of view")
    replay.add_argument(
        "--camera-pitch-deg", type=float, default=None, help="the camera's mount pitch (-90 = down)"
    )
    replay.add_argument(
        "--mount",
        choices=("auto", "body", "gimbal", "log"),
        default="auto",
        help="body: fixed on the airframe; gimbal: levelled at the body's heading; log: the logged gimbal angles "
        "(auto: log when the telemetry has gimbal angles, else body)",
    )
    replay.add_argument("--every", type=int, default=1, help="process every N-th video frame")
    replay.add_argument("--min-height-m", type=float, default=10.0, help="skip frames below this height")
    replay.add_argument(
        "--height-m", type=float, default=None, help="height above the ground, if the log's is wrong"
    )
    replay.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    replay.add_argument("--preset", default="dense", help="vision preset or cascade")
    replay.add_argument("--no-fusion", action="store_true", help="each frame alone (no evidence fusion)")
    replay.add_argument("--out", type=Path, required=True, help="results folder")
    replay.add_argument(
        "--force", action="store_true", help="replace an earlier run in --out once this one is written"
    )
    replay.set_defaults(handler=_replay)


def _camera_srt(video: Path) -> Path | None:
    candidate = video.with_suffix(".srt")
    return candidate if candidate.is_file() else None


def _srt_camera(path: Path) -> dict[str, float]:
    from uasnav.link.recorded.srt import read_srt

    first = read_srt(path)[0].values
    return {k: first[k] for k in ("hfov_deg", "pitch_deg") if k in first}


def _replay(args: argparse.Namespace) -> int:
    from uasnav.link.recorded.read_log import read_flight_log
    from uasnav.link.recorded.srt import video_clock
    from uasnav.link.recorded.video import VideoFrames
    from uasnav.missions.recorded.replay import (
        FrameClock,
        ReplayCamera,
        ReplayOptions,
        ReplayReport,
        check_camera,
        flight_recognition_rate,
        replay_flight,
        write_replay,
    )
    from uasnav.missions.results_folder import REPLAY, check_output_folder, recorded_results_folder
    from uasnav.vision.recognizer import preset_chain
    from uasnav.world import load_world  # type: ignore[attr-defined]
    from uasnav.world.cache import resolve_world

    check_output_folder(args.out, REPLAY, force=args.force)  # refused before the inputs are read
    if args.every < 1:
        raise ConfigError(f"--every must be at least 1, got {args.every}")
    if args.max_frames is not None and args.max_frames < 1:
        raise ConfigError(f"--max-frames must be at least 1, got {args.max_frames}")
    if args.height_m is not None and not (math.isfinite(args.height_m) and args.height_m > 0):
        raise ConfigError(f"--height-m must be a positive height in metres, got {args.height_m}")
    preset_chain(args.preset)
    video = VideoFrames(args.video, every=args.every)
    telemetry = read_flight_log(args.telemetry)
    notes = [f"telemetry: {telemetry.describe()}", *telemetry.notes]
    # The clock: a uasnav camera.srt, a DJI SRT as the telemetry, or an offset.
    srt = _camera_srt(args.video)
    project = srt is not None and srt.resolve() != args.telemetry.resolve() and _is_uasnav_srt(srt)
    if args.video_start_s is not None:
        clock = FrameClock(offset_s=args.video_start_s, description=f"video time + {args.video_start_s} s")
    elif project:
        assert srt is not None
        clock = FrameClock(pairs=tuple(video_clock(srt)), description=f"{srt.name}: each frame's [time_s]")
    elif telemetry.format == "srt":
        clock = FrameClock(description="the SRT's own time (the video's)")
    else:
        raise ConfigError(
            f"--video-start-s: give the video's first frame on the telemetry's clock ({telemetry.clock}); "
            "only a uasnav camera.srt beside the video or DJI SRT telemetry make it unnecessary"
        )
    from_srt = _srt_camera(srt) if project and srt is not None else {}
    hfov_deg = args.hfov_deg if args.hfov_deg is not None else from_srt.get("hfov_deg")
    pitch_deg = (
        args.camera_pitch_deg if args.camera_pitch_deg is not None else from_srt.get("pitch_deg", -90.0)
    )
    if hfov_deg is None:
        raise ConfigError(
            "--hfov-deg: give the video camera's horizontal field of view (e.g. 77.3 for the simulator's)"
        )
    check_camera(hfov_deg, pitch_deg)
    mount = args.mount
    if mount == "auto":
        mount = "log" if telemetry.has("gimbal_pitch_rad") else "body"
    # The truth: --truth, else the telemetry's own position, else a ground_truth.csv beside it.
    truth = telemetry
    if args.truth is not None:
        truth = read_flight_log(args.truth)
        notes.append(f"truth: {truth.describe()}")
    elif not (telemetry.has("latitude_deg") or telemetry.has("east_m")):
        beside = args.telemetry.parent / "ground_truth.csv"
        if not beside.is_file():
            raise ConfigError(
                f"--telemetry {str(args.telemetry)!r} holds no position (a GPS-denied log?); give the truth with --truth"
            )
        truth = read_flight_log(beside)
        notes.append(f"truth: {beside} (the telemetry has no position)")
    world = load_world(resolve_world(args.world, source="--world"))
    camera = ReplayCamera(math.radians(hfov_deg), math.radians(pitch_deg), mount)
    options = ReplayOptions(
        preset=args.preset,
        every=args.every,
        min_height_m=args.min_height_m,
        height_m=args.height_m,
        fusion=not args.no_fusion,
        max_frames=args.max_frames,
    )
    flight = flight_recognition_rate(args.video.parent / "navigation.json") if project else None
    info = {
        "video": str(args.video),
        "telemetry": str(args.telemetry),
        "telemetry_format": telemetry.format,
        "truth": str(args.truth) if args.truth is not None else truth.source,
        "world": str(world.root),
        "preset": args.preset,
        "clock": clock.description,
        "camera": {"hfov_deg": hfov_deg, "pitch_deg": pitch_deg, "mount": mount},
        "options": {
            "every": args.every,
            "min_height_m": args.min_height_m,
            "height_m": args.height_m,
            "fusion": not args.no_fusion,
        },
        "flight": flight,
    }

    def interrupted(out: Path, signal_name: str) -> None:
        # A signal before the replay's own loop (the recogniser's build): no frame replayed.
        write_replay(out, ReplayReport(notes=list(notes), interrupted_by=signal_name), info)

    with (
        stop_on_signals(interrupt_while_starting=True) as stop,
        recorded_results_folder(args.out, stop, interrupted, kind=REPLAY, force=args.force) as out,
    ):
        report = replay_flight(video, telemetry, truth, world, camera, clock, options, stop=stop)
        report.notes.extend(notes)
        data = write_replay(out, report, info)
    summary = data["summary"]
    rate = summary["recognition_rate"]
    print(
        f"replayed {summary['frames_processed']} frames ({summary['frames_skipped']} skipped): "
        f"{summary['recognised']} recognised ({100 * rate:.1f} %)"
        if rate is not None
        else "no frame was processed"
    )
    fused = summary["fused_error_m"]
    if fused["p50"] is not None:
        print(
            f"  fused position error: p50 {fused['p50']:.2f} m, p95 {fused['p95']:.2f} m, max {fused['max']:.2f} m"
        )
    if flight is not None:
        print(
            f"  the flight itself recognised {100 * flight['recognition_rate']:.1f} % of {flight['frames']} frames"
        )
    print(f"  results: {args.out}")

    code = signal_exit_code(report.interrupted_by)
    if code is not None:
        print(f"  interrupted by {report.interrupted_by}: the results so far are written")
    return code or 0


def _is_uasnav_srt(path: Path) -> bool:
    with path.open("rb") as handle:
        head = handle.read(4096)
    return b"uasnav frame" in head and b"[time_s:" in head


__all__ = ["add_replay_parser"]
