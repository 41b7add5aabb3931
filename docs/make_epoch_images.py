"""Before/after pictures of one lot of the default world at epochs 0, 4 and 10 (docs/world.md).

Writes ``docs/images/epochs/lot-<index>.png``: one row with the scene's change alone (rendered
under the reference's own acquisition) and one row as the epoch's acquisition images it (another
camera, sun, lean and misregistration), each at 0, 4 and 10 years; plus
``docs/images/epochs/block-<years>y.png``, a 100 m x 75 m corner of the block at each epoch.

    python docs/make_epoch_images.py            # default world (seed 0), about a minute on 2 cores
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from uasnav.perturbation import CONDITIONS
from uasnav.world.procedural import Layout, LayoutSpec, generate_layout, render_ground
from uasnav.world.procedural.epoch_model import DEFAULT_EPOCH_MODEL, EpochModel
from uasnav.world.procedural.epochs import epoch_objects, render_epoch

SITE = {"latitude_deg": 40.0, "longitude_deg": -83.02}
EPOCHS = (0, 4, 10)
CORNER_M = (70.0, 180.0, 100.0, 75.0)  # the gallery's corner: x east, y south; width, height
#: The reference's own acquisition: only the scene changes.
CONTENT_ONLY = DEFAULT_EPOCH_MODEL.replaced(
    acquisition=DEFAULT_EPOCH_MODEL.acquisition.replaced(
        acquisition_scale=0.0, blur_per_year_m=0.0, noise_per_year=0.0
    )
)


def _lot_changes(layout: Layout, years: int) -> dict[int, int]:
    """Per lot: how many of its buildings, pools and paved polygons differ ``years`` later."""
    later = epoch_objects(layout.spec, layout.objects, years)

    def items(objects: object, lot: int) -> set[str]:
        return {
            repr(o)
            for group in ("buildings", "pools", "paved")
            for o in getattr(objects, group)
            if getattr(o, "lot", -1) == lot
        }

    return {
        lot.index: len(items(layout.objects, lot.index) ^ items(later, lot.index))
        for lot in layout.objects.lots
        if not lot.vacant
    }


def _pick_lot(layout: Layout) -> int:
    """The lot, well inside the block, that changes most by year 10 and already by year 4."""
    width, height = layout.spec.width_m, layout.spec.height_m
    ten, four = _lot_changes(layout, 10), _lot_changes(layout, 4)
    inside = {
        lot.index
        for lot in layout.objects.lots
        if all(60.0 < x < width - 60.0 and 60.0 < y < height - 60.0 for x, y in lot.polygon_m)
    }
    return max(sorted(inside), key=lambda i: (min(four.get(i, 0), 3), ten.get(i, 0)))


def _crop(image: np.ndarray, layout: Layout, lot_index: int, margin_m: float = 7.0) -> np.ndarray:
    lot = next(lot for lot in layout.objects.lots if lot.index == lot_index)
    poly = np.asarray(lot.polygon_m)
    g = layout.gsd_m
    x0, y0 = (poly.min(axis=0) - margin_m) / g
    x1, y1 = (poly.max(axis=0) + margin_m) / g
    return image[max(0, int(y0)) : int(y1), max(0, int(x0)) : int(x1)]


def _save(image_rgb: np.ndarray, path: Path, width_px: int) -> None:
    h, w = image_rgb.shape[:2]
    small = cv2.resize(image_rgb, (width_px, round(h * width_px / w)), interpolation=cv2.INTER_AREA)
    path.parent.mkdir(parents=True, exist_ok=True)
    # An adaptive palette keeps the pictures small (as the gallery's); the eye does not see it.
    picture = Image.fromarray(small).quantize(
        colors=192, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.FLOYDSTEINBERG
    )
    picture.save(path, optimize=True)


def _render(layout: Layout, years: int, model: EpochModel) -> np.ndarray:
    ground = CONDITIONS[f"reference+{years}y"].ground
    if years == 0:
        return render_ground(layout, ground, **SITE)
    return render_epoch(layout, ground, model=model, **SITE)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--docs", type=Path, default=Path(__file__).resolve().parent)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    layout = generate_layout(LayoutSpec(seed=args.seed))
    lot = _pick_lot(layout)
    out = args.docs / "images" / "epochs"
    g = layout.gsd_m
    cx, cy, cw, ch = (round(v / g) for v in CORNER_M)
    rows = []
    for model in (CONTENT_ONLY, DEFAULT_EPOCH_MODEL):
        crops = []
        for years in EPOCHS:
            image = _render(layout, years, model)
            crops.append(_crop(image, layout, lot))
            if model is DEFAULT_EPOCH_MODEL:
                _save(image[cy : cy + ch, cx : cx + cw], out / f"block-{years}y.png", 480)
        height = min(c.shape[0] for c in crops)
        width = min(c.shape[1] for c in crops)
        gap = np.full((height, 8, 3), 255, np.uint8)
        row = [crops[0][:height, :width]]
        for crop in crops[1:]:
            row += [gap, crop[:height, :width]]
        rows.append(np.hstack(row))
    sheet = np.vstack([rows[0], np.full((8, rows[0].shape[1], 3), 255, np.uint8), rows[1]])
    _save(sheet, out / f"lot-{lot}.png", min(900, sheet.shape[1] * 2))
    print(f"lot {lot}: {out / f'lot-{lot}.png'}")


if __name__ == "__main__":
    main()
