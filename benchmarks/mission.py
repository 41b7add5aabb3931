"""Mission benchmark: lockstep speed, and SITL success against the simulator's speed factor.

Prints, in one run:

* lockstep: simulated mission time, wall time, and their ratio (the real-time factor);
* sitl at ``--speed 1``: success, final error, path ratio;
* sitl at increasing speed factors (``--speeds``): the highest one at which the mission still
  succeeds (the agent's recognition latency is what limits it: at x8 a 0.1 s match is 0.8 s of
  flight).

Default: a 3 x 3 block (start and goal at opposite corners, 4 steps) so that the whole benchmark
takes a few minutes on 2 cores; ``--full`` flies the catalog's ``residential-block`` (18 steps).

``--scenes flat,3d`` flies the lockstep mission once per scene in the same run (flat: the
``warp`` renderer; 3d: houses, trees and cars as geometry, EGL) and prints the 3D / flat ratio of
the real-time factors (issue 14's aim: 3D >= 3 x real time). The 3D scene is baked before the
timed run (a one-off cost, cached), so the figures are the flight's.

    python benchmarks/mission.py [--full] [--speeds 1,2,4,8] [--backend sift] [--scenes flat,3d] [--out DIR]
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import time
from pathlib import Path

SMALL_OVERRIDES = [
    "world_overrides={area_width_m: 120.0, area_height_m: 90.0, grid: {rows: 3, cols: 3}}",
    "start=r2c0",
    "goal=r0c2",
    "policy.kind=oracle",
    "time_limit_s=400",
]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="fly the full residential-block mission")
    parser.add_argument("--speeds", default="1,2,4,8", help="SITL speed factors to try, ascending")
    parser.add_argument("--backend", default="sift", help="vision preset")
    parser.add_argument("--candidates", choices=("neighbours", "path"), default="neighbours")
    parser.add_argument(
        "--frame-rate", type=float, default=5.0, help="frames the navigator processes per second"
    )
    parser.add_argument(
        "--renderer", default="auto", help="camera renderer (auto: warp in lockstep, egl in sitl)"
    )
    parser.add_argument(
        "--profile", type=Path, default=None, help="write a cProfile of the lockstep run here"
    )
    parser.add_argument("--out", type=Path, default=None, help="keep the results folders here")
    parser.add_argument("--skip-sitl", action="store_true")
    parser.add_argument(
        "--scenes", default="flat", help="lockstep scenes to fly in this run (flat, 3d), compared as a ratio"
    )
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)

    from uasnav.missions.runner import run_mission
    from uasnav.missions.spec import resolve_mission

    overrides = [] if args.full else list(SMALL_OVERRIDES)
    overrides += [
        f"vision.preset={args.backend}",
        f"vision.candidates={args.candidates}",
        f"vision.frame_rate_hz={args.frame_rate}",
        f"sim.renderer={args.renderer}",
    ]
    out = args.out or Path(tempfile.mkdtemp(prefix="uasnav-bench-"))
    label = "residential-block (10x10, 18 steps)" if args.full else "3x3 block (4 steps)"
    print(
        f"mission benchmark: {label}, vision {args.backend}, candidates {args.candidates}, "
        f"{args.frame_rate:g} frames/s; results under {out}"
    )

    factors: dict[str, float] = {}
    for scene in [name.strip() for name in args.scenes.split(",") if name.strip()]:
        spec = resolve_mission("residential-block", [*overrides, f"sim.scene={scene}"])
        if scene != "flat":
            _bake_scene(spec)
        started = time.perf_counter()
        cpu_started = time.process_time()
        run_dir = out / f"lockstep-{scene}"
        if args.profile is not None:
            import cProfile

            profiler = cProfile.Profile()
            result = profiler.runcall(run_mission, spec, run_dir, mode="lockstep", progress=False)
            profiler.dump_stats(str(args.profile.with_suffix(f".{scene}{args.profile.suffix}")))
        else:
            result = run_mission(spec, run_dir, mode="lockstep", progress=False)
        wall_s = time.perf_counter() - started
        # CPU time as well: on a shared machine the wall clock measures the other tenants too.
        cpu_s = time.process_time() - cpu_started
        sim_s = result.mission_time_s or float("nan")
        factors[scene] = sim_s / result.wall_time_s
        print(
            f"lockstep {scene} ({result.extra.get('scene', '?')} scene): {'success' if result.success else 'FAILED'}; "
            f"mission {sim_s:.1f} s simulated in {result.wall_time_s:.1f} s wall ({wall_s:.1f} s incl. set-up) -> "
            f"{factors[scene]:.2f} x real time; final error {result.final_error_m or float('nan'):.2f} m; "
            f"path ratio {result.path_ratio or float('nan'):.3f}; "
            f"frame latency p50 {result.latency_s.get('p50') or float('nan'):.3f} s; load average {os.getloadavg()[0]:.2f}"
        )
        print(
            f"lockstep {scene}: {cpu_s:.1f} s of CPU (this process) -> {sim_s / cpu_s:.2f} x real time per CPU second"
        )
    if "flat" in factors and "3d" in factors:
        print(f"lockstep 3d / flat real-time factor: {factors['3d'] / factors['flat']:.2f} (same run)")
    if args.skip_sitl:
        return 0
    best = None
    for text in args.speeds.split(","):
        speed = float(text)
        sitl = resolve_mission("residential-block", [*overrides, f"sim.speed_factor={speed}"])
        result = run_mission(sitl, out / f"sitl-x{speed:g}", mode="sitl", progress=False)
        error = "n/a" if result.final_error_m is None else f"{result.final_error_m:.2f} m"
        print(
            f"sitl x{speed:g}: {'success' if result.success else 'FAILED'} ({result.reason}); "
            f"mission {result.mission_time_s or float('nan'):.1f} s (agent clock), wall {result.wall_time_s:.1f} s; final error {error}"
        )
        if not result.success:
            break
        best = speed
    print(f"sitl: highest speed factor that still succeeds: {'none' if best is None else f'x{best:g}'}")
    return 0


def _bake_scene(spec: object) -> None:
    """Build (or find cached) the mission's world and its 3D scene for the flight condition."""
    from uasnav.missions.plan import resolve_plan
    from uasnav.sim.world_scene import prepare_scene

    plan = resolve_plan(spec, progress=False)  # type: ignore[arg-type]
    started = time.perf_counter()
    prepared = prepare_scene(plan.world, plan.spec.condition_name, scene="3d", renderer="egl")
    cached = prepared.info.get("cached")
    print(
        f"3D scene of {plan.world.name} ({plan.spec.condition_name}): {prepared.triangle_count} triangles, "
        f"{'cached' if cached else f'built in {time.perf_counter() - started:.1f} s'}"
    )


if __name__ == "__main__":
    raise SystemExit(main())
