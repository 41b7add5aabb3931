"""Snow frames over the 3D scene against flat, on the landmarks where the 3D snow missions got lost.

The 3D noon sweep lost both snow cells (over r6c4 and r2c7, after r8c1 and r7c3 took long to
centre on). This probe renders 6 seeded offsets over those landmarks and 8 others of the
interior, and counts the frames `dense` (with the compass and altimeter priors, the landmark
and its 4 neighbours as candidates) recognises, with the peak ratios of the candidates whose
fix is within 3 m of the truth (the evidence the decision thresholds at 1.5).

Variants (each bakes its own 3D scene in a temporary cache):

* ``scene``: the 3D scene as it is; ``flat``: the flat mosaic (the same poses);
* ``trunks-only``: bare deciduous trees without their limbs (trunk only; an experiment).

The scene before version 3 (no lace under bare crowns) is this script over the source of commit
1f8f060: ``git worktree add /tmp/v2 1f8f060; PYTHONPATH=/tmp/v2/src python benchmarks/snow_3d_probe.py``.

    python benchmarks/snow_3d_probe.py [--variant scene|flat|trunks-only]
        [--condition winter-snow-noon-clear] [--no-answer-from-support]
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from typing import Any

import numpy as np

VIEW_ALTITUDE_M = 60.0  # the missions' cruise altitude

ROUTE_LANDMARKS = ("r6c4", "r2c7", "r6c5", "r8c1", "r7c3")


def _patch_trees() -> None:
    """Bare deciduous trees as trunks only (an experiment; see the module docstring): of the
    prisms ``meshes._add_tree`` draws for a bare tree, the first (the trunk) is kept."""
    import uasnav.world.procedural.meshes as meshes

    original_tree, original_prism = meshes._add_tree, meshes._prism

    def patched(tb: Any, tree: Any, seed: int, leaf_off: bool) -> None:
        if not (leaf_off and tree.species in meshes.DECIDUOUS):
            original_tree(tb, tree, seed, leaf_off)
            return
        drawn = 0

        def first_prism_only(*args: Any, **kwargs: Any) -> None:
            nonlocal drawn
            if drawn == 0:
                original_prism(*args, **kwargs)
            drawn += 1

        meshes._prism = first_prism_only
        try:
            original_tree(tb, tree, seed, leaf_off)
        finally:
            meshes._prism = original_prism

    meshes._add_tree = patched


def main() -> int:
    from uasnav.sim.camera import CameraConfig
    from uasnav.sim.world_scene import SceneRenderer
    from uasnav.vision.recognizer import LandmarkRecognizer, preset
    from uasnav.world import load_world
    from uasnav.world.cache import resolve_world

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--variant", choices=("scene", "flat", "trunks-only"), default="scene")
    parser.add_argument("--condition", default="winter-snow-noon-clear")
    parser.add_argument("--renderer", default="egl")
    parser.add_argument(
        "--no-answer-from-support",
        action="store_true",
        help="dense as before issue 14: a cell whose own tile is weak is refused (RecognizerConfig.answer_from_support)",
    )
    args = parser.parse_args()
    if args.variant == "trunks-only":
        _patch_trees()
    world = load_world(resolve_world("residential-block"))
    grid = world.grid
    gsd_m = CameraConfig().intrinsics.gsd_m(VIEW_ALTITUDE_M)
    config = preset("dense")
    if args.no_answer_from_support:
        config = config.replaced(answer_from_support=False)
    recognizer = LandmarkRecognizer.from_world(world, config)
    rng = np.random.default_rng(1)
    interior = [lm for lm in grid.landmarks if 0 < lm.row < grid.rows - 1 and 0 < lm.col < grid.cols - 1]
    ids = set(ROUTE_LANDMARKS) | {interior[int(i)].id for i in rng.choice(len(interior), 10, replace=False)}
    chosen = [lm for lm in grid.landmarks if lm.id in ids]
    offsets = [(float(rng.uniform(-8, 8)), float(rng.uniform(-6, 6))) for _ in range(6)]
    correct = total = wrong = 0
    per_landmark: dict[str, int] = {}
    ratios: list[float] = []
    scene = "flat" if args.variant == "flat" else "3d"
    with (
        tempfile.TemporaryDirectory() as cache,
        SceneRenderer(
            world, args.condition, scene=scene, renderer=args.renderer, seed=0, cache_root=cache
        ) as views,
    ):
        for lm in chosen:
            hits = 0
            for de, dn in offsets:
                frame = views.view(lm.center_east_m + de, lm.center_north_m + dn, altitude_m=VIEW_ALTITUDE_M)
                evaluation = recognizer.evaluate(
                    frame,
                    [lm.id, *(other.id for other in grid.neighbours(lm).values())],
                    heading_ned_rad=0.0,
                    gsd_m=gsd_m,
                )
                total += 1
                for match in evaluation.results:
                    if not math.isfinite(match.score):
                        continue
                    centre = grid.landmark(match.landmark_id)
                    error_m = math.hypot(
                        centre.center_east_m + match.offset_east_m - lm.center_east_m - de,
                        centre.center_north_m + match.offset_north_m - lm.center_north_m - dn,
                    )
                    if error_m < 3.0:
                        ratios.append(match.score)
                result = evaluation.recognition
                if result is not None and result.landmark_id == lm.id:
                    correct += 1
                    hits += 1
                elif result is not None:
                    wrong += 1
            per_landmark[lm.id] = hits
    print(
        f"{args.variant} {args.condition}: correct {correct} / {total}, wrong {wrong}; load {os.getloadavg()[0]:.1f}"
    )
    print("  per landmark (of 6):", " ".join(f"{k} {v}" for k, v in per_landmark.items()))
    if ratios:
        print(
            "  peak ratio of right-place candidates, 10/50/90 %:",
            np.percentile(ratios, [10, 50, 90]).round(2),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
