"""The cost of a decision, preset against preset, on the same frames in the same process.

On a shared machine absolute milliseconds move with the load; two presets timed interleaved,
frame by frame, on the same frames, give a ratio that travels. Prints per condition and preset the
median and p90 of one decision (``LandmarkRecognizer.evaluate``: the frame's preparation and the
candidates the navigator asks, the fallback included), the frames accepted, and each preset's
median over the first's; and the CPU time of the same decisions (``time.thread_time``: with
``--threads 1`` what the decision costs on an idle core, whatever the machine's load). Last, over
every condition together, each preset's p50 / p90 and the decisions where a ``dense`` preset fell
back to its features (the dense evidence decided nothing): how many, and what they cost.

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
    pooled: dict[str, list[tuple[float, float, bool]]] = {name: [] for name in names}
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
        cpu_times: dict[str, list[float]] = {name: [] for name in names}
        accepted = dict.fromkeys(names, 0)
        for repeat in range(args.repeats):
            for sample, frame in zip(samples, frames, strict=True):
                heading, gsd_m = _priors(priors, sample, source.tile_gsd_m)
                for name, recognizer in recognizers.items():
                    start, start_cpu = time.perf_counter(), time.thread_time()
                    # LandmarkRecognizer.evaluate's body, keeping the prepared frame: its
                    # fallback entry says whether the features were tried after the dense evidence.
                    prepared, _ = recognizer.prepare(frame, heading_ned_rad=heading, gsd_m=gsd_m)
                    recognition = None
                    if prepared is not None:
                        recognition = recognizer.verify_with_evidence(prepared, list(sample.candidates))[0]
                    wall, cpu = time.perf_counter() - start, time.thread_time() - start_cpu
                    times[name].append(wall)
                    cpu_times[name].append(cpu)
                    pooled[name].append((wall, cpu, prepared is not None and "features" in prepared.fallback))
                    accepted[name] += repeat == 0 and recognition is not None
        base = float(np.median(times[names[0]]))
        for name in names:
            median = float(np.median(times[name]))
            print(
                f"{condition:28s} {name:18s} median {1e3 * median:6.0f} ms  p90 {1e3 * np.quantile(times[name], 0.9):6.0f} ms  "
                f"accepted {accepted[name]:3d}/{len(samples)}  x{median / base:.2f}  "
                f"cpu median {1e3 * np.median(cpu_times[name]):5.0f} ms  p90 {1e3 * np.quantile(cpu_times[name], 0.9):5.0f} ms"
            )
    print("every condition together (wall / cpu ms):")
    for name in names:
        wall_s, cpu_s, fell_back = (np.array(column) for column in zip(*pooled[name], strict=True))
        line = (
            f"  {name:18s} {len(wall_s):4d} decisions  p50 {1e3 * np.median(wall_s):5.0f} / {1e3 * np.median(cpu_s):4.0f}  "
            f"p90 {1e3 * np.quantile(wall_s, 0.9):5.0f} / {1e3 * np.quantile(cpu_s, 0.9):4.0f}  "
            f"max {1e3 * wall_s.max():5.0f} / {1e3 * cpu_s.max():4.0f}"
        )
        if fell_back.any():
            line += (
                f"  fell back to features {int(fell_back.sum())} ({100 * fell_back.mean():.1f} %): cpu p50 "
                f"{1e3 * np.median(cpu_s[fell_back]):4.0f}, others {1e3 * np.median(cpu_s[~fell_back]):4.0f}"
            )
        print(line)
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
