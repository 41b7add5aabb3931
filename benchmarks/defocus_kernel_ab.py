"""The defocus kernel's cost in the frame-rate image effects: the 2.5-sigma cut against OpenCV's default.

Interleaves ``apply_image_effects`` on one condition (default ``summer-noon-sensor``, blur 1.5 px)
with the kernel of :func:`uasnav.image_effects.stages.defocus_kernel_px` and with OpenCV's own
choice (4 sigma for float images), on one OpenCV thread, and prints both medians and their ratio.
The ratio is the figure to quote: both sides share the machine's load in the same run.

    python benchmarks/defocus_kernel_ab.py [--condition summer-noon-sensor] [--frames 300]
"""

from __future__ import annotations

import argparse
import os
import time

import cv2
import numpy as np

import uasnav.image_effects.frame_rate as frame_rate
from uasnav.perturbation import CONDITIONS


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--condition", default="summer-noon-sensor")
    parser.add_argument("--frames", type=int, default=300)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    effects = CONDITIONS[args.condition].image
    rng = np.random.default_rng(0)
    image = (np.random.default_rng(1).random((480, 640, 3)) * 255).astype(np.uint8)
    kernels = {"2.5-sigma cut": frame_rate.defocus_kernel_px, "opencv default": lambda sigma_px: 0}
    times_s: dict[str, list[float]] = {name: [] for name in kernels}
    try:
        for i in range(args.frames):
            order = list(kernels.items()) if i % 2 else list(reversed(kernels.items()))
            for name, kernel in order:
                frame_rate.defocus_kernel_px = kernel  # type: ignore[assignment]
                start = time.perf_counter()
                frame_rate.apply_image_effects(image, effects, rng)
                times_s[name].append(time.perf_counter() - start)
    finally:
        frame_rate.defocus_kernel_px = kernels["2.5-sigma cut"]  # type: ignore[assignment]
    warm = slice(min(20, args.frames // 2), None)
    for name, values in times_s.items():
        print(f"{name:15s} median {1e3 * np.median(values[warm]):6.2f} ms   min {1e3 * min(values):6.2f} ms")
    ratio = np.median(times_s["2.5-sigma cut"][warm]) / np.median(times_s["opencv default"][warm])
    print(f"2.5-sigma cut / opencv default: x{ratio:.2f}   load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
