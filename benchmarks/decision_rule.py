"""Wrong-place frames accepted by the calibrated decision, at any tile size: the decision-rule
test's trials (``tests/vision/test_decision_rule.py``, the same block, conditions and drawing) on a
block built for ``--tile-px`` tiles at 0.15 m/px, landmarks 1/2.4 of a tile apart.

Every trial is a frame well inside a landmark's cell asked about that landmark's eight neighbours
without it, so any accepted answer is a wrong place. Prints, per preset, the count accepted, the
posteriors of those answers and what they would be at stricter acceptance levels, and the
conditions they fell in.

    python benchmarks/decision_rule.py --tile-px 256 192 --trials 480 --seed 11 --presets dense,sift
"""

from __future__ import annotations

import argparse
import collections
import sys
import tempfile
import time
from pathlib import Path

TESTS = Path(__file__).resolve().parent.parent / "tests" / "vision"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tile-px", type=int, nargs=2, default=(320, 240), metavar=("W", "H"))
    parser.add_argument("--trials", type=int, default=480)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--presets", default="dense,sift")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    if min(args.tile_px) < 64 or args.trials < 1:
        parser.error(
            f"--tile-px {args.tile_px} / --trials {args.trials}: give at least 64 px a side and 1 trial"
        )
    sys.path.insert(0, str(TESTS))  # the test's own trial drawing and block builder
    import test_decision_rule as rule
    from vision_synthetic import build_drone_scale_block

    from uasnav.signals import signal_exit_code, stop_on_signals
    from uasnav.vision.recognizer import LandmarkRecognizer, preset
    from uasnav.vision.threads import set_threads

    set_threads(args.threads)
    size = (int(args.tile_px[0]), int(args.tile_px[1]))
    with tempfile.TemporaryDirectory(prefix="decision-rule-") as folder, stop_on_signals() as stop:
        world = build_drone_scale_block(
            Path(folder), name="decision-rule", seed=5, rows=5, cols=5, margin_m=30.0, match_size_px=size
        )
        trials = rule.draw_trials(world, args.trials, args.seed)
        frames = rule.flat_frames(world, trials, args.seed)
        gsd = rule._flat_gsd(world, trials)
        print(
            f"{args.trials} flat trials, seed {args.seed}, {size[0]} x {size[1]} px tiles over "
            f"{world.tile_spec.match_footprint_m[0]:.1f} x {world.tile_spec.match_footprint_m[1]:.1f} m, "
            f"landmarks {world.grid.spacing_east_m:.1f} x {world.grid.spacing_north_m:.1f} m apart"
        )
        for name in (p.strip() for p in args.presets.split(",") if p.strip()):
            recognizer = LandmarkRecognizer.from_world(world, preset(name).replaced(decision="calibrated"))
            start = time.perf_counter()
            posteriors: list[float] = []
            conditions: collections.Counter[str] = collections.Counter()
            done = 0
            for trial, frame, frame_gsd in zip(trials, frames, gsd, strict=True):
                if stop.is_set():
                    break
                recognition = recognizer.recognise(
                    frame, trial.candidates, heading_ned_rad=trial.heading_ned_rad, gsd_m=frame_gsd
                )
                done += 1
                if recognition is not None:
                    posteriors.append(recognition.posterior)
                    conditions[trial.condition] += 1
            stricter = {level: sum(p >= level for p in posteriors) for level in (0.98, 0.99, 0.995)}
            print(
                f"{name:8s} {len(posteriors)} of {done} wrong-place frames accepted "
                f"({100.0 * len(posteriors) / max(done, 1):.2f} %), posteriors "
                f"{', '.join(f'{p:.3f}' for p in sorted(posteriors)) or '-'}; at p >= "
                + ", ".join(f"{level}: {count}" for level, count in stricter.items())
                + f"; conditions {dict(conditions) or '-'}; {time.perf_counter() - start:.0f} s",
                flush=True,
            )
            if stop.is_set():
                print(f"stopped by {stop.signal_name}: the figures above are of the trials done")
                return signal_exit_code(stop.signal_name) or 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
