"""Regenerate the perturbation gallery of the procedural residential block.

Writes ``docs/images/gallery/*.png`` (the same 100 m x 75 m corner of the block in every
ground condition), ``docs/images/residential-block.png`` (the whole block) and
``docs/gallery.md``. Only the ground half of each condition is rendered here: image-space
effects (haze, rain, sensor noise) are applied per camera frame by the simulator.

    python docs/make_gallery.py            # default world (seed 0), about a minute on 2 cores
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np
from PIL import Image
from tqdm import tqdm

from uasnav.perturbation import CONDITIONS, SEASONS, TIMES_OF_DAY
from uasnav.world.procedural import LayoutSpec, generate_layout, render_ground
from uasnav.world.sun import sun_position

SITE = {"latitude_deg": 40.0, "longitude_deg": -83.0}  # Columbus, Ohio: the paper's area
CROP_M = (70.0, 180.0, 100.0, 75.0)  # x east, y south of the north-west corner; width, height


def _save_png(image_rgb: np.ndarray, path: Path, width_px: int, colours: int | None) -> None:
    h, w = image_rgb.shape[:2]
    small = cv2.resize(image_rgb, (width_px, round(h * width_px / w)), interpolation=cv2.INTER_AREA)
    picture = Image.fromarray(small)
    if colours:
        # An adaptive palette keeps the gallery small; the eye does not see the difference.
        picture = picture.quantize(
            colors=colours, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.FLOYDSTEINBERG
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    picture.save(path, optimize=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--docs", type=Path, default=Path(__file__).resolve().parent)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tile-width-px", type=int, default=600)
    args = parser.parse_args()
    docs: Path = args.docs
    spec = LayoutSpec(seed=args.seed)
    started = time.monotonic()
    layout = generate_layout(spec)
    g = spec.gsd_m
    x0, y0, w, h = (round(v / g) for v in CROP_M)
    names = ["reference"]
    names += [f"{season}-{time_of_day}-clear" for season in SEASONS for time_of_day in TIMES_OF_DAY]
    names += ["summer-noon-clouds", "autumn-noon-wet"]
    rows = []
    for name in tqdm(names, desc="conditions", unit="cond"):
        ground = CONDITIONS[name].ground
        image = render_ground(layout, ground, **SITE)
        if name == "reference":
            _save_png(image, docs / "images" / "residential-block.png", 1200, 256)
        if name in ("summer-noon-clouds", "winter-snow-noon-clear", "autumn-morning-clear"):
            _save_png(image, docs / "images" / "gallery" / f"block-{name}.png", 600, 256)
        _save_png(
            image[y0 : y0 + h, x0 : x0 + w],
            docs / "images" / "gallery" / f"{name}.png",
            args.tile_width_px,
            256,
        )
        sun = sun_position(ground.sun, **SITE)
        rows.append((name, ground, sun))
    elapsed = time.monotonic() - started
    lines = [
        "# Gallery: the procedural residential block in every ground condition",
        "",
        "The default world is generated, not photographed: a 400 m x 300 m suburban block (plus a",
        "60 m margin) at 0.1 m/px, deterministic from a seed (`uasnav.world.procedural`). One",
        "layout, many appearances: every picture below is the *same* layout, seed "
        f"{args.seed}, the same {CROP_M[2]:.0f} m x {CROP_M[3]:.0f} m corner",
        f"(x {CROP_M[0]:.0f}-{CROP_M[0] + CROP_M[2]:.0f} m east, y {CROP_M[1]:.0f}-{CROP_M[1] + CROP_M[3]:.0f} m"
        " south of the north-west corner), rendered for a ground condition of",
        "`uasnav.perturbation.CONDITIONS` at 40.0 deg N (Columbus, Ohio). Flight conditions differ",
        'from the reference ("satellite") epoch by a year of change: cars moved, a few houses',
        "built or demolished, trees grown. Image-space effects (haze, rain, sensor noise) are",
        "applied per camera frame and are not shown here.",
        "",
        "![the whole block](images/residential-block.png)",
        "",
        "*The whole block, reference condition (summer noon, 2024).*",
        "",
        "| cloud shadows (cover 0.4) | winter, snow, noon | autumn morning |",
        "|---|---|---|",
        "| ![](images/gallery/block-summer-noon-clouds.png) | ![](images/gallery/block-winter-snow-noon-clear.png) "
        "| ![](images/gallery/block-autumn-morning-clear.png) |",
        "",
        "Change over time: compare `reference` (the satellite epoch) with `summer-noon-clear` (a",
        "flight a year later, same season and sun): cars have moved, houses were built or",
        "demolished (bare construction sites), crowns grew by 0.4 m; lawn grain differs per date.",
        "",
        "| condition | season | sun elevation / azimuth | clouds | wet | picture |",
        "|---|---|---|---|---|---|",
    ]
    for name, ground, sun in rows:
        lines.append(
            f"| `{name}` | {ground.season} | {sun.elevation_deg:.0f} deg / {sun.azimuth_deg:.0f} deg | "
            f"{ground.cloud_cover:.1f} | {ground.wetness:.1f} | ![{name}](images/gallery/{name}.png) |"
        )
    lines += [
        "",
        "Regenerate with `python docs/make_gallery.py` "
        f"(this run: {elapsed:.0f} s for {len(names)} full-block renders on this machine).",
        "",
    ]
    (docs / "gallery.md").write_text("\n".join(lines), encoding="utf-8")


if __name__ == "__main__":
    main()
