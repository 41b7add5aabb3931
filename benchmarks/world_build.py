"""Build the default world for all its conditions; print wall time, peak memory and per-step times.

    python benchmarks/world_build.py                      # residential-block, all its conditions
    python benchmarks/world_build.py --conditions reference,summer-noon-clear --keep /tmp/world

The build renders in forked worker processes (``--workers``, default up to 2). CPU time is this
process's plus its children's (``RUSAGE_CHILDREN``). Peak memory is printed two ways: the sum of
this process's and its largest child's maximum resident sets (``ru_maxrss``; an upper bound, as
pages the children share copy-on-write with the parent are counted twice), and the peak of the
sampled proportional set size (PSS, shared pages split between sharers) of the whole process tree,
read from ``/proc`` every 200 ms (the sampler's own CPU time is not counted): the machine memory the build really needs. The load average is
printed too: on a shared machine wall time depends on it. Also prints the on-disk size, the time to load a world
mosaic and the cost of one ``Mosaic.view`` (a 640x480 nadir view, used per frame by the vision
benchmark and the policy environment).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import resource
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any


class _PssSampler:
    """Samples the PSS (MB) of this process and all its descendants from /proc (Linux only)."""

    def __init__(self, interval_s: float = 0.2) -> None:
        self.interval_s = interval_s
        self.peak_mb = 0.0
        self.cpu_s = 0.0  # the sampler's own CPU time (reading smaps walks page tables), not the build's
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.available = Path("/proc/self/smaps_rollup").exists()

    def __enter__(self) -> _PssSampler:
        if self.available:
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self.available:
            self._thread.join(timeout=5.0)

    @staticmethod
    def _tree(pid: int) -> list[int]:
        pids, stack = [], [pid]
        while stack:
            current = stack.pop()
            pids.append(current)
            try:
                for task in Path(f"/proc/{current}/task").iterdir():
                    stack.extend(int(c) for c in (task / "children").read_text().split())
            except OSError:
                continue
        return pids

    def _run(self) -> None:
        while not self._stop.is_set():
            total_kb = 0
            for pid in self._tree(os.getpid()):
                try:
                    for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
                        if line.startswith("Pss:"):
                            total_kb += int(line.split()[1])
                            break
                except OSError:
                    continue
            self.peak_mb = max(self.peak_mb, total_kb / 1024)
            usage = resource.getrusage(resource.RUSAGE_THREAD)
            self.cpu_s = usage.ru_utime + usage.ru_stime
            self._stop.wait(self.interval_s)


class _BuildProfile(logging.Handler):
    """Catches the builder's per-part CPU times (a DEBUG record's ``uasnav_build_cpu_s``)."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.cpu_s: dict[str, Any] = {}

    def emit(self, record: logging.LogRecord) -> None:
        self.cpu_s.update(getattr(record, "uasnav_build_cpu_s", {}))


def _idle_wall_estimate_s(cpu: dict[str, Any]) -> float:
    """Wall time of the build's schedule on otherwise idle CPUs, from its parts' CPU times.

    Layout (serial), then the reference process on one CPU while this process makes the flight
    epoch on the other; then the flights go to the first free of ``workers`` CPUs, in order.
    """
    start = cpu.get("layout", 0.0)
    free = [start + cpu.get("reference", 0.0), start + cpu.get("epochs", 0.0)]
    free += [free[1]] * (int(cpu.get("workers", 2)) - 2)
    for task_s in cpu.get("flights", []):
        k = free.index(min(free))
        free[k] += task_s
    return max(free)


def _cpu_s() -> tuple[float, float]:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, children.ru_utime + children.ru_stime


