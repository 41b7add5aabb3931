"""Threads for the recogniser by measurement: latency per decision for 1 and 2 threads each of
torch, OpenCV and BLAS, with the other core busy (as the simulator keeps it) and without.

Each setting runs in a fresh process (BLAS threads are fixed when numpy loads), on the same
seeded frames of real imagery (reference 2020, flights 2016), with compass and altimeter priors.
"Busy" starts one spinning process per core beyond the first (the simulator's share); it is
ended on exit, SIGINT or SIGTERM. Prints the median decision time per backend and setting, as a
ratio to 1 thread in the same load condition, and the load average.

    python benchmarks/vision_threads.py [--backends sift,dense,xfeat] [--samples 12]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
REFERENCE = DATA / "naip-two-dates" / "m_4709963_se_14_1_20200831.tif"
FLIGHT = DATA / "naip-two-dates" / "m_4709963_se_14_1_20160816.tif"

CHILD = """
import json, sys
import numpy as np
from uasnav.vision.bench import BenchConfig, run_benchmark, source_from_mosaics
backends, samples, threads, reference, flight = sys.argv[1].split(","), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5]
source = source_from_mosaics(reference, [flight], same_date=False)
config = BenchConfig(backends=tuple(backends), samples=samples, compass=True, altimeter=True,
                     relocalise_every=0, threads=threads, progress=False)
outcomes, metadata = run_benchmark(source, config)
result = {}
for b in backends:
    mine = [o for o in outcomes if o.backend == b]
    result[b] = {
        "decision_ms": 1e3 * float(np.median([o.extract_s + o.match_s for o in mine])),
        "extract_ms": 1e3 * float(np.median([o.extract_s for o in mine])),
        "match_ms": 1e3 * float(np.median([o.match_s for o in mine])),
        "top1": sum(o.decision_correct for o in mine) / len(mine),
    }
print(json.dumps({"result": result, "threads": metadata["threads"], "load": metadata["load_average_1min_at_end"]}))
"""


def _spin() -> None:  # pragma: no cover - runs in a child
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    while True:
        pass


def _run(backends: str, samples: int, threads: int) -> dict:
    env = dict(os.environ)
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[name] = str(threads)
    out = subprocess.run(
        [sys.executable, "-c", CHILD, backends, str(samples), str(threads), str(REFERENCE), str(FLIGHT)],
        capture_output=True,
        text=True,
        env=env,
        timeout=1800,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--backends", default="sift,dense,xfeat")
    parser.add_argument("--samples", type=int, default=12)
    parser.add_argument("--threads", default="1,2")
    args = parser.parse_args()
    if not (REFERENCE.is_file() and FLIGHT.is_file()):
        print(f"NAIP data not found under {DATA}", file=sys.stderr)
        return 2
    thread_counts = [int(t) for t in args.threads.split(",")]
    spinners: list[multiprocessing.Process] = []

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    rows = []
    try:
        for load in ("busy", "as-is"):
            if load == "busy":
                for _ in range(max(1, (os.cpu_count() or 2) - 1)):
                    process = multiprocessing.get_context("spawn").Process(target=_spin, daemon=True)
                    process.start()
                    spinners.append(process)
                time.sleep(1.0)
            for threads in thread_counts:
                measured = _run(args.backends, args.samples, threads)
                rows.append((load, threads, measured))
                print(f"{load:6s} threads {threads}: {json.dumps(measured)}", flush=True)
            for process in spinners:
                process.terminate()
                process.join(timeout=5)
            spinners.clear()
    except KeyboardInterrupt:
        print("interrupted; results so far above", file=sys.stderr)
    finally:
        for process in spinners:
            process.terminate()
            process.join(timeout=5)
    print(
        "\n| load | threads (torch/OpenCV/BLAS) | "
        + " | ".join(args.backends.split(","))
        + " | load average |"
    )
    print("|---|---|" + "---|" * len(args.backends.split(",")) + "---|")
    for load, threads, measured in rows:
        base = next(m for lo, t, m in rows if lo == load and t == thread_counts[0])
        cells = [
            f"{measured['result'][b]['decision_ms']:.0f} ms ({measured['result'][b]['decision_ms'] / base['result'][b]['decision_ms']:.2f}x)"
            for b in args.backends.split(",")
        ]
        print(f"| {load} | {threads} | " + " | ".join(cells) + f" | {measured['load']:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
