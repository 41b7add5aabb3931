"""Build the default world for all its conditions; print wall time, peak memory and per-step times.

    python benchmarks/world_build.py                      # residential-block, all its conditions
    python benchmarks/world_build.py --conditions reference,summer-noon-clear --keep /tmp/world

Peak memory is the process's maximum resident set (``ru_maxrss``), which counts numpy/OpenCV
buffers that ``tracemalloc`` cannot see. Also prints the on-disk size, the time to load a world
mosaic and the cost of one ``Mosaic.view`` (a 640x480 nadir view, used per frame by the vision
benchmark and the policy environment).
"""

from __future__ import annotations

import argparse
import math
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path


def _dir_size_mb(path: Path) -> float:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) / 1e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--preset", default="residential-block")
    parser.add_argument("--conditions", default=None, help="comma-separated subset (default: the preset's)")
    parser.add_argument("--keep", type=Path, default=None, help="build here and keep the folder")
    parser.add_argument("--views", type=int, default=200, help="Mosaic.view calls to time")
    args = parser.parse_args(argv)

    from uasnav.config import validate_mapping
    from uasnav.world.builder import build_world
    from uasnav.world.folder import load_world
    from uasnav.world.spec import WorldSpec, preset_data

    data = preset_data(args.preset)
    if args.conditions:
        data["conditions"] = [c.strip() for c in args.conditions.split(",")]
    spec = validate_mapping(WorldSpec, data, source=f"preset {args.preset!r}")
    out = args.keep or Path(tempfile.mkdtemp(prefix="uasnav-world-bench-")) / "world"
    rss_before_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    start = time.perf_counter()
    cpu_start = time.process_time()
    try:
        build_world(spec, out, overwrite=True)
        wall_s = time.perf_counter() - start
        cpu_s = time.process_time() - cpu_start
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        world = load_world(out)
        timings = world.manifest.build_timings_s
        n_mosaics = len({c.mosaic for c in world.manifest.conditions})
        w, h = world.manifest.mosaic_size_px
        print(
            f"world {spec.name}: {len(spec.conditions)} conditions, {n_mosaics} ground mosaics of {w}x{h} px "
            f"({w * h / 1e6:.1f} MP) at {world.gsd_m:g} m/px, {world.grid.size} landmarks"
        )
        print(f"build wall time       {wall_s:8.2f} s   (CPU {cpu_s:.2f} s)")
        print(f"peak resident memory  {peak_mb:8.0f} MB  (before build {rss_before_mb:.0f} MB)")
        print(f"folder size on disk   {_dir_size_mb(out):8.1f} MB")
        for step, seconds in timings.items():
            if step != "total":
                per = (
                    f"  ({seconds / n_mosaics:.2f} s per mosaic)"
                    if step in ("render", "resample", "write_mosaics")
                    else ""
                )
                print(f"  {step:<20}{seconds:8.2f} s{per}")

        t = time.perf_counter()
        world.clear_cache()
        mosaic = world.mosaic(spec.conditions[-1])
        load_s = time.perf_counter() - t
        print(f"load one mosaic       {load_s * 1e3:8.1f} ms")
        mosaic.view(0.0, 0.0)  # builds the area-averaged level once
        t = time.perf_counter()
        for i in range(args.views):
            heading = 2 * math.pi * i / args.views
            mosaic.view(10.0 * math.cos(heading), 10.0 * math.sin(heading), heading_ned_rad=heading)
        view_ms = (time.perf_counter() - t) / max(1, args.views) * 1e3
        print(f"Mosaic.view 640x480   {view_ms:8.2f} ms per view (96 m x 72 m, rotated, area-averaged)")
    finally:
        if args.keep is None:
            shutil.rmtree(out.parent, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
