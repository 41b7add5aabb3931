"""How much harder the 3D scene makes landmark recognition: flat against 3D frames, per preset and condition.

Standalone (phase 2 of issue 14 puts a 3D column into ``uasnav bench vision`` and the sweeps):
frames are rendered with :class:`uasnav.sim.world_scene.SceneRenderer` at seeded poses over
interior landmarks (offsets up to +-8 m east, +-6 m north, north-up as the navigator flies, and
the frame's metres per pixel from the altitude as its altimeter gives them),
with the condition's image effects, once from the flat and once from the 3D scene; the public
``uasnav.vision.recognizer.LandmarkRecognizer`` matches them against the world's (true-ortho)
reference tiles with the landmark and its 4 neighbours as candidates.

Prints per (preset, condition, scene): recognised correctly, wrong, no fix; median position
error of the correct fixes; ms per frame; and the 3D / flat ratio of correct fixes.

    python benchmarks/vision_3d.py [--presets dense,sift,orb] [--samples 12]
        [--conditions summer-noon-clear,autumn-evening-haze,winter-snow-noon-clear] [--renderer egl]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from typing import Any

import numpy as np

VIEW_ALTITUDE_M = 60.0  # the missions' cruise altitude


def candidates(grid: Any, landmark: Any) -> list[str]:
    """The landmark and its 4 neighbours, as the navigator asks over a landmark."""
    return [landmark.id, *(other.id for other in grid.neighbours(landmark).values())]


def main() -> int:
    from uasnav.sim.camera import CameraConfig
    from uasnav.sim.world_scene import SceneRenderer
    from uasnav.vision.recognizer import LandmarkRecognizer, preset
    from uasnav.world import load_world
    from uasnav.world.cache import resolve_world

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--world", default="residential-block")
    parser.add_argument("--presets", default="dense,sift,orb")
    parser.add_argument(
        "--conditions", default="summer-noon-clear,autumn-evening-haze,winter-snow-noon-clear"
    )
    parser.add_argument("--samples", type=int, default=12)
    parser.add_argument("--renderer", default="egl")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--no-altimeter",
        dest="altimeter",
        action="store_false",
        help="heading prior only (the frames' metres per pixel not given; dense needs them)",
    )
    args = parser.parse_args()
    gsd_m = CameraConfig().intrinsics.gsd_m(VIEW_ALTITUDE_M)
    world = load_world(resolve_world(args.world))
    grid = world.grid
    rng = np.random.default_rng(args.seed)
    interior = [lm for lm in grid.landmarks if 0 < lm.row < grid.rows - 1 and 0 < lm.col < grid.cols - 1]
    chosen = [
        interior[int(i)]
        for i in rng.choice(len(interior), size=min(args.samples, len(interior)), replace=False)
    ]
    offsets = [(float(rng.uniform(-8, 8)), float(rng.uniform(-6, 6))) for _ in chosen]
    print(f"{len(chosen)} samples per cell, world {world.name}; load average {os.getloadavg()[0]:.2f}")
    recognizers = {
        name: LandmarkRecognizer.from_world(world, preset(name)) for name in args.presets.split(",")
    }
    print(
        f"{'preset':8s} {'condition':28s} {'scene':5s} {'correct':>7s} {'wrong':>5s} {'none':>5s} {'err m':>6s} {'ms':>6s}"
    )
    for condition in args.conditions.split(","):
        frames: dict[str, list[Any]] = {}
        for scene in ("flat", "3d"):
            with SceneRenderer(
                world, condition, scene=scene, renderer=args.renderer, seed=args.seed
            ) as views:
                frames[scene] = [
                    views.view(lm.center_east_m + de, lm.center_north_m + dn, altitude_m=VIEW_ALTITUDE_M)
                    for lm, (de, dn) in zip(chosen, offsets, strict=True)
                ]
        for name, recognizer in recognizers.items():
            correct_by_scene = {}
            for scene in ("flat", "3d"):
                correct = wrong = none = 0
                errors, times = [], []
                for lm, (de, dn), frame in zip(chosen, offsets, frames[scene], strict=True):
                    t0 = time.perf_counter()
                    result = recognizer.recognise(
                        frame,
                        candidates(grid, lm),
                        heading_ned_rad=0.0,
                        gsd_m=gsd_m if args.altimeter else None,
                    )
                    times.append((time.perf_counter() - t0) * 1e3)
                    if result is None:
                        none += 1
                    elif result.landmark_id == lm.id:
                        correct += 1
                        errors.append(
                            float(np.hypot(result.best.offset_east_m - de, result.best.offset_north_m - dn))
                        )
                    else:
                        wrong += 1
                correct_by_scene[scene] = correct
                error = statistics.median(errors) if errors else float("nan")
                print(
                    f"{name:8s} {condition:28s} {scene:5s} {correct:7d} {wrong:5d} {none:5d} {error:6.2f} "
                    f"{statistics.median(times):6.0f}"
                )
            flat = max(correct_by_scene["flat"], 1)
            print(f"{'':8s} {'':28s} 3D/flat correct: {correct_by_scene['3d'] / flat:.2f}")
    print(f"load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
