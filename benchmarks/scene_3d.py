"""The 3D scene's cost (issue 14): world build with meshes, triangle counts, lockstep speed flat vs 3D.

Prints, in one run:

1. the world build (the preset, into a temporary folder with ``--build``; else the cached one is
   used and only the 3D scene is timed) and the 3D scene build per condition, uncached:
   ground under the objects, meshes, bake; triangles and bodies; (aim: world + meshes < 60 s);
2. lockstep simulation with the camera over the block (takeoff, then a transit at cruise
   speed), flat against 3D with the same renderer, at 5 frames per simulated second (the
   lockstep missions render on demand at the vision rate, 5 Hz) and at 20 (the camera's
   default): real-time factor (aim >= 3x with 3D) and the camera's share of the wall time.

Figures are wall times on this machine; the load average is printed next to them.

    python benchmarks/scene_3d.py [--build] [--renderer egl] [--flight-s 30]
                                  [--conditions summer-noon-clear,winter-snow-noon-clear]
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any


def _load() -> str:
    return f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs"


def build_world(build: bool, preset: str, scratch: Path) -> tuple[Any, float | None]:
    from uasnav.world import build_world as build_folder
    from uasnav.world import load_preset, load_world
    from uasnav.world.cache import resolve_world

    if not build:
        return load_world(resolve_world(preset)), None
    out = scratch / preset
    t0 = time.perf_counter()
    world = load_world(build_folder(load_preset(preset), out))
    return world, time.perf_counter() - t0


def scene_build(world: Any, condition: str, crown: str) -> dict[str, Any]:
    from uasnav.sim.world_scene import prepare_scene
    from uasnav.world.procedural.meshes import MeshOptions

    with tempfile.TemporaryDirectory(prefix="uasnav-bench-scene-") as cache:
        world.clear_cache()  # the mosaic and layout are read as a fresh process would
        world._layout = None
        t0 = time.perf_counter()
        prepared = prepare_scene(
            world,
            condition,
            scene="3d",
            renderer="egl",
            mesh_options=MeshOptions(crown=crown),
            cache_root=cache,  # type: ignore[arg-type]
        )
        total = time.perf_counter() - t0
    return {"total_s": total, **prepared.info}


def lockstep_rtf(
    world: Any, condition: str, scene: str, renderer: str, flight_s: float, camera_rate_hz: float
) -> dict[str, float]:
    from uasnav.sim.simulator import SimConfig, Simulator

    config = SimConfig(
        renderer=renderer,  # type: ignore[arg-type]
        scene=scene,  # type: ignore[arg-type]
        condition=condition,
        mavlink=None,
        camera_rate_hz=camera_rate_hz,
        params={"MIS_TAKEOFF_ALT": 60.0},
        start_position_enu_m=(-150.0, -100.0, 0.0),
    )
    with Simulator(config, world=world) as sim:
        sim.commander.arm()
        sim.commander.takeoff()
        sim.advance(12.0)  # climb to 60 m (not timed: the camera sees a blurred lawn from low)
        lat, lon, _ = sim.georef.geodetic_from_enu((150.0, 100.0, 0.0))
        sim.commander.reposition(float(lat), float(lon), math.nan)
        frames0 = sim.frames_rendered
        start = time.perf_counter()
        render_s = 0.0
        steps = round(flight_s * sim.config.control_rate_hz)
        for _ in range(steps):
            before = sim.frames_rendered
            t0 = time.perf_counter()
            sim.step()
            if sim.frames_rendered != before:
                render_s += time.perf_counter() - t0
        wall = time.perf_counter() - start
        frames = sim.frames_rendered - frames0
    return {"rtf": flight_s / wall, "frames": float(frames), "camera_share": render_s / wall, "wall_s": wall}


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--preset", default="residential-block")
    parser.add_argument("--build", action="store_true", help="time a fresh world build first")
    parser.add_argument("--renderer", default="egl")
    parser.add_argument("--flight-s", type=float, default=30.0)
    parser.add_argument("--conditions", default="summer-noon-clear,winter-snow-noon-clear")
    parser.add_argument("--crown", default="mesh", choices=["mesh", "cap"])
    parser.add_argument(
        "--camera-rates",
        default="5,20",
        help="frames per simulated second (5: the lockstep missions' vision rate; 20: the camera default)",
    )
    args = parser.parse_args()
    print(f"uasnav 3D scene cost ({_load()} at start)")
    with tempfile.TemporaryDirectory(prefix="uasnav-bench-world-") as scratch:
        world, world_s = build_world(args.build, args.preset, Path(scratch))
        if world_s is not None:
            print(f"1. world build ({args.preset}, all conditions): {world_s:.1f} s  [{_load()}]")
        else:
            print(f"1. world: {world.root} (cached; --build times a fresh build)")
        for condition in args.conditions.split(","):
            info = scene_build(world, condition, args.crown)
            counts = info.get("counts", {})
            steps = ", ".join(f"{k} {v:.1f} s" for k, v in info.get("steps_s", {}).items())
            print(
                f"   3D scene {condition}: {info['total_s']:.1f} s ({steps}); {info.get('object_triangles', 0)} "
                f"object triangles in {info.get('object_bodies', 0)} bodies; {counts.get('buildings', 0)} buildings "
                f"({counts.get('roof_parts', 0)} roof parts), {counts.get('trees', 0)} trees, {counts.get('cars', 0)} cars"
            )
            if world_s is not None:
                print(f"   world + 3D scene of {condition}: {world_s + info['total_s']:.1f} s (aim < 60 s)")
        print(f"   [{_load()}]")
        condition = args.conditions.split(",")[0]
        for rate in (float(r) for r in args.camera_rates.split(",")):
            print(
                f"2. lockstep, camera {rate:g} Hz ({args.renderer}), {args.flight_s:g} s transit at 60 m, {condition}"
            )
            results = {}
            for scene in ("flat", "3d"):
                r = lockstep_rtf(world, condition, scene, args.renderer, args.flight_s, rate)
                results[scene] = r
                print(
                    f"   {scene:4s}: {r['rtf']:5.2f} x real time ({r['frames']:.0f} frames, camera "
                    f"{100 * r['camera_share']:.0f} % of the wall time)  [{_load()}]"
                )
            ratio = results["3d"]["rtf"] / results["flat"]["rtf"]
            print(f"   3D / flat real-time factor: {ratio:.2f} (aim: 3D >= 3x real time)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
