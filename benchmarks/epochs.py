"""What an epoch costs: rendering a ground N years later on demand, and reading it back from the cache.

    python benchmarks/epochs.py                        # default world, epochs 2 and 10
    python benchmarks/epochs.py --world WORLD --epochs 4

Builds (or takes) a world with the reference only, then for each epoch times, in this process:
the epoch's layout (content change, rasterised), its rendering under the epoch's acquisition
(sun, lean, misregistration, camera response), and ``World.mosaic`` of the epoch cold (render +
cache write + read back) and warm (a fresh ``World`` reading the cache). The baseline measured in
the same run is the render of a flight condition of today's world (``summer-noon-clear``, same
layout): epoch figures are also printed as ratios to it. Peak resident memory (``ru_maxrss``) and
the load average are printed too: on a shared machine, wall time depends on the load.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path


def _timed(label: str, function, baseline_cpu_s: float | None = None):  # type: ignore[no-untyped-def]
    cpu, wall = time.process_time(), time.perf_counter()
    result = function()
    cpu_s, wall_s = time.process_time() - cpu, time.perf_counter() - wall
    ratio = f"  ({cpu_s / baseline_cpu_s:.2f} x the baseline render)" if baseline_cpu_s else ""
    print(f"{label:<46} {cpu_s:6.2f} s CPU  {wall_s:6.2f} s wall{ratio}")
    return result, cpu_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", type=Path, default=None, help="an existing procedural world folder")
    parser.add_argument("--epochs", default="2,10")
    args = parser.parse_args()
    os.environ.setdefault("UASNAV_WORLD_WORKERS", "1")
    from uasnav.perturbation import CONDITIONS
    from uasnav.world import build_world, load_preset, load_world
    from uasnav.world.procedural import render_ground
    from uasnav.world.procedural.epochs import epoch_layout

    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    scratch = None
    if args.world is None:
        scratch = Path(tempfile.mkdtemp(prefix="uasnav-epochs-"))
        spec = load_preset("residential-block").replaced(conditions=("reference",))
        _timed("build the default world (reference only)", lambda: build_world(spec, scratch / "w"))
        root = scratch / "w"
    else:
        root = args.world
    try:
        world = load_world(root)
        layout, _ = _timed("load the layout", world.layout)
        site = {"latitude_deg": world.georef.latitude_deg, "longitude_deg": world.georef.longitude_deg}
        flight = CONDITIONS["summer-noon-clear"].ground
        render_ground(layout, flight, **site)  # warm the flight epoch's layout and caches
        _, baseline = _timed(
            "baseline: render summer-noon-clear (warm)", lambda: render_ground(layout, flight, **site)
        )
        for years in (int(n) for n in args.epochs.split(",")):
            name = f"summer-noon-clear+{years}y"
            changed = layout.changed(flight.change)
            _timed(f"{name}: epoch layout", lambda y=years, c=changed: epoch_layout(c, y), baseline)
            ground = CONDITIONS[name].ground
            _timed(
                f"{name}: render + acquisition", lambda g=ground: render_ground(layout, g, **site), baseline
            )
            shutil.rmtree(root / "cache" / "mosaics", ignore_errors=True)
            fresh = load_world(root)
            fresh._layout = layout  # the loaded layout: time the epoch, not the layout file
            _timed(
                f"{name}: World.mosaic cold (render, cache)", lambda w=fresh, n=name: w.mosaic(n), baseline
            )
            _timed(
                f"{name}: World.mosaic warm (read the cache)",
                lambda n=name: load_world(root).mosaic(n),
                baseline,
            )
        print(
            f"peak resident memory of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB"
        )
        print(f"load average at end: {os.getloadavg()[0]:.2f}")
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
