"""``uasnav locate``, ``uasnav replay`` and ``uasnav bench photos`` (thin: parse, check, call the library).

* ``uasnav locate PHOTO [PHOTO ...] --world W [--camera CSV] [--near LANDMARK] [--preset P] --out DIR``
* ``uasnav bench photos DIR --world W [--camera CSV] [--near LANDMARK] [--preset P] [--out DIR]``
* ``uasnav replay --video V --telemetry LOG --world W [--truth CSV] [...] --out DIR``

Every input is checked before anything is written (one line, exit 2, for a photo without a
camera, an unreadable photo or log, a bad CSV value); ``--out`` follows the results-folder rules
of :mod:`uasnav.missions.results_folder` (a folder with an earlier run is replaced only with
``--force``, and only once the new results are written; a folder of other files is refused).
"""

from __future__ import annotations

import argparse
import logging
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uasnav.errors import ConfigError
from uasnav.signals import signal_exit_code, stop_on_signals

logger = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    from uasnav.vision.commands import bench_subparsers

    locate = subparsers.add_parser(
        "locate",
        help="where real photos were taken: rectify, recognise, and place each photo's camera on the map",
        description="Locate photos against a world's map. The camera of each photo comes from its EXIF/XMP "
        "(DJI drone-dji tags) or a row of --camera CSV (file,fx_px,fy_px,cx_px,cy_px,roll_deg,pitch_deg,"
        "yaw_deg,height_m[,east_m,north_m|,lat,lon]). Writes locate.csv, result.json and overlays/.",
    )
    locate.add_argument("photos", nargs="+", help="photo files (or folders of photos)")
    _photo_options(locate)
    locate.add_argument("--out", type=Path, required=True, help="results folder")
    locate.add_argument(
        "--force", action="store_true", help="replace an earlier run in --out once this one is written"
    )
    locate.add_argument("--no-overlays", action="store_true", help="no footprint picture per photo")
    locate.set_defaults(handler=_locate)

    bench = bench_subparsers(subparsers).add_parser(
        "photos",
        help="score a folder of photos with truth: located right (<= 5 m), wrong, refused, error percentiles",
    )
    bench.add_argument("folder", type=Path, help="a folder of photos")
    _photo_options(bench)
    bench.add_argument(
        "--out", type=Path, default=None, help="also write locate.csv, result.json, summary.md here"
    )
    bench.add_argument("--force", action="store_true", help="replace an earlier run in --out")
    bench.set_defaults(handler=_bench_photos)

    from uasnav.missions.recorded.replay_commands import add_replay_parser

    add_replay_parser(subparsers)


def _photo_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", required=True, help="world folder or preset name")
    parser.add_argument(
        "--camera", type=Path, default=None, help="camera CSV for photos without (or to override) metadata"
    )
    parser.add_argument(
        "--near",
        default=None,
        help="recognise among this landmark and its neighbours (default: the whole map)",
    )
    parser.add_argument(
        "--preset", default="dense", help="vision preset or cascade (dense, sift, dense>sift, ...)"
    )


def _world(name: str) -> Any:
    from uasnav.world import load_world  # type: ignore[attr-defined]
    from uasnav.world.cache import resolve_world

    return load_world(resolve_world(name, source="--world"))


def _prepared(photos: list[Path], args: argparse.Namespace) -> tuple[Any, list[Any]]:
    """The world and every photo's camera, all checked (nothing is written before this)."""
    from uasnav.link.recorded.camera_csv import read_camera_csv
    from uasnav.missions.recorded.photo_cameras import photo_cameras, unmatched_rows
    from uasnav.vision.recognizer import preset_chain

    preset_chain(args.preset)  # an unknown preset is refused before the map loads
    rows = read_camera_csv(args.camera) if args.camera is not None else None
    if rows:
        stray = unmatched_rows(photos, rows)
        if stray and len(stray) == len(rows):
            # Not one row names a given photo: a misnamed column or folder, not a subset of a survey.
            logger.warning(
                "--camera %s names none of the photos given (e.g. %s); photos are matched by file name",
                args.camera,
                ", ".join(stray[:3]),
            )
    world = _world(args.world)
    return world, photo_cameras(photos, rows, world.georef)


