"""`uasnav world ...` subcommands (thin: parse, call the library).

* ``uasnav world build [--preset NAME | --spec FILE | --mosaic FILE | --tiles URL --bbox S,W,N,E --zoom Z]
  [--seed N] [--conditions a,b|all] [--set key.path=value ...] [--force] --out DIR``
* ``uasnav world show DIR [--preview PATH]``
* ``uasnav world presets``
"""

from __future__ import annotations

import argparse
import contextlib
import os
from pathlib import Path
from typing import Any

from uasnav.errors import ConfigError

API_KEY_ENV = "UASNAV_TILES_API_KEY"


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Add this subpackage's subcommands to the `uasnav` parser."""
    world = subparsers.add_parser("world", help="build and inspect worlds (mosaics, landmark grid, tiles)")
    world_sub = world.add_subparsers(dest="world_command", metavar="WORLD_COMMAND", parser_class=type(world))
    world.set_defaults(handler=lambda args: _print_help(world))

    build = world_sub.add_parser(
        "build",
        help="build a world folder",
        description="Build a world folder: mosaics per condition with sidecars, the semantic layout, "
        "landmark tiles, a versioned manifest and a preview PNG.",
    )
    source = build.add_mutually_exclusive_group()
    source.add_argument("--preset", default=None, help="built-in world preset (default: residential-block)")
    source.add_argument("--spec", type=Path, default=None, help="world spec YAML file")
    source.add_argument("--mosaic", type=Path, default=None, help="GeoTIFF, or PNG/JPEG with a JSON sidecar")
    source.add_argument(
        "--tiles", default=None, metavar="URL", help="XYZ tile URL template with {z}/{x}/{y} ({s}, {apikey})"
    )
    build.add_argument(
        "--bbox", default=None, metavar="S,W,N,E", help="with --tiles: bounding box in degrees"
    )
    build.add_argument("--zoom", type=int, default=None, help="with --tiles: zoom level")
    build.add_argument("--api-key", default=None, help=f"with --tiles: API key (default: ${API_KEY_ENV})")
    build.add_argument(
        "--api-key-param",
        default="key",
        help="with --tiles and a template without {apikey}: query parameter for the key (default: key)",
    )
    build.add_argument(
        "--attribution", default=None, help="with --tiles: imagery credit stored with the world"
    )
    build.add_argument(
        "--tile-cache", type=Path, default=None, help="with --tiles: on-disk tile cache folder"
    )
    build.add_argument("--seed", type=int, default=None, help="world seed (layout and appearance)")
    build.add_argument("--gsd", type=float, default=None, help="mosaic metres per pixel")
    build.add_argument(
        "--conditions",
        default=None,
        help="comma-separated condition names, or 'all' (reference is always built)",
    )
    build.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a spec key, e.g. grid.rows=5",
    )
    build.add_argument("--force", action="store_true", help="rebuild over an existing world folder")
    build.add_argument("--out", type=Path, required=True, help="world folder to write")
    build.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes rendering procedural conditions (default: up to 2; the result is the same)",
    )
    build.set_defaults(handler=_build)

    show = world_sub.add_parser("show", help="print a world's summary and write its preview")
    show.add_argument("folder", type=Path, help="world folder")
    show.add_argument(
        "--preview", type=Path, default=None, help="where to write the preview (default: DIR/preview.png)"
    )
    show.add_argument(
        "--force", action="store_true", help="replace an earlier preview uasnav wrote at --preview PATH"
    )
    show.set_defaults(handler=_show)

    presets = world_sub.add_parser("presets", help="list the built-in world presets")
    presets.set_defaults(handler=_presets)