def _dir_size_mb(path: Path) -> float:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) / 1e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--preset", default="residential-block")
    parser.add_argument("--conditions", default=None, help="comma-separated subset (default: the preset's)")
    parser.add_argument("--keep", type=Path, default=None, help="build here and keep the folder")
    parser.add_argument("--views", type=int, default=200, help="Mosaic.view calls to time")
    parser.add_argument("--workers", type=int, default=None, help="render processes (default: up to 2)")
    args = parser.parse_args(argv)

    from uasnav.config import validate_mapping
    from uasnav.world.builder import build_world
    from uasnav.world.folder import load_world
    from uasnav.world.spec import WorldSpec, preset_data

    data = preset_data(args.preset)
    if args.conditions:
        data["conditions"] = [c.strip() for c in args.conditions.split(",")]
    spec = validate_mapping(WorldSpec, data, source=f"preset {args.preset!r}")
    out = args.keep or Path(tempfile.mkdtemp(prefix="uasnav-world-bench-")) / "world"
    rss_before_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    load_before = os.getloadavg()
    profile = _BuildProfile()
    builder_logger = logging.getLogger("uasnav.world.builder")
    builder_logger.addHandler(profile)
    builder_logger.setLevel(logging.DEBUG)
    own0, children0 = _cpu_s()
    start = time.perf_counter()
    try:
        with _PssSampler() as sampler:
            build_world(spec, out, overwrite=True, workers=args.workers)
        wall_s = time.perf_counter() - start
        own1, children1 = _cpu_s()
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        child_peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        load_after = os.getloadavg()
        world = load_world(out)
        timings = world.manifest.build_timings_s
        n_mosaics = len({c.mosaic for c in world.manifest.conditions})
        w, h = world.manifest.mosaic_size_px
        print(
            f"world {spec.name}: {len(spec.conditions)} conditions, {n_mosaics} ground mosaics of {w}x{h} px "
            f"({w * h / 1e6:.1f} MP) at {world.gsd_m:g} m/px, {world.grid.size} landmarks"
        )
        cpu_own, cpu_children = own1 - own0 - sampler.cpu_s, children1 - children0
        print(f"build wall time       {wall_s:8.2f} s   on {len(os.sched_getaffinity(0))} CPUs")
        print(
            f"build CPU time        {cpu_own + cpu_children:8.2f} s   "
            f"(this process {cpu_own:.2f} s + workers {cpu_children:.2f} s, user + system)"
        )
        print(
            "load average          "
            + " ".join(f"{x:.2f}" for x in load_before)
            + " before, "
            + " ".join(f"{x:.2f}" for x in load_after)
            + " after (1, 5, 15 min)"
        )
        if profile.cpu_s:
            print(
                f"idle-machine estimate {_idle_wall_estimate_s(profile.cpu_s):8.2f} s   (the parallel schedule replayed "
                "with each part's measured CPU time; on a loaded machine CPU times are inflated, so this is conservative)"
            )
        if sampler.available:
            print(
                f"peak memory (PSS)     {sampler.peak_mb:8.0f} MB  (whole process tree, sampled every 200 ms; "
                f"sampler CPU {sampler.cpu_s:.2f} s not counted above)"
            )
        print(
            f"peak resident memory  {peak_mb + child_peak_mb:8.0f} MB  (upper bound: this process "
            f"{peak_mb:.0f} MB + largest child {child_peak_mb:.0f} MB; before build {rss_before_mb:.0f} MB)"
        )
        print(f"folder size on disk   {_dir_size_mb(out):8.1f} MB")
        for step, seconds in timings.items():
            if step != "total":
                per = (
                    f"  ({seconds / n_mosaics:.2f} s per mosaic)"
                    if step in ("render", "resample", "write_mosaics", "workers_cpu")
                    else ""
                )
                print(f"  {step:<20}{seconds:8.2f} s{per}")

        t = time.perf_counter()
        world.clear_cache()
        mosaic = world.mosaic(spec.conditions[-1])
        load_s = time.perf_counter() - t
        print(f"load one mosaic       {load_s * 1e3:8.1f} ms")
        mosaic.view(0.0, 0.0)  # builds the area-averaged level once
        t = time.perf_counter()
        for i in range(args.views):
            heading = 2 * math.pi * i / args.views
            mosaic.view(10.0 * math.cos(heading), 10.0 * math.sin(heading), heading_ned_rad=heading)
        view_ms = (time.perf_counter() - t) / max(1, args.views) * 1e3
        print(f"Mosaic.view 640x480   {view_ms:8.2f} ms per view (96 m x 72 m, rotated, area-averaged)")
    finally:
        if args.keep is None:
            shutil.rmtree(out.parent, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
