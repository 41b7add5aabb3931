"""Map, flight and 3D-camera views of the same places, side by side (docs/realism.md, "Drone scale").

For a few landmarks of a world: the map's tile (the summer orthophoto, ``reference``), the
flat flight frame of a condition (default ``autumn-noon-clear+2y``: the real drone pair's
season and years) with its drone camera's effects, and the same pose from the simulator's 3D
camera; and, for comparison, the flight with no years and the map's season (``summer-noon-clear``).
Writes ``docs/images/realism/drone/<landmark>.jpg`` (small JPEGs: 320 x 240 per view).

    python docs/make_realism_images.py --world WORLD [--condition autumn-noon-clear+2y]
        [--landmarks r4c5,r5c1,r8c3] [--renderer auto]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

OUT = Path(__file__).parent / "images" / "realism" / "drone"
VIEW_PX = (320, 240)


def _label(image_rgb: np.ndarray, text: str) -> np.ndarray:
    out = np.ascontiguousarray(image_rgb.copy())
    cv2.rectangle(out, (0, 0), (out.shape[1], 18), (0, 0, 0), -1)
    cv2.putText(out, text, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def main() -> int:
    from uasnav.image_effects import apply_image_effects
    from uasnav.sim.world_scene import SceneRenderer
    from uasnav.world import load_world

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--world", required=True)
    parser.add_argument("--condition", default="autumn-noon-clear+2y")
    parser.add_argument("--same-season", default="summer-noon-clear")
    parser.add_argument("--landmarks", default="r4c5,r5c1,r8c3")
    parser.add_argument("--renderer", default="auto")
    args = parser.parse_args()
    world = load_world(args.world)
    OUT.mkdir(parents=True, exist_ok=True)
    landmarks = [world.grid.landmark(name) for name in args.landmarks.split(",")]
    footprint = tuple(world.tile_spec.match_footprint_m)
    size = tuple(world.tile_spec.match_size_px)
    rng = np.random.default_rng(0)
    flat: dict[str, list[np.ndarray]] = {}
    for name in (args.condition, args.same_season):
        mosaic = world.mosaic(name)
        effects = world.resolve_condition(name).image
        flat[name] = []
        for lm in landmarks:
            rgb = mosaic.view(lm.center_east_m, lm.center_north_m, footprint_m=footprint, size_px=size)
            bgr = apply_image_effects(np.ascontiguousarray(rgb[..., ::-1]), effects, rng, order="bgr")
            flat[name].append(np.ascontiguousarray(bgr[..., ::-1]))
    with SceneRenderer(world, args.condition, scene="3d", renderer=args.renderer, seed=0) as views:
        three_d = [
            np.ascontiguousarray(views.view(lm.center_east_m, lm.center_north_m)[..., ::-1])
            for lm in landmarks
        ]
    for k, lm in enumerate(landmarks):
        row = [
            _label(np.asarray(world.landmark_tile(lm)), "map: summer orthophoto (reference)"),
            _label(flat[args.same_season][k], f"flight flat: {args.same_season}"),
            _label(flat[args.condition][k], f"flight flat: {args.condition}"),
            _label(three_d[k], f"flight 3D camera: {args.condition}"),
        ]
        small = [cv2.resize(v, VIEW_PX, interpolation=cv2.INTER_AREA) for v in row]
        image = np.concatenate(small, axis=1)
        path = OUT / f"{lm.id}.jpg"
        cv2.imwrite(str(path), image[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 82])
        print(f"wrote {path} ({path.stat().st_size // 1024} KB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