def _expand(paths: list[str]) -> list[Path]:
    from uasnav.missions.recorded.photo_cameras import photos_in

    photos: list[Path] = []
    for text in paths:
        path = Path(text)
        if path.is_dir():
            photos.extend(photos_in(path))
        elif path.is_file():
            photos.append(path)
        else:
            raise ConfigError(f"photo {text!r} does not exist")
    names = [p.name for p in photos]
    duplicate = next((n for n in names if names.count(n) > 1), None)
    if duplicate is not None:
        raise ConfigError(
            f"two photos are named {duplicate!r}: locate.csv names photos by file name; rename one"
        )
    return photos


def _print_row(result: Any) -> None:
    where = (
        f"{result.landmark} ({result.east_m:+.1f}, {result.north_m:+.1f}) m"
        if result.status == "located"
        else result.reason
    )
    error = f"  error {result.error_m:.2f} m" if math.isfinite(result.error_m) else ""
    print(f"{result.file}: {result.status} {where}{error}  [{result.time_s:.2f} s]")


def _interrupted_locate(world: Any, args: argparse.Namespace, *, bench: bool) -> Callable[[Path, str], None]:
    """The record of a photo run a signal ended before its loop began (see
    :func:`uasnav.missions.results_folder.recorded_results_folder`): no photo located."""
    from uasnav.missions.recorded.bench_photos import write_bench_summary
    from uasnav.missions.recorded.locate import LocateReport, write_locate_results

    def write(out: Path, signal_name: str) -> None:
        report = LocateReport(
            world=str(world.root), preset=args.preset, near=args.near, interrupted_by=signal_name
        )
        write_locate_results(out, report)
        if bench:
            write_bench_summary(out, report)

    return write


def _locate(args: argparse.Namespace) -> int:
    from uasnav.missions.recorded.bench_photos import summary_table
    from uasnav.missions.recorded.locate import locate_photos
    from uasnav.missions.results_folder import LOCATE, check_output_folder, recorded_results_folder

    check_output_folder(args.out, LOCATE, force=args.force)  # refused before the inputs are read
    photos = _expand(args.photos)
    world, cameras = _prepared(photos, args)
    with (
        stop_on_signals(interrupt_while_starting=True) as stop,
        recorded_results_folder(
            args.out, stop, _interrupted_locate(world, args, bench=False), kind=LOCATE, force=args.force
        ) as out,
    ):
        report = locate_photos(
            cameras,
            world,
            out,
            preset=args.preset,
            near=args.near,
            overlays=not args.no_overlays,
            progress=_print_row,
            stop=stop,
        )
    print(summary_table(report))
    print(f"  results: {args.out}")
    return _exit_code(report.interrupted_by)


def _bench_photos(args: argparse.Namespace) -> int:
    from uasnav.missions.recorded.bench_photos import summary_table, write_bench_summary
    from uasnav.missions.recorded.locate import locate_photos
    from uasnav.missions.recorded.photo_cameras import photos_in
    from uasnav.missions.results_folder import BENCH_PHOTOS, check_output_folder, recorded_results_folder

    if args.out is not None:
        check_output_folder(args.out, BENCH_PHOTOS, force=args.force)  # refused before the inputs are read
    photos = photos_in(args.folder)
    world, cameras = _prepared(photos, args)
    with stop_on_signals(interrupt_while_starting=True) as stop:
        if args.out is None:
            report = locate_photos(
                cameras, world, None, preset=args.preset, near=args.near, progress=_print_row, stop=stop
            )
        else:
            with recorded_results_folder(
                args.out,
                stop,
                _interrupted_locate(world, args, bench=True),
                kind=BENCH_PHOTOS,
                force=args.force,
            ) as out:
                report = locate_photos(
                    cameras, world, out, preset=args.preset, near=args.near, progress=_print_row, stop=stop
                )
                write_bench_summary(out, report)
    print(summary_table(report))
    return _exit_code(report.interrupted_by)


def _exit_code(interrupted_by: str | None) -> int:
    """0, or 128 + the signal's number for a run a signal ended early (its results are written)."""
    code = signal_exit_code(interrupted_by)
    if code is not None:
        print(f"  interrupted by {interrupted_by}: the results so far are written")
    return code or 0


__all__ = ["register"]
