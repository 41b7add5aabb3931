"""What each kind of change contributes to the drone-scale gap: the realism ratios with each switched off.

For flight conditions (default ``autumn-noon-clear`` 2 years on, the real pair's season and years)
against the world's map, the median verified-inlier ratio of every matcher
(``uasnav.vision.realism``: the same poses, frames and baseline as ``uasnav bench realism``)
with the model as committed and with one kind of change switched off at a time:

* ``model``: the model as committed (``uasnav.world.procedural.epoch_model.DEFAULT_EPOCH_MODEL``
  and the condition's drone camera);
* ``no-cars``: every parked car of the map where it stood;
* ``no-clutter``: no garden clutter on the map or the flight (trampolines, patio sets, bins, tarps);
* ``no-shadows``: the flight at the map's sun (the same date and time of day: the same shadows);
* ``no-foliage``: lawns, crowns and leaves as the palette has them (no dry lawns, bare patches,
  thinning crowns or fallen leaves);
* ``no-season``: the flight in the map's season (summer palette and states), at its own sun;
* ``no-acquisition``: no lean or resolution of the map, no registration error, no drone camera;
  and each of them alone: ``no-map-lean`` (lean and resolution), ``no-registration``,
  ``no-drone-camera``;
* ``no-patterns``: the patterns of metres of lawns, paving and roofs kept over the years;
* ``no-years``: the same condition with no years (epoch 0);
* ``flight-orthophoto``: the flight imaged as the held-out real pair's flight was, an orthophoto
  of a survey (the orthophoto programme's lean and resolution, no drone camera) rather than one
  drone frame: the like-for-like acquisition for the drone-scale calibration.

Each variant renders the map and the flight from the world's layout with its model (nothing is
written to the world), so a variant costs two ground renders and the matching.

    python benchmarks/realism_ablation.py --world WORLD [--conditions autumn-noon-clear] [--epochs 2]
        [--frames 16] [--tile-px 640 480 352 264] [--synthetic-gsd M] [--variants model,no-cars,...] [--matchers sift,xfeat]
        [--set group.field=value ...] [--image field=value ...] [--constant module:NAME=value ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from collections.abc import Callable
from typing import Any

VARIANTS = (
    "model",
    "no-cars",
    "no-clutter",
    "no-shadows",
    "no-foliage",
    "no-season",
    "no-acquisition",
    "no-map-lean",
    "no-registration",
    "no-drone-camera",
    "no-patterns",
    "no-years",
    "flight-orthophoto",
)


class VariantWorld:
    """A world whose grounds are rendered from its layout with another epoch model (and overrides)."""

    def __init__(self, world: Any, model: Any, *, layout: Any = None, flight: Any = None) -> None:
        self._world = world
        self.model = model
        self._layout = layout if layout is not None else world.layout()
        self._flight = flight  # name -> Perturbation override of the flight condition
        self._mosaics: dict[str, Any] = {}
        self.grid = world.grid
        self.tile_spec = world.tile_spec
        self.reference_condition = world.reference_condition
        self.root = world.root

    def resolve_condition(self, condition: Any) -> Any:
        if isinstance(condition, str) and self._flight is not None and condition in self._flight:
            return self._flight[condition]
        return self._world.resolve_condition(condition)

    def mosaic(self, condition: Any) -> Any:
        from uasnav.world.mosaic import Mosaic
        from uasnav.world.procedural import render_ground

        p = self.resolve_condition(condition)
        key = p.ground.model_dump_json()
        if key not in self._mosaics:
            georef = self._world.georef
            image = render_ground(
                self._layout,
                p.ground,
                latitude_deg=georef.latitude_deg,
                longitude_deg=georef.longitude_deg,
                model=self.model,
            )
            self._mosaics[key] = Mosaic(image, self._world.mosaic_georef)
        return self._mosaics[key]

    def landmark_tile(self, landmark: Any) -> Any:
        from uasnav.world.builder import landmark_tiles

        lm = self.grid.landmark(landmark) if not hasattr(landmark, "center_enu_m") else landmark
        return landmark_tiles(self.mosaic(self.reference_condition), lm.center_enu_m, self.tile_spec)[1]


def variant(world: Any, name: str) -> tuple[Any, Any, Callable[[Any], Any], int | None]:
    """(model, layout or None, flight condition -> its variant, epoch replacing the measured one or None)."""
    from uasnav.perturbation import CONDITIONS, ImageEffects
    from uasnav.world.procedural.epoch_model import DEFAULT_EPOCH_MODEL, SeasonModel
    from uasnav.world.procedural.layout import rasterize

    model = DEFAULT_EPOCH_MODEL
    layout = None
    years: int | None = None

    def same(p: Any) -> Any:
        return p

    change: Callable[[Any], Any] = same
    if name == "no-cars":
        model = model.replaced(day=model.day.replaced(cars_moved_fraction=0.0))

        def change(p: Any) -> Any:
            return p.replaced(
                ground=p.ground.replaced(change=p.ground.change.replaced(moved_cars_fraction=0.0))
            )

    elif name == "no-clutter":
        day = model.day.replaced(
            trampoline_fraction=0.0,
            patio_set_fraction=0.0,
            lawn_chairs_fraction=0.0,
            lounger_fraction=0.0,
            play_fraction=0.0,
            bins_per_house=0,
            tarp_fraction=0.0,
        )
        model = model.replaced(day=day)
        base = world.layout()
        layout = rasterize(base.spec, dataclasses.replace(base.objects, clutter=()), noise=base._noise())
    elif name == "no-shadows":

        def change(p: Any) -> Any:
            return p.replaced(ground=p.ground.replaced(sun=CONDITIONS["reference"].ground.sun))

    elif name == "no-foliage":
        model = model.replaced(
            season=SeasonModel(
                lawn_dry_fraction={},
                lawn_pattern_amplitude={},
                bare_patch_fraction=0.0,
                autumn_leaf_fraction=1.0,
                leaf_litter_cover=0.0,
            )
        )
    elif name == "no-season":

        def change(p: Any) -> Any:
            return p.replaced(ground=p.ground.replaced(season="summer"))

    elif name == "no-acquisition":
        model = model.replaced(
            basemap=model.basemap.replaced(lean_deg=0.0, mtf_m=0.0),
            acquisition=model.acquisition.replaced(misregistration_m=0.0, shift_m=0.0),
        )

        def change(p: Any) -> Any:
            return p.replaced(image=ImageEffects())

    elif name == "no-map-lean":
        model = model.replaced(basemap=model.basemap.replaced(lean_deg=0.0, mtf_m=0.0))
    elif name == "no-registration":
        model = model.replaced(acquisition=model.acquisition.replaced(misregistration_m=0.0, shift_m=0.0))
    elif name == "no-drone-camera":

        def change(p: Any) -> Any:
            return p.replaced(image=ImageEffects())

    elif name == "no-patterns":
        big = 1e6  # the patterns of metres of lawns, paving and roofs kept as the map's
        model = model.replaced(
            content=model.content.replaced(
                lawn_pattern_years=big, paving_pattern_years=big, roof_pattern_years=big
            ),
            season=model.season.replaced(lawn_pattern_amplitude={}),
        )
    elif name == "no-years":
        years = 0
    elif name == "flight-orthophoto":

        def change(p: Any) -> Any:
            return p.replaced(ground=p.ground.replaced(imagery="orthophoto"), image=ImageEffects())

    elif name != "model":
        raise SystemExit(f"unknown variant {name!r}; choose from {', '.join(VARIANTS)}")
    return model, layout, change, years


def with_overrides(model: Any, overrides: list[str]) -> Any:
    """``model`` with ``group.field=value`` overrides (values parsed as JSON, else taken as text)."""
    import json

    for item in overrides:
        key, _, text = item.partition("=")
        group, _, field = key.partition(".")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        model = model.replaced(**{group: getattr(model, group).replaced(**{field: value})})
    return model


def patch_constant(item: str) -> None:
    """Set ``module:NAME=value`` (an existing module-level constant; the value parsed as JSON)."""
    import importlib
    import json

    target, sep, text = item.partition("=")
    module_name, colon, name = target.partition(":")
    if not sep or not colon:
        raise SystemExit(f"--constant takes MODULE:NAME=VALUE, got {item!r}")
    module = importlib.import_module(module_name)
    if not hasattr(module, name):
        raise SystemExit(f"--constant {item!r}: {module_name} has no {name}")
    setattr(module, name, json.loads(text))
    print(f"constant {module_name}:{name} = {text}")


def main() -> int:
    from uasnav.perturbation import CONDITIONS, epoch_name
    from uasnav.vision.realism import RealismConfig, iter_synthetic_rows
    from uasnav.vision.threads import set_threads
    from uasnav.world import load_world

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--world", required=True)
    parser.add_argument("--conditions", default="autumn-noon-clear", help="comma-separated base conditions")
    parser.add_argument("--epochs", default="2", help="comma-separated epochs (years)")
    parser.add_argument("--frames", type=int, default=16)
    parser.add_argument(
        "--tile-px",
        type=int,
        nargs="+",
        default=None,
        help="W H [W H ...]: one or more tile sizes, measured on the same renders (default: the world's)",
    )
    parser.add_argument(
        "--synthetic-gsd",
        type=float,
        default=None,
        help="metres per pixel of tiles and frames (default: the world's)",
    )
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--matchers", default="sift,xfeat")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a model parameter for every variant, e.g. season.leaf_litter_cover=0.8 (calibration runs)",
    )
    parser.add_argument(
        "--image",
        dest="image_overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a field of the flights' image effects (their drone camera), e.g. blur_px=0.9",
    )
    parser.add_argument(
        "--constant",
        dest="constants",
        action="append",
        default=[],
        metavar="MODULE:NAME=VALUE",
        help="a module constant of the renderer for this run, e.g. uasnav.world.procedural.render:AMBIENT=0.6 "
        "(probes of what the epoch model does not expose; the value parsed as JSON)",
    )
    args = parser.parse_args()
    for item in args.constants:
        patch_constant(item)
    set_threads(1)
    world = load_world(args.world)
    matchers = args.matchers.split(",")
    bases = args.conditions.split(",")
    epochs = [int(n) for n in args.epochs.split(",")]
    if args.tile_px is not None and len(args.tile_px) % 2:
        raise SystemExit(f"--tile-px takes W H pairs; got {args.tile_px}")
    sizes: list[tuple[int, int] | None] = (
        [(args.tile_px[k], args.tile_px[k + 1]) for k in range(0, len(args.tile_px), 2)]
        if args.tile_px
        else [None]
    )
    print(
        f"world {world.root}, {args.frames} frames, tiles {args.tile_px or 'the world'}s; "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    print(
        "| variant | condition | tiles | "
        + " | ".join(f"{m} ratio (median inliers)" for m in matchers)
        + " | s |"
    )
    print("|---|---|---|" + "---|" * len(matchers) + "---|")
    for name in args.variants.split(","):
        start = time.perf_counter()
        model, layout, change, years_override = variant(world, name)
        model = with_overrides(model, args.overrides)
        cells = [(b, years_override if years_override is not None else n) for b in bases for n in epochs]
        flights = {}
        for base, years in cells:
            cond = epoch_name(base, years)
            p = change(CONDITIONS[cond]) if base != "reference" else CONDITIONS[cond]
            if (
                args.image_overrides
                and base != "reference"
                and name not in ("no-drone-camera", "no-acquisition", "flight-orthophoto")
            ):
                import json

                p = p.replaced(
                    image=p.image.replaced(
                        **{
                            k: json.loads(v)
                            for k, _, v in (item.partition("=") for item in args.image_overrides)
                        }
                    )
                )
            flights[cond] = p.replaced(name=cond)
        adapter = VariantWorld(world, model, layout=layout, flight=flights)
        for size in sizes:
            config = RealismConfig(
                matchers=tuple(matchers),
                conditions=tuple(dict.fromkeys(b for b, _ in cells)),
                epochs=tuple(dict.fromkeys(n for _, n in cells)),
                frames=args.frames,
                tile_px=size,
                synthetic_gsd_m=args.synthetic_gsd,
                recogniser="none",
            )
            rows: dict[tuple[str, str, int], Any] = {}
            for r in iter_synthetic_rows(adapter, config):
                rows[(r.matcher, r.condition, r.gap_years)] = r
            for base, years in cells:
                if (matchers[0], base, years) not in rows:
                    continue
                cellstr = [
                    f"{rows[(m, base, years)].ratio:.4f} ({rows[(m, base, years)].median_inliers:.0f})"
                    for m in matchers
                ]
                tiles = f"{size[0]} x {size[1]}" if size else "the world's"
                print(
                    f"| {name} | {epoch_name(base, years)} | {tiles} | "
                    + " | ".join(cellstr)
                    + f" | {time.perf_counter() - start:.0f} |",
                    flush=True,
                )
    print(f"load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
