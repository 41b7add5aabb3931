"""`uasnav` subcommands contributed by `uasnav.vision` (thin: parse, call the library)."""

from __future__ import annotations

import argparse
import dataclasses
import math
from typing import Any

from uasnav.errors import ConfigError


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Add ``uasnav bench vision`` and ``uasnav bench realism``."""
    bench_sub = bench_subparsers(subparsers)
    vision = bench_sub.add_parser(
        "vision",
        help="landmark recognition accuracy, false accepts, centring error and latency per backend and condition",
    )
    source = vision.add_mutually_exclusive_group(required=True)
    source.add_argument("--world", type=str, help="a world folder (uasnav world build)")
    source.add_argument(
        "--mosaic-a", type=str, help="reference mosaic of a co-registered pair (GeoTIFF or image+sidecar)"
    )
    vision.add_argument(
        "--mosaic-b",
        type=str,
        action="append",
        help="a flight date co-registered with --mosaic-a (repeat for several dates; frames are rendered over it)",
    )
    vision.add_argument(
        "--dates",
        default=None,
        help="comma-separated YYYY-MM-DD of --mosaic-a then each --mosaic-b (default: from the file names)",
    )
    vision.add_argument("--pair-tile-px", type=int, nargs=2, default=(256, 192), metavar=("W", "H"))
    vision.add_argument(
        "--tile-px",
        type=int,
        nargs=2,
        default=None,
        metavar=("W", "H"),
        help="with --world: orthophoto against orthophoto, tiles of W x H px cut from the world's reference mosaic "
        "at --tile-gsd on a grid of the default proportions (a drone-scale proxy: 256 192 or 352 264 hold less "
        "ground than the world's own 640 x 480 tiles)",
    )
    vision.add_argument(
        "--tile-gsd",
        type=float,
        default=None,
        help="with --tile-px: metres per pixel of those tiles (default: the world's)",
    )
    vision.add_argument(
        "--altitude-scale",
        type=float,
        nargs=2,
        default=(0.8, 1.2),
        metavar=("LOW", "HIGH"),
        help="the frames' altitude over the tiles' (their footprint scale), drawn uniformly: more context from "
        "altitude with e.g. 1.3 1.7",
    )
    vision.add_argument(
        "--decision",
        choices=("preset", "thresholds", "calibrated"),
        default="preset",
        help="every backend's decision rule: its preset's own, fixed thresholds, or calibrated by chance and the "
        "runner-up (uasnav.vision.evidence)",
    )
    vision.add_argument(
        "--backends",
        default="sift,orb,xfeat",
        help="comma-separated presets or cascades (sift, dense, xfeat, aliked, dense>sift, ...)",
    )
    vision.add_argument(
        "--sequence",
        type=int,
        default=0,
        help="also fuse decisions over transits of N frames (uasnav.vision.fusion); --samples transits each",
    )
    vision.add_argument(
        "--conditions", default=None, help="comma-separated condition names (default: all of the world's)"
    )
    vision.add_argument(
        "--scene",
        choices=("flat", "3d"),
        default="flat",
        help="with --world: what the frames show: flat, the exact nadir view of the condition's mosaic "
        "(an orthophoto); 3d, the simulator's camera over the 3D scene (houses, trees and cars as geometry: "
        "roofs lean, walls show, crowns hide the ground)",
    )
    vision.add_argument(
        "--renderer",
        choices=("auto", "egl", "tiny"),
        default="auto",
        help="with --scene 3d: the simulator's renderer (auto: EGL when it loads, else TinyRenderer)",
    )
    vision.add_argument("--samples", type=int, default=20, help="observations per condition")
    vision.add_argument("--heading-free", action="store_true", help="headings uniform over ±180°")
    vision.add_argument(
        "--compass", action="store_true", help="give the recogniser the heading (it de-rotates)"
    )
    vision.add_argument(
        "--altimeter",
        action="store_true",
        help="give the recogniser the frame's ground sample distance (altitude x calibrated camera)",
    )
    vision.add_argument(
        "--compass-error-deg", type=float, default=0.0, help="std of the heading given with --compass"
    )
    vision.add_argument(
        "--altimeter-error", type=float, default=0.0, help="relative std of the GSD given with --altimeter"
    )
    vision.add_argument(
        "--relocalise-every", type=int, default=2, help="relocalise every N-th sample (0: never)"
    )
    vision.add_argument("--threads", type=int, default=2)
    vision.add_argument("--seed", type=int, default=0)
    vision.add_argument("--out", required=True, help="output folder (CSV, summary.md, result.json, plots)")
    # ``scene_frames``: how --scene 3d renders, ``(world, tile_footprint_m, tile_size_px, renderer) ->
    # FrameRenderer`` (closable). The vision package never imports the simulator; the layer that
    # assembles both (uasnav.missions.commands) installs it.
    vision.set_defaults(handler=_bench_vision, scene_frames=None)
    from uasnav.vision.realism.cli import add_parser as add_realism_parser

    add_realism_parser(bench_sub)


def bench_subparsers(subparsers: argparse._SubParsersAction[Any]) -> argparse._SubParsersAction[Any]:
    """The ``uasnav bench`` group's subparsers, created by the first subpackage that asks.

    Other subpackages may add their own ``uasnav bench NAME``; this finds the existing group
    instead of registering a conflicting second ``bench``.
    """
    bench = subparsers.choices.get("bench")
    if bench is None:
        bench = subparsers.add_parser("bench", help="benchmarks that print and write figures")
        bench.add_subparsers(dest="bench_command", metavar="BENCH")
        bench.set_defaults(handler=lambda args: bench.print_help() or 2)
    for action in bench._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action
    raise RuntimeError("the 'bench' command exists but has no subcommands group")  # pragma: no cover


def _bench_vision(args: argparse.Namespace) -> int:
    from uasnav.vision.bench import (
        BenchConfig,
        derive_cascade,
        run_benchmark,
        run_sequences,
        source_from_mosaics,
        source_from_world,
        source_from_world_mosaics,
        write_report,
        write_sequence_report,
    )
    from uasnav.vision.recognizer import PRESETS

    backends = tuple(b.strip() for b in args.backends.split(",") if b.strip())
    cascades = [b for b in backends if ">" in b]
    for backend in [part for b in backends for part in b.split(">")]:
        if backend not in PRESETS:
            raise ConfigError(f"--backends: unknown backend {backend!r}; choose from {', '.join(PRESETS)}")
    if args.samples < 1:
        raise ConfigError(f"--samples must be at least 1, got {args.samples}")
    if args.sequence < 0:
        raise ConfigError(f"--sequence must be 0 (off) or a number of frames, got {args.sequence}")
    scale_range = _scale_range(args.altitude_scale)
    if args.tile_px is not None:
        if args.world is None or args.scene != "flat":
            raise ConfigError(
                "--tile-px cuts tiles from a world's mosaics: it needs --world and --scene flat"
            )
        if min(args.tile_px) < 32 or (args.tile_gsd is not None and not args.tile_gsd > 0):
            raise ConfigError(
                f"--tile-px {args.tile_px[0]} {args.tile_px[1]} / --tile-gsd {args.tile_gsd}: give at least 32 px "
                "a side and a positive GSD in metres per pixel"
            )
    conditions = tuple(c.strip() for c in args.conditions.split(",")) if args.conditions else None
    if args.scene != "flat" and args.world is None:
        raise ConfigError(
            f"--scene {args.scene} renders a world's scene: give --world (real mosaics are flat)"
        )
    if args.world is not None:
        from uasnav.world import load_world  # type: ignore[attr-defined]

        world = load_world(args.world)
        if args.tile_px is not None:
            source = source_from_world_mosaics(
                world, conditions, tile_size_px=tuple(args.tile_px), tile_gsd_m=args.tile_gsd
            )
        else:
            source = source_from_world(world, conditions)
        if args.scene != "flat":
            if args.scene_frames is None:
                raise ConfigError(
                    f"--scene {args.scene} needs the simulator's renderer, which is not installed here"
                )
            source.render_frame = args.scene_frames(
                world, source.tile_footprint_m, source.tile_size_px, args.renderer
            )
            source.scene = args.scene
    else:
        if not args.mosaic_b:
            raise ConfigError("--mosaic-a needs at least one --mosaic-b (a co-registered flight date)")
        source = source_from_mosaics(
            args.mosaic_a,
            args.mosaic_b,
            dates=_dates(args.dates, [args.mosaic_a, *args.mosaic_b]),
            tile_size_px=tuple(args.pair_tile_px),
            conditions=conditions,
        )
    # Cascades are derived exactly from their stages' outcomes on the same frames.
    stages = tuple(dict.fromkeys(part for b in backends for part in b.split(">")))
    config = BenchConfig(
        backends=stages,
        conditions=conditions,
        samples=args.samples,
        heading_free=args.heading_free,
        compass=args.compass,
        altimeter=args.altimeter,
        relocalise_every=args.relocalise_every,
        seed=args.seed,
        threads=args.threads,
        sequence=args.sequence,
        compass_sigma_rad=math.radians(args.compass_error_deg),
        altimeter_sigma_fraction=args.altimeter_error,
        decision=None if args.decision == "preset" else args.decision,
        scale_range=scale_range,
    )
    try:
        outcomes, metadata = run_benchmark(source, config)
        if args.sequence:
            single = tuple(b for b in backends if ">" not in b)
            sequences, seq_metadata = run_sequences(source, dataclasses.replace(config, backends=single))
    finally:
        close = getattr(source.render_frame, "close", None)
        if close is not None:
            close()  # the simulator's scene (one EGL scene per process)
    for cascade in cascades:
        first, *rest = cascade.split(">")
        if len(rest) != 1:
            raise ConfigError(f"--backends: the benchmark derives two-stage cascades only, got {cascade!r}")
        outcomes = [*outcomes, *derive_cascade(outcomes, first, rest[0])]
    outcomes = [o for o in outcomes if o.backend in backends]
    out = write_report(outcomes, metadata, args.out)
    print((out / "summary.md").read_text(encoding="utf-8"))
    if args.sequence:
        write_sequence_report(sequences, seq_metadata, args.out)
        print((out / "sequence_summary.md").read_text(encoding="utf-8"))
    return 0


def _dates(text: str | None, paths: list[str]) -> dict[str, Any] | None:
    """``--dates`` keyed by mosaic path, or None (dates from the file names)."""
    if text is None:
        return None
    import datetime as dt

    parts = [p.strip() for p in text.split(",")]
    if len(parts) != len(paths):
        raise ConfigError(
            f"--dates gives {len(parts)} dates for {len(paths)} mosaics (--mosaic-a then each --mosaic-b)"
        )
    try:
        return {path: dt.date.fromisoformat(part) for path, part in zip(paths, parts, strict=True)}
    except ValueError as error:
        raise ConfigError(f"--dates: {error}; give YYYY-MM-DD") from None


def _scale_range(values: Any) -> tuple[float, float]:
    low, high = float(values[0]), float(values[1])
    if not (0.2 <= low <= high <= 5.0):
        raise ConfigError(
            f"--altitude-scale {low:g} {high:g}: give 0.2 <= LOW <= HIGH <= 5 (1 is the tiles' altitude)"
        )
    return (low, high)
