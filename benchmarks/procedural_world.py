"""Time and memory of the procedural residential block: one layout, every ground condition.

Prints wall and CPU seconds for ``generate_layout`` (default 520 m x 420 m at 0.1 m/px, i.e.
5200 x 4200 px) and for ``render_ground`` of each condition of ``uasnav.perturbation.CONDITIONS``
(the first flight condition includes rasterising the changed epoch, cached for the rest), and
the process's peak resident memory. No files are written (world IO is W1's
``benchmarks/world_build.py``).

    python benchmarks/procedural_world.py [--seed 0] [--conditions a,b,...]
"""

from __future__ import annotations

import argparse
import resource
import time

from uasnav.perturbation import CONDITIONS
from uasnav.world.procedural import LayoutSpec, generate_layout, render_ground


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--conditions", default="", help="comma-separated names (default: all)")
    args = parser.parse_args()
    names = [n for n in args.conditions.split(",") if n] or list(CONDITIONS)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    layout = generate_layout(LayoutSpec(seed=args.seed))
    wall1, cpu1 = time.perf_counter(), time.process_time()
    rows, cols = layout.shape
    print(
        f"generate_layout {cols}x{rows} px: wall {wall1 - wall0:.2f} s, cpu {cpu1 - cpu0:.2f} s, "
        f"{len(layout.objects.lots)} lots, {len(layout.houses)} houses, {len(layout.trees)} trees, {len(layout.cars)} cars"
    )
    render_wall = []
    for name in names:
        w0, c0 = time.perf_counter(), time.process_time()
        render_ground(layout, CONDITIONS[name].ground, latitude_deg=40.0, longitude_deg=-83.0)
        w1, c1 = time.perf_counter(), time.process_time()
        render_wall.append(w1 - w0)
        print(f"render_ground {name:28s} wall {w1 - w0:5.2f} s  cpu {c1 - c0:5.2f} s")
    total_wall, total_cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    print(f"renders: {len(names)}, median wall {sorted(render_wall)[len(render_wall) // 2]:.2f} s")
    print(f"total: wall {total_wall:.1f} s, cpu {total_cpu:.1f} s, peak RSS {_peak_rss_mib():.0f} MiB")


if __name__ == "__main__":
    main()
