"""The figures of docs/camera.md: the same pose in the flat and the 3D scene, whole frame, centre and edge.

    python benchmarks/scene_3d_figures.py [--out docs/images] [--renderer egl]
        [--condition summer-noon-clear] [--east 20] [--north -15] [--heading-deg 0]

Writes ``scene3d-frame.jpg`` (flat | 3D, 640x480 each), ``scene3d-zoom.jpg`` (2x crops of the frame
centre and of its top-right corner, flat above 3D) and ``scene3d-ortho.jpg`` (a landmark tile:
true ortho | perspective ortho with 10 deg of lean).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import cv2
import numpy as np


def main() -> int:
    from uasnav.sim import pybullet_scene
    from uasnav.sim.orthophoto import render_ortho_view
    from uasnav.sim.world_scene import SceneRenderer, load_scene, prepare_scene
    from uasnav.world import load_world
    from uasnav.world.cache import resolve_world

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", default="docs/images")
    parser.add_argument("--world", default="residential-block")
    parser.add_argument("--renderer", default="egl")
    parser.add_argument("--condition", default="summer-noon-clear")
    parser.add_argument("--east", type=float, default=20.0)
    parser.add_argument("--north", type=float, default=-15.0)
    parser.add_argument("--heading-deg", type=float, default=0.0)
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    world = load_world(resolve_world(args.world))
    frames = {}
    for scene in ("flat", "3d"):
        with SceneRenderer(
            world, args.condition, scene=scene, renderer=args.renderer, effects=False
        ) as views:
            frames[scene] = views.view(args.east, args.north, heading_ned_rad=math.radians(args.heading_deg))
    gap = np.full((480, 8, 3), 255, np.uint8)
    cv2.imwrite(
        str(out / "scene3d-frame.jpg"),
        np.concatenate([frames["flat"], gap, frames["3d"]], axis=1),
        [cv2.IMWRITE_JPEG_QUALITY, 88],
    )

    def crop(image: np.ndarray, x0: int, y0: int) -> np.ndarray:
        return cv2.resize(image[y0 : y0 + 120, x0 : x0 + 200], (400, 240), interpolation=cv2.INTER_NEAREST)

    rows = []
    for scene in ("flat", "3d"):
        rows.append(
            np.concatenate(
                [
                    crop(frames[scene], 220, 180),
                    np.full((240, 8, 3), 255, np.uint8),
                    crop(frames[scene], 440, 0),
                ],
                axis=1,
            )
        )
    zoom = np.concatenate([rows[0], np.full((8, rows[0].shape[1], 3), 255, np.uint8), rows[1]], axis=0)
    cv2.imwrite(str(out / "scene3d-zoom.jpg"), zoom, [cv2.IMWRITE_JPEG_QUALITY, 90])
    # A landmark-sized tile (48 m x 36 m at 0.1 m/px), true and perspective ortho.
    scene = pybullet_scene.connect(args.renderer)
    try:
        load_scene(scene, prepare_scene(world, None, scene="3d", renderer=scene.renderer), ground_meshes=True)
        bounds = (args.east - 24.0, args.north - 18.0, args.east + 24.0, args.north + 18.0)
        true = render_ortho_view(scene, bounds, 0.1, lean_deg=0.0)
        leaned = render_ortho_view(scene, bounds, 0.1, lean_deg=10.0, lean_azimuth_deg=135.0)
    finally:
        pybullet_scene.disconnect(scene)
    tiles = np.concatenate([true, np.full((true.shape[0], 8, 3), 255, np.uint8), leaned], axis=1)
    cv2.imwrite(str(out / "scene3d-ortho.jpg"), tiles[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 88])
    print(f"wrote scene3d-frame.jpg, scene3d-zoom.jpg, scene3d-ortho.jpg to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
