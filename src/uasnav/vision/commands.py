"""`uasnav` subcommands contributed by `uasnav.vision` (thin: parse, call the library)."""

from __future__ import annotations

import argparse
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
    vision.add_argument("--mosaic-b", type=str, help="the pair's second date (flights are rendered over it)")
    vision.add_argument("--pair-tile-px", type=int, nargs=2, default=(256, 192), metavar=("W", "H"))
    vision.add_argument(
        "--backends", default="sift,orb,xfeat", help="comma-separated presets (sift, sift-full, orb, xfeat)"
    )
    vision.add_argument(
        "--conditions", default=None, help="comma-separated condition names (default: all of the world's)"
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
        "--relocalise-every", type=int, default=2, help="relocalise every N-th sample (0: never)"
    )
    vision.add_argument("--threads", type=int, default=2)
    vision.add_argument("--seed", type=int, default=0)
    vision.add_argument("--out", required=True, help="output folder (CSV, summary.md, result.json, plots)")
    vision.set_defaults(handler=_bench_vision)
    from uasnav.vision.realism_cli import add_parser as add_realism_parser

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
    from uasnav.vision.benchmark import (
        BenchConfig,
        derive_cascade,
        run_benchmark,
        source_from_mosaic_pair,
        source_from_world,
        write_report,
    )
    from uasnav.vision.recognizer import PRESETS

    backends = tuple(b.strip() for b in args.backends.split(",") if b.strip())
    for backend in backends:
        if backend not in PRESETS:
            raise ConfigError(f"--backends: unknown backend {backend!r}; choose from {', '.join(PRESETS)}")
    if args.samples < 1:
        raise ConfigError(f"--samples must be at least 1, got {args.samples}")
    conditions = tuple(c.strip() for c in args.conditions.split(",")) if args.conditions else None
    if args.world is not None:
        from uasnav.world import load_world  # type: ignore[attr-defined]

        source = source_from_world(load_world(args.world), conditions)
    else:
        if args.mosaic_b is None:
            raise ConfigError("--mosaic-a needs --mosaic-b (the second date of the co-registered pair)")
        source = source_from_mosaic_pair(args.mosaic_a, args.mosaic_b, tile_size_px=tuple(args.pair_tile_px))
    config = BenchConfig(
        backends=backends,
        conditions=conditions,
        samples=args.samples,
        heading_free=args.heading_free,
        compass=args.compass,
        altimeter=args.altimeter,
        relocalise_every=args.relocalise_every,
        seed=args.seed,
        threads=args.threads,
    )
    outcomes, metadata = run_benchmark(source, config)
    if "sift" in backends and "xfeat" in backends:
        outcomes = [*outcomes, *derive_cascade(outcomes, "sift", "xfeat")]
    out = write_report(outcomes, metadata, args.out)
    print((out / "summary.md").read_text(encoding="utf-8"))
    return 0