def _print_help(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def spec_from_args(args: argparse.Namespace) -> Any:
    """The validated WorldSpec that the build arguments describe."""
    from uasnav.config import apply_overrides, read_yaml, validate_mapping
    from uasnav.perturbation import CONDITIONS
    from uasnav.world.spec import DEFAULT_PRESET, WorldSpec, preset_data

    if args.tiles is None and (args.bbox is not None or args.zoom is not None):
        raise ConfigError("--bbox and --zoom go with --tiles URL")
    source_name: str
    if args.mosaic is not None:
        data: dict[str, Any] = {
            "name": args.mosaic.stem,
            "source": {"kind": "mosaic", "path": str(args.mosaic)},
        }
        source_name = f"--mosaic {args.mosaic}"
    elif args.tiles is not None:
        if args.bbox is None or args.zoom is None:
            raise ConfigError("--tiles needs --bbox S,W,N,E and --zoom Z")
        from uasnav.world.xyz_tiles import BoundingBox

        bbox = BoundingBox.parse(args.bbox)
        api_key = args.api_key or os.environ.get(API_KEY_ENV)
        tiles: dict[str, Any] = {"url_template": args.tiles, "attribution": args.attribution or ""}
        if api_key:
            tiles["api_key"] = api_key
            if "{apikey}" not in args.tiles:
                tiles["api_key_param"] = args.api_key_param
        fetch: dict[str, Any] = {}
        if args.tile_cache is not None:
            fetch["cache_dir"] = str(args.tile_cache)
        data = {
            "name": "tiles",
            "source": {
                "kind": "tiles",
                "tiles": tiles,
                "bbox": bbox.model_dump(),
                "zoom": args.zoom,
                "fetch": fetch,
            },
        }
        source_name = f"--tiles {args.tiles}"
    elif args.spec is not None:
        raw = read_yaml(args.spec)
        if not isinstance(raw, dict):
            raise ConfigError(f"{args.spec}: a world spec must be a mapping")
        data = raw
        source_name = str(args.spec)
    else:
        name = args.preset or DEFAULT_PRESET
        data = preset_data(name)
        source_name = f"world preset {name!r}"
    if args.seed is not None:
        data["seed"] = args.seed
    if args.gsd is not None:
        data["gsd_m"] = args.gsd
    if args.conditions is not None:
        names = (
            list(CONDITIONS)
            if args.conditions.strip() == "all"
            else [c.strip() for c in args.conditions.split(",") if c.strip()]
        )
        reference = data.get("reference_condition", "reference")
        if reference not in names:
            names.insert(0, reference)
        data["conditions"] = names
    data = apply_overrides(data, args.overrides)
    return validate_mapping(WorldSpec, data, source=source_name)


def _build(args: argparse.Namespace) -> int:
    from uasnav.results_folder import check_out_path
    from uasnav.run_lock import run_lock
    from uasnav.world.builder import build_world, check_build_folder

    check_out_path(args.out)  # /proc, a file, no permission: one line before the spec is read
    spec = spec_from_args(args)
    check_build_folder(args.out, args.force)  # a refused folder gets no lock file
    created = not args.out.exists()
    try:
        with run_lock(args.out) as holder:  # one build at a time into a folder
            if holder is not None:
                raise ConfigError(
                    f"--out {str(args.out)!r} is being written by another build (process {holder.pid} on "
                    f"{holder.host}, started {holder.started_utc or 'earlier'}); wait for it, or choose another folder"
                )
            out = build_world(spec, args.out, overwrite=args.force, progress=True, workers=args.workers)
    finally:
        if created:  # a build refused on its input leaves no empty folder behind
            with contextlib.suppress(OSError):
                args.out.rmdir()  # only when empty
    print(f"world {spec.name!r} written to {out} (preview: {out / 'preview.png'})")
    return 0


def _show(args: argparse.Namespace) -> int:
    from uasnav.world.folder import load_world

    if args.preview is not None:  # before the world is loaded: a refused path fails at once
        root = args.folder.parent if args.folder.name == "world.json" else args.folder
        _check_preview_target(args.preview, root / "preview.png", force=args.force)
    world = load_world(args.folder)
    print(world.summary())
    preview = world.write_preview(args.preview)
    print(f"preview      {preview}")
    return 0


def _check_preview_target(path: Path, own: Path, *, force: bool) -> None:
    """``--preview PATH`` may be new, the world's own preview, or (with ``--force``) a preview uasnav
    wrote (its PNG mark); any other file is never replaced (ConfigError naming it)."""
    from uasnav.results_folder import check_out_file
    from uasnav.world.preview import is_uasnav_preview

    shown = f"--preview {str(path)!r}"
    check_out_file(path, option="--preview")
    if path.suffix.lower() != ".png":
        raise ConfigError(f"{shown}: the preview is a PNG; give a file name ending in .png")
    if not path.exists() or path.resolve() == own.resolve():
        return
    if not is_uasnav_preview(path):
        raise ConfigError(
            f"{shown} is a file uasnav did not write; --force never replaces it: give a new file name"
        )
    if not force:
        raise ConfigError(
            f"{shown} holds an earlier preview; pass --force to replace it, or give a new file name"
        )


def _presets(args: argparse.Namespace) -> int:
    from uasnav.world.spec import load_preset, preset_names

    for name in preset_names():
        spec = load_preset(name)
        print(
            f"{name}: {spec.grid.rows}x{spec.grid.cols} grid, {len(spec.conditions)} conditions, source {spec.source.kind}"
        )
    return 0
