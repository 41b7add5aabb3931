"""Do epochs and the realism bench give the same bytes as another revision? (a refactor's check)

    python benchmarks/epoch_realism_identity.py --base main     # main (before) vs the working tree
    python benchmarks/epoch_realism_identity.py                 # HEAD vs the working tree
    python benchmarks/epoch_realism_identity.py --record OUT.json   # one side only

Each side runs in its own process (the base's ``src/`` from ``git archive``, first on
``PYTHONPATH``) and records:

* the sha256 of epoch mosaics of a 120 m x 90 m block (seed 7): ``reference`` at epochs 0, 4 and
  10, and ``summer-noon-haze+4y``, ``autumn-morning-clear+2y``, ``winter-snow-evening-clear+10y``
  (``render_ground``: the epoch's content, textures and acquisition);
* the sha256 of the ``repr`` of ``epoch_objects`` of a 240 m x 200 m block (seed 3) at 1, 2, 5
  and 10 years (every lot event, tree, car and street patch);
* ``uasnav bench realism`` on a tiny world built for the side (3 x 3 landmarks, 320 x 240 px
  tiles): SIFT (and XFeat where the learned extra is installed), ``reference`` and
  ``summer-noon-haze`` at epochs 0, 2, 4 and 10, 6 frames each; with the shared NAIP dates
  (2020, 2016, 2010; all pairs) when they are present: ``result.json`` with its timing, load
  and path keys taken out, ``rows.csv`` and ``table.md``; then the sha256 of the world's
  on-demand mosaics of ``reference+4y`` and ``reference+10y``.

Prints one line per item and exits 1 when a required item differs (the plot is reported only).
Nothing is timed; the run takes a few minutes on 2 loaded cores.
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
from typing import Any

from source_tree import extracted_src, strip_keys

SITE = {"latitude_deg": 40.0, "longitude_deg": -83.0}
MOSAIC_CONDITIONS = (
    "reference",
    "reference+4y",
    "reference+10y",
    "summer-noon-haze+4y",
    "autumn-morning-clear+2y",
    "winter-snow-evening-clear+10y",
)
OBJECT_YEARS = (1, 2, 5, 10)
SHARED_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
NAIP = (
    SHARED_DATA / "naip-two-dates" / "m_4709963_se_14_1_20200831.tif",
    SHARED_DATA / "naip-two-dates" / "m_4709963_se_14_1_20160816.tif",
    SHARED_DATA / "naip-more-dates" / "m_4709963_se_14_1_20100629.tif",
)
#: result.json metadata that measures the machine or names a temporary folder, not the result.
MACHINE_KEYS = frozenset(
    {"wall_time_s", "load_average_1min_at_start", "load_average_1min_at_end", "cpus", "world"}
)
TINY_WORLD = {
    "name": "tiny-identity",
    "seed": 2,
    "area_width_m": 60.0,
    "area_height_m": 45.0,
    "margin_m": 24.0,
    "gsd_m": 0.1,
    "grid": {"rows": 3, "cols": 3, "spacing_east_m": 20.0, "spacing_north_m": 15.0},
    "tiles": {
        "raw_size_px": [640, 360],
        "raw_footprint_m": [64.0, 36.0],
        "match_size_px": [320, 240],
        "match_footprint_m": [48.0, 36.0],
    },
    "conditions": ["reference"],
}


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def record() -> dict[str, Any]:
    """Everything one side produces (see the module docstring)."""
    import numpy as np

    import uasnav
    from uasnav.config import validate_mapping
    from uasnav.perturbation import CONDITIONS
    from uasnav.vision.features import learned_backends_available
    from uasnav.vision.realism import RealismConfig, run_realism
    from uasnav.world import build_world, load_world
    from uasnav.world.procedural import LayoutSpec, generate_layout, render_ground
    from uasnav.world.procedural.epochs import epoch_objects
    from uasnav.world.spec import WorldSpec

    out: dict[str, Any] = {"uasnav": str(Path(uasnav.__file__).parent)}
    layout = generate_layout(LayoutSpec(width_m=120.0, height_m=90.0, seed=7))
    out["mosaics"] = {
        name: _sha(np.ascontiguousarray(render_ground(layout, CONDITIONS[name].ground, **SITE)).tobytes())
        for name in MOSAIC_CONDITIONS
    }
    spec = LayoutSpec(width_m=240.0, height_m=200.0, gsd_m=0.25, seed=3)
    base = generate_layout(spec).objects
    out["objects"] = {str(n): _sha(repr(epoch_objects(spec, base, n)).encode()) for n in OBJECT_YEARS}
    with tempfile.TemporaryDirectory(prefix="uasnav-identity-") as scratch:
        world_spec = validate_mapping(WorldSpec, TINY_WORLD, source="identity world")
        world = load_world(build_world(world_spec, Path(scratch) / "world", workers=1))
        real = [str(p) for p in NAIP] if all(p.is_file() for p in NAIP) else []
        config = RealismConfig(
            matchers=("sift", "xfeat") if learned_backends_available() else ("sift",),
            conditions=("reference", "summer-noon-haze"),
            epochs=(0, 2, 4, 10),
            frames=6,
            real_frames=6,
            all_pairs=True,
        )
        bench = Path(scratch) / "bench"
        run_realism(config, bench, world=world, real_paths=real)
        result = json.loads((bench / "result.json").read_text(encoding="utf-8"))
        out["realism"] = {
            "real_dates": len(real),
            "result.json": strip_keys(result, MACHINE_KEYS),
            "rows.csv": _sha((bench / "rows.csv").read_bytes()),
            "table.md": _sha((bench / "table.md").read_bytes()),
            "ratio_vs_gap.png": _sha((bench / "ratio_vs_gap.png").read_bytes()),
        }
        out["world_mosaics"] = {
            name: _sha(np.ascontiguousarray(world.mosaic(name).image_rgb).tobytes())
            for name in ("reference+4y", "reference+10y")
        }
    return out


def _record_with(path: Path, python_path: Path | None) -> dict[str, Any]:
    env = dict(os.environ)
    if python_path is not None:
        env["PYTHONPATH"] = str(python_path) + os.pathsep + env.get("PYTHONPATH", "")
    started = time.monotonic()
    subprocess.run([sys.executable, __file__, "--record", str(path)], env=env, check=True, timeout=3600)
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    print(f"  recorded with {data['uasnav']} in {time.monotonic() - started:.0f} s", flush=True)
    return data


def compare(before: dict[str, Any], after: dict[str, Any]) -> bool:
    """Print the comparison; True when every required item agrees."""
    ok = True

    def line(label: str, same: bool, required: bool = True) -> None:
        nonlocal ok
        verdict = "identical" if same else ("DIFFERENT" if required else "differs (not required)")
        print(f"  {label:<52} {verdict}")
        ok &= same or not required

    for group in ("mosaics", "objects", "world_mosaics"):
        for key in before[group]:
            line(f"{group} {key}", before[group][key] == after[group].get(key))
    a, b = before["realism"], after["realism"]
    rows = a["result.json"]["rows"]
    print(f"  realism: {len(rows)} rows, {a['real_dates']} real dates")
    for key in ("rows", "verdicts", "real_summary", "real_trend", "metadata"):
        same = json.dumps(a["result.json"].get(key)) == json.dumps(b["result.json"].get(key))
        line(f"result.json {key}" + (" (timings, load, paths aside)" if key == "metadata" else ""), same)
    line("result.json whole (key order too)", json.dumps(a["result.json"]) == json.dumps(b["result.json"]))
    for key in ("rows.csv", "table.md"):
        line(key, a[key] == b[key])
    line("ratio_vs_gap.png", a["ratio_vs_gap.png"] == b["ratio_vs_gap.png"], required=False)
    return ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="HEAD", help="git revision recorded as 'before' (default HEAD)")
    parser.add_argument("--record", type=Path, default=None, help="record this side only, into a JSON file")
    args = parser.parse_args()
    os.environ.setdefault("UASNAV_WORLD_WORKERS", "1")
    if args.record is not None:
        args.record.write_text(json.dumps(record(), indent=1), encoding="utf-8")
        return 0
    with tempfile.TemporaryDirectory(prefix="uasnav-identity-") as scratch, extracted_src(args.base) as src:
        print(f"{args.base} (before) vs the working tree (after)")
        before = _record_with(Path(scratch) / "before.json", src)
        after = _record_with(Path(scratch) / "after.json", None)
    same = compare(before, after)
    print("identical" if same else "DIFFERENT")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
