"""The cost of a decision, preset against preset, on the same frames in the same process.

On a shared machine absolute milliseconds move with the load; two presets timed interleaved,
frame by frame, on the same frames, give a ratio that travels. Prints per condition and preset the
median and p90 of one decision (``LandmarkRecognizer.evaluate``: the frame's preparation and the
candidates the navigator asks, the fallback included), the frames accepted, and each preset's
median over the first's.

    python benchmarks/decision_latency.py --world WORLD --conditions summer-noon-clear,winter-snow-noon-clear+2y \
        --presets dense-thresholds,dense [--samples 12] [--repeats 2] [--threads 1]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def main() -> None:
    from uasnav.vision.bench import BenchConfig, draw_samples, source_from_world
    from uasnav.vision.bench.scoring import _priors
    from uasnav.vision.recognizer import LandmarkRecognizer, preset
    from uasnav.vision.threads import set_threads
    from uasnav.world import load_world

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--world", required=True)
    parser.add_argument("--conditions", default="summer-noon-clear,winter-snow-noon-clear+2y")
    parser.add_argument("--presets", default="dense-thresholds,dense", help="the first is the baseline")
    parser.add_argument("--samples", type=int, default=12)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    set_threads(args.threads)
    world = load_world(args.world)
    names = args.presets.split(",")
    recognizers = {name: LandmarkRecognizer.from_world(world, preset(name)) for name in names}
    priors = BenchConfig(compass=True, altimeter=True)
    print(
        f"load average {os.getloadavg()[0]:.2f}; {args.threads} thread(s); {args.samples} frames x {args.repeats}"
    )
    for condition in args.conditions.split(","):
        source = source_from_world(world, [condition])
        samples = draw_samples(
            source.grid, condition, args.samples, np.random.default_rng(args.seed), heading_free=False
        )
        mosaic = source.flight_mosaic(condition)
        rng = np.random.default_rng(args.seed + 1)
        frames = [
            source.frame(s.east_m, s.north_m, s.heading_ned_rad, s.scale, condition, mosaic, rng)
            for s in samples
        ]
        times: dict[str, list[float]] = {name: [] for name in names}
        accepted = dict.fromkeys(names, 0)
        for repeat in range(args.repeats):
            for sample, frame in zip(samples, frames, strict=True):
                heading, gsd_m = _priors(priors, sample, source.tile_gsd_m)
                for name, recognizer in recognizers.items():
                    start = time.perf_counter()
                    evaluation = recognizer.evaluate(
                        frame, list(sample.candidates), heading_ned_rad=heading, gsd_m=gsd_m
                    )
                    times[name].append(time.perf_counter() - start)
                    accepted[name] += repeat == 0 and evaluation.recognition is not None
        base = float(np.median(times[names[0]]))
        for name in names:
            median = float(np.median(times[name]))
            print(
                f"{condition:28s} {name:18s} median {1e3 * median:6.0f} ms  p90 {1e3 * np.quantile(times[name], 0.9):6.0f} ms  "
                f"accepted {accepted[name]:3d}/{len(samples)}  x{median / base:.2f}"
            )
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
