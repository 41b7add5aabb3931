"""What each kind of change contributes to the drone-scale gap: the realism ratios with each switched off.

For one flight condition (default ``autumn-noon-clear+2y``, the real pair's season and years)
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
* ``no-years``: the same condition with no years (epoch 0).

Each variant renders the map and the flight from the world's layout with its model (nothing is
written to the world), so a variant costs two ground renders and the matching.

    python benchmarks/realism_ablation.py --world WORLD [--condition autumn-noon-clear+2y]
        [--frames 16] [--tile-px 352 264] [--variants model,no-cars,...] [--matchers sift,xfeat]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from typing import Any

import numpy as np

VARIANTS = (
    "model",
    "no-cars",
    "no-clutter",
    "no-shadows",
    "no-foliage",
    "no-season",
    "no-acquisition",
    "no-years",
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


def variant(world: Any, name: str, condition: str) -> tuple[Any, Any, dict[str, Any], str]:
    """(model, layout or None, flight overrides, the condition measured) of a variant."""
    from uasnav.perturbation import CONDITIONS, ImageEffects, split_epoch
    from uasnav.world.procedural.epoch_model import DEFAULT_EPOCH_MODEL, SeasonModel
    from uasnav.world.procedural.layout import rasterize

    model = DEFAULT_EPOCH_MODEL
    flight = CONDITIONS[condition]
    layout = None
    measured = condition
    if name == "no-cars":
        model = model.replaced(day=model.day.replaced(cars_moved_fraction=0.0))
        flight = flight.replaced(ground=flight.ground.replaced(change=flight.ground.change.replaced(moved_cars_fraction=0.0)))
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
        flight = flight.replaced(ground=flight.ground.replaced(sun=CONDITIONS["reference"].ground.sun))
    elif name == "no-foliage":
        model = model.replaced(
            season=SeasonModel(
                lawn_dry_fraction={}, bare_patch_fraction=0.0, autumn_leaf_fraction=1.0, leaf_litter_cover=0.0
            )
        )
    elif name == "no-season":
        flight = flight.replaced(ground=flight.ground.replaced(season="summer"))
    elif name == "no-acquisition":
        model = model.replaced(
            basemap=model.basemap.replaced(lean_deg=0.0, mtf_m=0.0),
            acquisition=model.acquisition.replaced(misregistration_m=0.0, shift_m=0.0),
        )
        flight = flight.replaced(image=ImageEffects())
    elif name == "no-years":
        base_name, _ = split_epoch(condition)
        measured = base_name
        flight = CONDITIONS[base_name]
    elif name != "model":
        raise SystemExit(f"unknown variant {name!r}; choose from {', '.join(VARIANTS)}")
    return model, layout, {measured: flight.replaced(name=measured)}, measured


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


def main() -> int:
    from uasnav.perturbation import split_epoch
    from uasnav.vision.realism import RealismConfig, iter_synthetic_rows
    from uasnav.vision.threads import set_threads
    from uasnav.world import load_world

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", required=True)
    parser.add_argument("--condition", default="autumn-noon-clear+2y")
    parser.add_argument("--frames", type=int, default=16)
    parser.add_argument("--tile-px", type=int, nargs=2, default=None)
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
    args = parser.parse_args()
    set_threads(1)
    world = load_world(args.world)
    print(f"world {world.root}, condition {args.condition}, {args.frames} frames, tile {args.tile_px or 'the world'}s;"
          f" load average {os.getloadavg()[0]:.1f}")
    print("| variant | " + " | ".join(f"{m} ratio (median inliers)" for m in args.matchers.split(",")) + " | s |")
    print("|---|" + "---|" * len(args.matchers.split(",")) + "---|")
    for name in args.variants.split(","):
        start = time.perf_counter()
        model, layout, flight, measured = variant(world, name, args.condition)
        model = with_overrides(model, args.overrides)
        base, years = split_epoch(measured)
        adapter = VariantWorld(world, model, layout=layout, flight=flight)
        config = RealismConfig(
            matchers=tuple(args.matchers.split(",")),
            conditions=(base,),
            epochs=(years,),
            frames=args.frames,
            tile_px=tuple(args.tile_px) if args.tile_px else None,
        )
        # The condition's name with its epoch is what the bench looks up: the override answers it.
        adapter._flight = {measured: flight[measured]}
        rows = {r.matcher: r for r in iter_synthetic_rows(adapter, config) if r.condition == base}
        cells = [f"{rows[m].ratio:.4f} ({rows[m].median_inliers:.0f})" for m in args.matchers.split(",")]
        print(f"| {name} | " + " | ".join(cells) + f" | {time.perf_counter() - start:.0f} |", flush=True)
    print(f"load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
