"""Compare the results folders of two lockstep runs: are they the same flight, timings aside?

A refactor that must not change behaviour is checked with it: record a lockstep mission before
the change, fly the same mission and seed after it, and compare.

* ``ground_truth.csv`` must be byte-identical;
* ``result.json`` must be identical (values and key order) apart from the timing keys
  (``wall_time_s``, ``latency_s``, ``started_utc``);
* ``navigation.json`` must be identical apart from each recognition's ``latency_s``;
* ``camera.mp4`` is reported (byte-identical or not; the encoder is deterministic here).

Prints one line per file and exits 1 when a required file differs::

    python benchmarks/mission_identity.py BEFORE_DIR AFTER_DIR [BEFORE_DIR AFTER_DIR ...]
    python benchmarks/mission_identity.py --base main [--full] [--out DIR]

``--base REV`` does the whole check: it flies the standard lockstep missions (a 3 x 3 block with
a fixed seed, the same with a link loss, with a blank camera in snow and haze, and with an
8-action DCQN; ``--full`` adds the default world) once with the source tree of ``REV``
(``git archive`` into a temporary folder, first on ``PYTHONPATH``) and once with the working
tree, then compares each pair. Worlds and policies come from ``$UASNAV_CACHE`` as usual.
Conditions with sensor noise are left out on purpose: before ``SimConfig.render_on_demand``
the lockstep simulator rendered one unused frame at its first step, which drew one frame of
camera noise, so noisy frames differ by that one draw (identical otherwise).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from source_tree import extracted_src, strip_keys

SMALL = [
    "world_overrides={area_width_m: 120.0, area_height_m: 90.0, grid: {rows: 3, cols: 3}}",
    "start=r2c0",
    "goal=r0c2",
    "policy.kind=oracle",
    "time_limit_s=400",
]
#: name -> mission overrides of residential-block (lockstep)
RUNS = {
    "small": [*SMALL, "seed=3"],
    "small-linkloss": [*SMALL, "faults.link_loss_at_s=40", "seed=1"],
    "small-blank": [*SMALL, "faults.blank_camera_at_s=30", "condition=winter-snow-evening-haze"],
    "small-dcqn8": [*SMALL, "policy.kind=dcqn", "policy.actions=8", "seed=4"],
}
FULL_RUNS = {"default": ["seed=0"]}

#: result.json keys that measure the machine, not the flight.
TIMING_KEYS = frozenset({"wall_time_s", "latency_s", "started_utc"})


def _same_json(before: Path, after: Path, keys: frozenset[str]) -> tuple[bool, str]:
    a = strip_keys(json.loads(before.read_text(encoding="utf-8")), keys)
    b = strip_keys(json.loads(after.read_text(encoding="utf-8")), keys)
    # json.dumps keeps the key order, so a reordered document counts as different.
    if json.dumps(a) == json.dumps(b):
        return True, "identical" + (f" (ignoring {', '.join(sorted(keys))})" if keys else "")
    differing = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k)) if isinstance(a, dict) else []
    return False, f"differs in {differing or 'key order'}"


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def compare(before: Path, after: Path) -> bool:
    """Print the comparison of two results folders; True when the required files agree."""
    ok = True
    print(f"{before} vs {after}")
    truth_a, truth_b = before / "ground_truth.csv", after / "ground_truth.csv"
    if truth_a.is_file() and truth_b.is_file():
        same = truth_a.read_bytes() == truth_b.read_bytes()
        rows = len(truth_a.read_text(encoding="utf-8").splitlines())
        print(
            f"  ground_truth.csv  {'byte-identical' if same else 'DIFFERENT'} ({rows} lines, {_digest(truth_b)})"
        )
        ok &= same
    else:
        print("  ground_truth.csv  MISSING")
        ok = False
    for name, keys in (
        ("result.json", TIMING_KEYS),
        ("navigation.json", frozenset({"latency_s"})),
    ):
        a, b = before / name, after / name
        if not (a.is_file() and b.is_file()):
            print(f"  {name:17s} MISSING")
            ok = False
            continue
        same, detail = _same_json(a, b, keys)
        print(f"  {name:17s} {detail if same else 'DIFFERENT: ' + detail}")
        ok &= same
    video_a, video_b = before / "camera.mp4", after / "camera.mp4"
    if video_a.is_file() and video_b.is_file():
        same = video_a.read_bytes() == video_b.read_bytes()
        print(f"  camera.mp4        {'byte-identical' if same else 'differs (not required)'}")
    return ok


def _fly(name: str, overrides: list[str], out: Path, python_path: str | None) -> None:
    env = dict(os.environ)
    if python_path is not None:
        env["PYTHONPATH"] = python_path + os.pathsep + env.get("PYTHONPATH", "")
    command = [
        sys.executable,
        "-m",
        "uasnav.cli",
        "mission",
        "run",
        "residential-block",
        "--mode",
        "lockstep",
    ]
    command += ["--no-progress", "--out", str(out)]
    for override in overrides:
        command += ["--set", override]
    started = time.monotonic()
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=3600, check=False)
    status = done.stdout.strip().splitlines()[0] if done.stdout.strip() else done.stderr.strip()[-200:]
    print(f"  {name:16s} {time.monotonic() - started:6.1f} s  {status}", flush=True)


def _fly_both(base: str, runs: dict[str, list[str]], out: Path) -> list[tuple[Path, Path]]:
    with extracted_src(base) as src:
        print(f"flying {len(runs)} lockstep missions with {base} (before) and the working tree (after)")
        for name, overrides in runs.items():
            _fly(f"{name} before", overrides, out / "before" / name, str(src))
            _fly(f"{name} after", overrides, out / "after" / name, None)
    return [(out / "before" / name, out / "after" / name) for name in runs]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="*", type=Path, help="pairs of results folders: BEFORE AFTER ...")
    parser.add_argument("--base", default=None, help="git revision to fly as 'before' (then compare)")
    parser.add_argument("--full", action="store_true", help="with --base: also the default world (minutes)")
    parser.add_argument("--out", type=Path, default=None, help="with --base: keep the results folders here")
    args = parser.parse_args()
    if args.base is not None:
        runs = {**RUNS, **(FULL_RUNS if args.full else {})}
        out = args.out or Path(tempfile.mkdtemp(prefix="uasnav-identity-"))
        pairs = _fly_both(args.base, runs, out)
    else:
        if not args.folders or len(args.folders) % 2:
            parser.error(
                f"give pairs of folders (BEFORE AFTER), or --base REV; got {len(args.folders)} folders"
            )
        pairs = list(zip(args.folders[::2], args.folders[1::2], strict=True))
    results = [compare(before, after) for before, after in pairs]
    print(f"{sum(results)}/{len(results)} runs identical")
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
