"""``uasnav bench realism``: the argument parsing of :mod:`uasnav.vision.realism` (thin)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from uasnav.errors import ConfigError
from uasnav.signals import stop_on_signals


def add_parser(bench_sub: argparse._SubParsersAction[Any]) -> None:
    """Add ``uasnav bench realism`` to the ``uasnav bench`` group."""
    from uasnav.vision.realism import DEFAULT_EPOCHS, MATCHERS

    realism = bench_sub.add_parser(
        "realism",
        help="appearance gap of the world's conditions and epochs against real multi-date imagery",
        description=(
            "Median verified-inlier ratio of every synthetic condition and epoch against epoch 0, next to "
            "the same ratio for real co-registered mosaics of several dates; verdict per epoch (±25 %)."
        ),
    )
    realism.add_argument("--world", type=Path, help="a world folder (uasnav world build)")
    realism.add_argument(
        "--real",
        type=Path,
        nargs="+",
        default=[],
        metavar="TIF",
        help="REF.tif B1.tif ...: co-registered dates",
    )
    realism.add_argument(
        "--years", type=int, nargs="+", help="years of the --real files (default: from the names)"
    )
    realism.add_argument(
        "--all-pairs",
        action="store_true",
        help="real: every ordered pair of dates, not only REF against each",
    )
    realism.add_argument(
        "--matchers", default=",".join(MATCHERS), help="comma-separated: sift, xfeat or recogniser presets"
    )
    realism.add_argument("--conditions", default="reference", help="comma-separated base conditions")
    realism.add_argument(
        "--epochs", default=",".join(str(n) for n in DEFAULT_EPOCHS), help="comma-separated epochs (years)"
    )
    realism.add_argument("--frames", type=int, default=24, help="frames per synthetic condition and epoch")
    realism.add_argument("--real-frames", type=int, default=18, help="frames per real pair of dates")
    realism.add_argument(
        "--tile-px", type=int, nargs=2, metavar=("W", "H"), help="tile size (default: the world's)"
    )
    realism.add_argument(
        "--synthetic-gsd",
        type=float,
        metavar="M",
        help="metres per pixel of the synthetic tiles and frames (default: the world's); "
        "a real pair's GSD compares the same footprints",
    )
    realism.add_argument(
        "--scene",
        choices=("flat", "3d"),
        default="flat",
        help="3d: every synthetic cell also from the simulator's 3D camera (lean, parallax, occlusion)",
    )
    realism.add_argument(
        "--renderer",
        choices=("auto", "egl", "tiny"),
        default="auto",
        help="with --scene 3d: the simulator's renderer (auto: EGL when it loads, else TinyRenderer)",
    )
    realism.add_argument(
        "--recogniser",
        default="default",
        help="recogniser preset whose per-frame recognition rate is a column ('default', 'none' or a preset)",
    )
    realism.add_argument("--threads", type=int, default=1)
    realism.add_argument("--seed", type=int, default=0)
    realism.add_argument(
        "--out", type=Path, required=True, help="output folder (result.json, table.md, plot)"
    )
    realism.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier realism benchmark in --out (only its own files)",
    )
    # ``scene_frames``: how --scene 3d renders, ``(world, tile_footprint_m, tile_size_px, renderer) ->
    # FrameRenderer`` (closable). The vision package never imports the simulator; the layer that
    # assembles both (uasnav.missions.commands) installs it.
    realism.set_defaults(handler=_run, scene_frames=None)


def _csv(text: str) -> tuple[str, ...]:
    return tuple(part.strip() for part in text.split(",") if part.strip())


def _run(args: argparse.Namespace) -> int:
    from uasnav.results_folder import BENCH_REALISM, refuse_unless_free, results_folder
    from uasnav.vision.realism import RealismConfig, markdown_table, run_realism

    if args.scene == "3d" and args.world is None:
        raise ConfigError("--scene 3d renders a world's 3D scene: give --world (real mosaics are flat)")
    try:
        epochs = tuple(int(n) for n in _csv(args.epochs))
    except ValueError:
        raise ConfigError(
            f"--epochs must be comma-separated whole numbers of years, got {args.epochs!r}"
        ) from None
    for path in args.real:
        if not path.is_file():
            raise ConfigError(f"--real file {str(path)!r} does not exist")
    from uasnav.config import validate_mapping

    config = validate_mapping(
        RealismConfig,
        {
            "matchers": _csv(args.matchers),
            "conditions": _csv(args.conditions),
            "epochs": epochs,
            "frames": args.frames,
            "real_frames": args.real_frames,
            "tile_px": tuple(args.tile_px) if args.tile_px else None,
            "synthetic_gsd_m": args.synthetic_gsd,
            "all_pairs": args.all_pairs,
            "seed": args.seed,
            "threads": args.threads,
            "scenes": ("flat", "3d") if args.scene == "3d" else ("flat",),
            "recogniser": args.recogniser,
        },
        source="uasnav bench realism",
    )
    refuse_unless_free(args.out, BENCH_REALISM, force=args.force)  # before the world is loaded
    scene_frames = None
    if args.scene == "3d":
        if args.scene_frames is None:
            raise ConfigError(
                "--scene 3d needs the simulator's camera, which this installation does not provide"
            )
        renderer = args.renderer

        def scene_frames(world: Any, footprint_m: Any, size_px: Any) -> Any:
            return args.scene_frames(world, footprint_m, size_px, renderer)

    world = None
    if args.world is not None:
        from uasnav.world.folder import load_world

        world = load_world(args.world)
    with (
        stop_on_signals() as stop,  # SIGINT and SIGTERM alike: the rows so far are written
        results_folder(args.out, BENCH_REALISM, force=args.force) as out,
    ):
        result = run_realism(
            config,
            out,
            world=world,
            real_paths=args.real,
            real_years=args.years,
            progress=print,
            stop=stop,
            scene_frames=scene_frames,
        )
    print(markdown_table(result.rows, result.verdicts, config.tolerance))
    print(f"written to {args.out}")
    return 0
