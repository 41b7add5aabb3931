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
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

#: result.json keys that measure the machine, not the flight.
TIMING_KEYS = frozenset({"wall_time_s", "latency_s", "started_utc"})


def _strip(value: Any, keys: frozenset[str]) -> Any:
    """``value`` without the given keys at any depth (key order kept)."""
    if isinstance(value, dict):
        return {k: _strip(v, keys) for k, v in value.items() if k not in keys}
    if isinstance(value, list):
        return [_strip(v, keys) for v in value]
    return value


def _same_json(before: Path, after: Path, keys: frozenset[str]) -> tuple[bool, str]:
    a = _strip(json.loads(before.read_text(encoding="utf-8")), keys)
    b = _strip(json.loads(after.read_text(encoding="utf-8")), keys)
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="pairs of results folders: BEFORE AFTER ...")
    args = parser.parse_args()
    if len(args.folders) % 2:
        parser.error(f"give pairs of folders (BEFORE AFTER), got {len(args.folders)}")
    pairs = list(zip(args.folders[::2], args.folders[1::2], strict=True))
    results = [compare(before, after) for before, after in pairs]
    print(f"{sum(results)}/{len(results)} runs identical")
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
