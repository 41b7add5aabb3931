"""Trees (five species), street trees, park woods; canopy rasters and leaf-off branches.

Canopies are height fields: a deciduous crown is a dome over an irregular outline (a per-tree
Fourier series in the bearing) with clumps from a shared noise field; a spruce is a cone with a
star-shaped outline. Their slopes give the crown its sunlit and shaded sides and its lumpy look.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from uasnav.world.procedural.classes import DECIDUOUS, tree_material
from uasnav.world.procedural.geometry import bbox_px, pixel_grid
from uasnav.world.procedural.objects import Point, Street, Tree
from uasnav.world.procedural.roads import CURB_M

#: (species, weight, radius range m, height range m) for yard trees.
_YARD_SPECIES = (
    ("maple", 0.34, (2.8, 5.8), (8.0, 15.0)),
    ("oak", 0.18, (3.5, 7.5), (11.0, 19.0)),
    ("birch", 0.12, (1.8, 3.2), (7.0, 12.0)),
    ("ornamental", 0.14, (1.6, 3.0), (4.0, 7.0)),
    ("spruce", 0.22, (1.8, 3.4), (8.0, 16.0)),
)
_PARK_SPECIES = (
    ("maple", 0.3, (3.0, 6.5), (10.0, 17.0)),
    ("oak", 0.35, (4.0, 8.0), (12.0, 21.0)),
    ("birch", 0.1, (2.0, 3.5), (8.0, 13.0)),
    ("ornamental", 0.03, (1.6, 3.0), (4.0, 7.0)),
    ("spruce", 0.22, (2.0, 3.8), (9.0, 18.0)),
)


def make_tree(
    index: int, center: Point, rng: np.random.Generator, *, park: bool = False, species: str | None = None
) -> Tree:
    table = _PARK_SPECIES if park else _YARD_SPECIES
    weights = np.array([w for _, w, _, _ in table])
    row = table[int(rng.choice(len(table), p=weights / weights.sum()))]
    if species is not None:
        row = next(r for r in table if r[0] == species)
    name, _, radius_range, height_range = row
    size = float(rng.beta(2.0, 2.0))  # correlate radius and height: big trees are tall
    radius = radius_range[0] + size * (radius_range[1] - radius_range[0])
    height = height_range[0] + (0.7 * size + 0.3 * float(rng.random())) * (height_range[1] - height_range[0])
    base = height * (0.12 if name == "spruce" else float(rng.uniform(0.25, 0.4)))
    return Tree(
        index=index,
        center_m=(round(center[0], 3), round(center[1], 3)),
        radius_m=round(radius, 3),
        height_m=round(height, 3),
        crown_base_m=round(base, 3),
        species=name,
        variant=int(rng.integers(0, 3)),
    )


def street_trees(
    streets: tuple[Street, ...],
    avoid_m: list[Point],
    first_index: int,
    rng: np.random.Generator,
    bounds_m: tuple[float, float],
) -> list[Tree]:
    """Trees on the boulevards, clear of junctions and driveway aprons (``avoid_m``)."""
    trees: list[Tree] = []
    avoid = np.asarray(avoid_m, dtype=np.float64).reshape(-1, 2)
    others = [np.asarray(s.points_m) for s in streets]
    for i, street in enumerate(streets):
        if street.kind == "culdesac":
            continue
        pts = np.asarray(street.points_m)
        seg = np.hypot(*np.diff(pts, axis=0).T)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        offset = street.carriageway_m / 2.0 + CURB_M + 1.0
        species = "maple" if rng.random() < 0.6 else "oak"
        for side in (-1.0, 1.0):
            s = float(rng.uniform(2.0, 10.0))
            while s < arc[-1]:
                x = np.interp(s, arc, pts[:, 0])
                y = np.interp(s, arc, pts[:, 1])
                j = int(np.clip(np.searchsorted(arc, s), 1, len(arc) - 1))
                t = pts[j] - pts[j - 1]
                t /= max(float(np.hypot(*t)), 1e-9)
                p = np.array([x, y]) + np.array([-t[1], t[0]]) * side * offset
                s += float(rng.uniform(10.0, 16.0))
                if not (-5 < p[0] < bounds_m[0] + 5 and -5 < p[1] < bounds_m[1] + 5):
                    continue
                if rng.random() > 0.6:
                    continue
                if avoid.size and np.min(np.hypot(*(avoid - p).T)) < 4.5:
                    continue
                clear = True
                for k, other in enumerate(others):
                    if k != i and np.min(np.hypot(*(other - p).T)) < streets[k].carriageway_m / 2 + 7.0:
                        clear = False
                        break
                if clear:
                    tree = make_tree(
                        first_index + len(trees), (float(p[0]), float(p[1])), rng, species=species
                    )
                    trees.append(tree)
    return trees


def park_trees(
    free_mask: np.ndarray,
    mask_gsd_m: float,
    density_per_ha: float,
    first_index: int,
    rng: np.random.Generator,
) -> list[Tree]:
    """Clustered woods and scattered trees on land outside streets and lots (``free_mask``)."""
    if density_per_ha <= 0.0:
        return []
    rows, cols = free_mask.shape
    spacing_m = 100.0 / math.sqrt(density_per_ha * 2.5)  # candidates, thinned by clustering below
    xs = np.arange(spacing_m / 2, cols * mask_gsd_m, spacing_m)
    ys = np.arange(spacing_m / 2, rows * mask_gsd_m, spacing_m)
    gx, gy = np.meshgrid(xs, ys)
    gx = gx + rng.uniform(-0.45, 0.45, gx.shape) * spacing_m
    gy = gy + rng.uniform(-0.45, 0.45, gy.shape) * spacing_m
    # Clusters: a smooth field of ~60 m features decides where the woods are.
    small = rng.standard_normal(
        (max(2, int(rows * mask_gsd_m / 60) + 2), max(2, int(cols * mask_gsd_m / 60) + 2))
    ).astype(np.float32)
    cluster = cv2.resize(small, (cols, rows), interpolation=cv2.INTER_CUBIC)
    ci = np.clip((gy / mask_gsd_m).astype(int), 0, rows - 1)
    cj = np.clip((gx / mask_gsd_m).astype(int), 0, cols - 1)
    free = free_mask[ci, cj] > 0
    keep_p = np.clip(0.15 + 0.6 * cluster[ci, cj], 0.02, 0.95)
    keep = free & (rng.random(gx.shape) < keep_p)
    trees: list[Tree] = []
    for x, y in zip(gx[keep], gy[keep], strict=True):
        trees.append(make_tree(first_index + len(trees), (float(x), float(y)), rng, park=True))
    return trees


def rasterize_trees(
    trees: tuple[Tree, ...],
    canopy: np.ndarray,
    canopy_height_m: np.ndarray,
    canopy_detail: np.ndarray,
    clump: np.ndarray,
    gsd_m: float,
    seed: int,
) -> None:
    """Draw crowns in place: canopy material, height and int8 detail (normals: :func:`canopy_normals`).

    ``clump`` is int8 [H, W] noise (127 / 3 per std) of ~0.8 m features shared by all crowns.
    """
    shape = canopy.shape
    for tree in trees:
        rng = np.random.default_rng(np.random.SeedSequence([seed, 7, tree.index]))
        reach = tree.radius_m * 1.25
        bbox = bbox_px(np.array([tree.center_m]), gsd_m, shape, pad_m=reach)
        if bbox is None:
            continue
        r0, r1, c0, c1 = bbox
        x, y = pixel_grid(bbox, gsd_m)
        dx = x - np.float32(tree.center_m[0])
        dy = y - np.float32(tree.center_m[1])
        dist = np.sqrt(dx * dx + dy * dy)
        bearing = np.arctan2(dy, dx)
        k = np.arange(2, 7)
        amp = rng.uniform(0.0, 1.0, k.size) * (0.16 / k) * 2.0
        phase = rng.uniform(0.0, 2 * np.pi, k.size)
        # The outline wobble is a function of bearing only: tabulate it, then look it up.
        table_angle = np.linspace(-np.pi, np.pi, 257, dtype=np.float32)
        table = (
            (amp[:, None] * np.cos(k[:, None] * table_angle[None, :] + phase[:, None]))
            .sum(axis=0)
            .astype(np.float32)
        )
        wobble = table[((bearing + np.float32(np.pi)) * np.float32(256 / (2 * np.pi))).astype(np.intp)]
        cl = clump[r0:r1, c0:c1].astype(np.float32) * np.float32(3.0 / 127.0)
        if tree.species == "spruce":
            n_arms = int(rng.integers(9, 14))
            star_table = 0.78 + 0.22 * np.abs(np.cos(0.5 * n_arms * table_angle + phase[0])) ** 0.6
            star = star_table[((bearing + np.float32(np.pi)) * np.float32(256 / (2 * np.pi))).astype(np.intp)]
            radius = tree.radius_m * star * (1.0 + 0.5 * wobble)
            rho = dist / radius
            shape_h = np.clip(1.0 - rho, 0.0, 1.0) * (0.9 + 0.1 * cl)
        else:
            radius = tree.radius_m * (1.0 + wobble + 0.05 * cl)
            rho = dist / radius
            shape_h = np.sqrt(np.clip(1.0 - rho * rho, 0.0, 1.0)) * (0.9 + 0.1 * cl)
        inside = rho < 1.0
        h = (tree.crown_base_m + (tree.height_m - tree.crown_base_m) * shape_h).astype(np.float32)
        current = canopy_height_m[r0:r1, c0:c1]
        write = inside & (h > current)
        if not np.any(write):
            continue
        current[write] = h[write]
        canopy[r0:r1, c0:c1][write] = tree_material(tree.species, tree.variant)
        # Darker gaps between clumps and towards the crown edge.
        detail = np.clip((0.8 * cl - 0.45 * rho * rho) * 40.0, -127, 127).astype(np.int8)
        canopy_detail[r0:r1, c0:c1][write] = detail[write]


def canopy_normals(canopy_height_m: np.ndarray, canopy: np.ndarray, gsd_m: float) -> np.ndarray:
    """int8 [H, W, 2] crown normals (x east, y south) * 127 from the crown height field.

    Slopes are clamped to 3 (72 deg): crown rims are rounded, not cliffs, yet stay the darkest
    or brightest part of a crown as in real imagery.
    """
    # Work at half resolution (crown shading is smooth at 0.2 m), smoothing the surface over
    # ~0.2 m as leaves round it off, then upsample the normal components.
    rows, cols = canopy.shape
    half = cv2.resize(canopy_height_m, ((cols + 1) // 2, (rows + 1) // 2), interpolation=cv2.INTER_AREA)
    half = cv2.GaussianBlur(half, (0, 0), max(0.5, 0.1 / gsd_m))
    scale = 1.0 / (8.0 * 2.0 * gsd_m)
    gx = cv2.Sobel(half, cv2.CV_32F, 1, 0, ksize=3, scale=scale)
    gy = cv2.Sobel(half, cv2.CV_32F, 0, 1, ksize=3, scale=scale)
    np.clip(gx, -3.0, 3.0, out=gx)
    np.clip(gy, -3.0, 3.0, out=gy)
    inv = 127.0 / np.sqrt(1.0 + gx * gx + gy * gy)
    nx = cv2.resize(-gx * inv, (cols, rows), interpolation=cv2.INTER_LINEAR)
    ny = cv2.resize(-gy * inv, (cols, rows), interpolation=cv2.INTER_LINEAR)
    # Zero off the crowns (whole-raster casts and a masked merge: boolean gathers are slow).
    crown = canopy > 0
    zero = np.zeros(canopy.shape, dtype=np.int8)
    nx_i8 = np.where(crown, nx.astype(np.int8), zero)
    ny_i8 = np.where(crown, ny.astype(np.int8), zero)
    return np.stack([nx_i8, ny_i8], axis=-1)


def draw_branches(trees: tuple[Tree, ...], shape: tuple[int, int], gsd_m: float, seed: int) -> np.ndarray:
    """uint8 [H, W] density (0..255) of leaf-off branches and twigs of the deciduous trees.

    Each crown: 7-13 curving limbs from the trunk, each forking twice, tapering; under them a
    faint twig haze, densest near the trunk.
    """
    out = np.zeros(shape, dtype=np.uint8)
    for tree in trees:
        if tree.species not in DECIDUOUS:
            continue
        rng = np.random.default_rng(np.random.SeedSequence([seed, 11, tree.index]))
        cx, cy = tree.center_m[0] / gsd_m - 0.5, tree.center_m[1] / gsd_m - 0.5
        r_px = tree.radius_m / gsd_m
        x0, y0 = int(cx - r_px - 2), int(cy - r_px - 2)
        size = int(2 * r_px + 5)
        if x0 + size <= 0 or y0 + size <= 0 or x0 >= shape[1] or y0 >= shape[0]:
            continue
        patch = np.zeros((size, size), dtype=np.uint8)
        pcx, pcy = cx - x0, cy - y0
        for k in range(1, 4):
            cv2.circle(
                patch,
                (round(pcx * 8), round(pcy * 8)),
                round(r_px * (1.0 - 0.25 * k) * 8),
                28 * k,
                -1,
                cv2.LINE_AA,
                3,
            )
        n_limbs = int(rng.integers(7, 14))
        base_angles = np.sort(rng.uniform(0, 2 * np.pi, n_limbs))
        for angle in base_angles:
            _branch(patch, rng, (pcx, pcy), float(angle), r_px * float(rng.uniform(0.55, 0.95)), 2, 220)
        cv2.circle(
            patch,
            (round(pcx * 8), round(pcy * 8)),
            round(max(1.5, 0.22 / gsd_m) * 8),
            255,
            -1,
            cv2.LINE_AA,
            3,
        )
        # Paste with max so overlapping crowns keep each other's limbs.
        ys0, xs0 = max(0, y0), max(0, x0)
        ys1, xs1 = min(shape[0], y0 + size), min(shape[1], x0 + size)
        target = out[ys0:ys1, xs0:xs1]
        np.maximum(target, patch[ys0 - y0 : ys1 - y0, xs0 - x0 : xs1 - x0], out=target)
    return out


def _branch(
    img: np.ndarray,
    rng: np.random.Generator,
    start: tuple[float, float],
    angle: float,
    length: float,
    width: int,
    value: int,
    depth: int = 0,
) -> None:
    """A limb of a few slightly bent segments, forking into thinner, shorter branches."""
    x, y = start
    n_seg = 3
    for i in range(n_seg):
        angle += float(rng.normal(0.0, 0.18))
        ex = x + length / n_seg * math.cos(angle)
        ey = y + length / n_seg * math.sin(angle)
        _line(img, (x, y), (ex, ey), value, max(1, width - i // 2))
        if depth < 2 and i >= 1 and rng.random() < 0.8:
            side = float(rng.choice([-1.0, 1.0]))
            _branch(
                img,
                rng,
                (ex, ey),
                angle + side * float(rng.uniform(0.4, 0.9)),
                length * 0.45,
                max(1, width - 1),
                value - 40,
                depth + 1,
            )
        x, y = ex, ey


def _line(
    img: np.ndarray, a: tuple[float, float], b: tuple[float, float], value: int, thickness: int
) -> None:
    pa = (round(a[0] * 8), round(a[1] * 8))
    pb = (round(b[0] * 8), round(b[1] * 8))
    cv2.line(img, pa, pb, value, thickness, cv2.LINE_AA, 3)


__all__ = ["canopy_normals", "draw_branches", "make_tree", "park_trees", "rasterize_trees", "street_trees"]
