"""Batched, textured tile meshes: how the 3D scene's objects become a few dozen bodies (issue 14).

The parts of :mod:`uasnav.world.procedural.meshes` (houses, trees, cars) add their triangles to
the :class:`TileBuilder` of the tile of the block they stand in (:class:`TileGrid`, ``tile_m``
squares); :func:`finish_tile` turns each builder into one :class:`TileMesh`: ENU vertices, UVs
into one texture atlas, faces wound outwards. An atlas holds two kinds of texels:

* the **ortho region**: the condition's mosaic under the tile's roofs, crowns and car tops,
  which take it by vertical projection (what the orthophoto sees from above);
* **cells** (shelf-packed below it, :class:`AtlasCells`): walls, trunks and car sides, which
  the orthophoto never sees, lit with :class:`Light` — the renderer's own light model (ambient
  sky + Lambert sun, the same exposure), baked in because EGL ignores light settings.

Vertices are accumulated in layout metres (x east, y south, z up) and leave in ENU metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from uasnav.errors import WorldError
from uasnav.perturbation import GroundCondition
from uasnav.world.procedural.render import AMBIENT, DIRECT, SNOW_AMBIENT_GAIN, illumination
from uasnav.world.sun import SunPosition

CrownStyle = Literal["mesh", "cap"]
_WET_WALL_DARKENING = 0.12


# --- options and results --------------------------------------------------------------------------


@dataclass(frozen=True)
class MeshOptions:
    """How the 3D scene is built (part of the cache key of a baked scene)."""

    tile_m: float = 130.0
    crown: CrownStyle = "mesh"
    crown_segments: int = 8
    wall_texel_m: float = 0.2
    ortho_gsd_m: float | None = None  # roof, crown and car-top texels; None: the mosaic's
    cars: bool = True

    def __post_init__(self) -> None:
        if not (20.0 <= self.tile_m <= 1000.0):
            raise WorldError(f"MeshOptions.tile_m must be in [20, 1000] m, got {self.tile_m!r}")
        if self.crown not in ("mesh", "cap"):
            raise WorldError(f"MeshOptions.crown must be 'mesh' or 'cap', got {self.crown!r}")
        if not (5 <= self.crown_segments <= 32):
            raise WorldError(f"MeshOptions.crown_segments must be in [5, 32], got {self.crown_segments!r}")
        if not (0.05 <= self.wall_texel_m <= 1.0):
            raise WorldError(f"MeshOptions.wall_texel_m must be in [0.05, 1] m, got {self.wall_texel_m!r}")


@dataclass(frozen=True)
class TileMesh:
    """One batched body: triangles in ENU metres with UVs into its own texture atlas.

    ``vertices_enu_m`` float64 [N, 3]; ``uv`` float64 [N, 2] OBJ texture coordinates (u right,
    v up, texel centres at ``(col + 0.5) / W``, ``1 - (row + 0.5) / H``); ``faces`` int32 [M, 3],
    counter-clockwise seen from outside; ``atlas_rgb`` uint8 [H, W, 3] (W a multiple of 4).
    """

    name: str
    vertices_enu_m: NDArray[np.float64]
    uv: NDArray[np.float64]
    faces: NDArray[np.int32]
    atlas_rgb: NDArray[np.uint8]

    @property
    def triangle_count(self) -> int:
        return int(self.faces.shape[0])


@dataclass(frozen=True)
class SceneMeshes:
    """All object meshes of a layout under one condition."""

    tiles: tuple[TileMesh, ...]
    counts: dict[str, int] = field(default_factory=dict)  # buildings, parts, trees, cars

    @property
    def triangle_count(self) -> int:
        return sum(t.triangle_count for t in self.tiles)


# --- light ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Light:
    """The renderer's light model for a surface normal (ENU), as a multiplier of sRGB albedo."""

    sun_enu: NDArray[np.float64]
    sun_tint: NDArray[np.float64]
    sky_tint: NDArray[np.float64]
    exposure: float
    ambient: float
    wet_factor: float

    @classmethod
    def of(cls, sun: SunPosition, ground: GroundCondition) -> Light:
        sun_tint, sky_tint, exposure = illumination(sun)
        el, az = sun.elevation_rad, sun.azimuth_rad
        sun_enu = np.array([math.cos(el) * math.sin(az), math.cos(el) * math.cos(az), math.sin(el)])
        ambient = AMBIENT * (SNOW_AMBIENT_GAIN if ground.season == "winter-snow" else 1.0)
        cloud = 1.0 - 0.88 * ground.cloud_cover * 0.5  # walls under half-average cloud shadow
        return cls(
            sun_enu, sun_tint * cloud, sky_tint, exposure, ambient, 1.0 - _WET_WALL_DARKENING * ground.wetness
        )

    def shade(
        self, rgb: tuple[int, int, int], normal_enu: NDArray[np.float64], *, sky_view: float = 0.75
    ) -> NDArray[np.float64]:
        """Lit sRGB colour [3] of albedo ``rgb`` facing ``normal_enu``.

        ``sky_view``: the ambient light a surface gets relative to flat ground (a wall sees half
        the sky, plus light reflected from the ground in front of it).
        """
        lambert = max(0.0, float(np.dot(normal_enu, self.sun_enu)))
        light = self.exposure * (self.ambient * sky_view * self.sky_tint + DIRECT * self.sun_tint * lambert)
        return np.clip(np.asarray(rgb, dtype=np.float64) * light * self.wet_factor, 0.0, 255.0)


# --- one tile: its builder and atlas --------------------------------------------------------------


class AtlasCells:
    """Shelf packing of small texture cells (walls, trunks, car sides) below the ortho region."""

    def __init__(self, width_px: int) -> None:
        self.width_px = width_px
        self.cells: list[tuple[int, int, NDArray[np.uint8]]] = []  # (col, row in cell space, image)
        self._x = 0
        self._y = 0
        self._shelf_h = 0

    def add(self, image: NDArray[np.uint8]) -> tuple[int, int]:
        """Place ``image`` (with a 1-texel replicated border); returns its interior's top-left (col, row)."""
        padded = np.asarray(cv2.copyMakeBorder(image, 1, 1, 1, 1, cv2.BORDER_REPLICATE), dtype=np.uint8)
        h, w = padded.shape[:2]
        if w > self.width_px:
            raise WorldError(f"texture cell {w} px wide does not fit an atlas {self.width_px} px wide")
        if self._x + w > self.width_px:
            self._y += self._shelf_h
            self._x = 0
            self._shelf_h = 0
        col, row = self._x, self._y
        self.cells.append((col, row, padded))
        self._x += w
        self._shelf_h = max(self._shelf_h, h)
        return col + 1, row + 1

    @property
    def height_px(self) -> int:
        return self._y + self._shelf_h


@dataclass
class TileBuilder:
    """Accumulates one tile's triangles. Vertices in layout metres (x east, y south, z up)."""

    options: MeshOptions
    light: Light
    gsd_m: float  # of the ortho texture (the mosaic)
    season: str
    vertices: list[NDArray[np.float64]] = field(default_factory=list)
    uv_px: list[NDArray[np.float64]] = field(default_factory=list)  # (col, row); ortho: region-relative
    in_cells: list[bool] = field(default_factory=list)
    faces: list[NDArray[np.int64]] = field(default_factory=list)
    inside: list[NDArray[np.float64]] = field(default_factory=list)  # a point inside each face's solid
    count: int = 0
    ortho_bounds: list[float] = field(default_factory=lambda: [math.inf, math.inf, -math.inf, -math.inf])
    cells: AtlasCells | None = None

    def _append(
        self,
        verts: NDArray[np.float64],
        uv: NDArray[np.float64],
        faces: NDArray[np.int64],
        inside: NDArray[np.float64],
        cells: bool,
    ) -> None:
        self.vertices.append(verts)
        self.uv_px.append(uv)
        self.in_cells.append(cells)
        self.faces.append(faces + self.count)
        self.inside.append(np.repeat(inside[None, :], len(faces), axis=0))
        self.count += len(verts)

    def add_ortho(
        self, verts: NDArray[np.float64], faces: NDArray[np.int64], inside: NDArray[np.float64]
    ) -> None:
        """Faces textured by vertical projection of the mosaic (roofs, crowns, car tops)."""
        b = self.ortho_bounds
        b[0] = min(b[0], float(verts[:, 0].min()))
        b[1] = min(b[1], float(verts[:, 1].min()))
        b[2] = max(b[2], float(verts[:, 0].max()))
        b[3] = max(b[3], float(verts[:, 1].max()))
        # Mosaic pixel (col, row) of layout point (x, y): x / gsd - 0.5; made region-relative later.
        uv = verts[:, :2] / self.gsd_m - 0.5
        self._append(verts, uv, faces, inside, False)

    def add_cell(
        self,
        verts: NDArray[np.float64],
        local_m: NDArray[np.float64],
        faces: NDArray[np.int64],
        inside: NDArray[np.float64],
        image: NDArray[np.uint8],
    ) -> None:
        """Faces textured by ``image`` spanning local coordinates ``local_m`` [N, 2] (metres, (along, up)).

        ``image`` row 0 is the top (the highest ``up``); texel size ``options.wall_texel_m``.
        """
        assert self.cells is not None
        col, row = self.cells.add(image)
        h = image.shape[0]
        texel = self.options.wall_texel_m
        uv = np.stack([col + local_m[:, 0] / texel - 0.5, row + (h - local_m[:, 1] / texel) - 0.5], axis=1)
        self._append(verts, uv, faces, inside, True)


# --- a finished tile: its atlas and ENU mesh ------------------------------------------------------


def finish_tile(
    name: str, tb: TileBuilder, mosaic_rgb: NDArray[np.uint8], top_left_enu_m: tuple[float, float]
) -> TileMesh | None:
    if tb.count == 0:
        return None
    assert tb.cells is not None
    g = tb.gsd_m
    rows, cols = mosaic_rgb.shape[:2]
    x0, y0, x1, y1 = tb.ortho_bounds
    if math.isfinite(x0):
        c0 = max(0, math.floor(x0 / g) - 2)
        r0 = max(0, math.floor(y0 / g) - 2)
        c1 = min(cols, math.ceil(x1 / g) + 3)
        r1 = min(rows, math.ceil(y1 / g) + 3)
    else:
        c0 = r0 = 0
        c1 = r1 = 1
    ortho = mosaic_rgb[r0:r1, c0:c1]
    # Texels of the ortho region: the mosaic's, or coarser (options.ortho_gsd_m), area-averaged.
    scale = 1.0
    texel_m = tb.options.ortho_gsd_m
    if texel_m is not None and texel_m > g * (1 + 1e-9) and min(ortho.shape[:2]) > 4:
        size = (max(2, round(ortho.shape[1] * g / texel_m)), max(2, round(ortho.shape[0] * g / texel_m)))
        scale = size[0] / ortho.shape[1]
        ortho = np.asarray(cv2.resize(ortho, size, interpolation=cv2.INTER_AREA), dtype=np.uint8)
    width = max(-(-max(ortho.shape[1], tb.cells.width_px) // 4) * 4, 4)
    height = ortho.shape[0] + tb.cells.height_px
    atlas = np.zeros((height, width, 3), dtype=np.uint8)
    atlas[: ortho.shape[0], : ortho.shape[1]] = ortho
    for col, row, cell in tb.cells.cells:
        atlas[ortho.shape[0] + row : ortho.shape[0] + row + cell.shape[0], col : col + cell.shape[1]] = cell
    verts = np.concatenate(tb.vertices)
    uv_px = []
    ortho_max = np.array([ortho.shape[1] - 1, ortho.shape[0] - 1], dtype=np.float64)
    for uv, in_cells in zip(tb.uv_px, tb.in_cells, strict=True):
        if in_cells:
            uv_px.append(uv + np.array([0.0, ortho.shape[0]]))
        else:  # clamped: an object on the mosaic's edge stretches its last texels
            region = (uv - np.array([c0, r0], dtype=np.float64) + 0.5) * scale - 0.5
            uv_px.append(np.clip(region, 0.0, ortho_max))
    uv_all = np.concatenate(uv_px)
    uv_obj = np.stack([(uv_all[:, 0] + 0.5) / width, 1.0 - (uv_all[:, 1] + 0.5) / height], axis=1)
    east0, north0 = top_left_enu_m
    enu = np.stack([east0 + verts[:, 0], north0 - verts[:, 1], verts[:, 2]], axis=1)
    faces = np.concatenate(tb.faces)
    inside = np.concatenate(tb.inside)
    inside_enu = np.stack([east0 + inside[:, 0], north0 - inside[:, 1], inside[:, 2]], axis=1)
    faces = orient_outwards(enu, faces, inside_enu)
    return TileMesh(name, enu, uv_obj, faces.astype(np.int32), np.ascontiguousarray(atlas))


def orient_outwards(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], inside: NDArray[np.float64]
) -> NDArray[np.int64]:
    """Faces wound counter-clockwise seen from outside (their normal points away from ``inside``)."""
    p0, p1, p2 = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    normal = np.cross(p1 - p0, p2 - p0)
    outward = (p0 + p1 + p2) / 3.0 - inside
    flip = np.einsum("ij,ij->i", normal, outward) < 0
    out = faces.copy()
    out[flip, 1], out[flip, 2] = faces[flip, 2], faces[flip, 1]
    return out


# --- the grid of tiles ----------------------------------------------------------------------------


class TileGrid:
    """One :class:`TileBuilder` per ``tile_m`` square of the area, made on first use."""

    def __init__(
        self, options: MeshOptions, light: Light, gsd_m: float, season: str, size_m: tuple[float, float]
    ) -> None:
        self.options, self.light, self.gsd_m, self.season = options, light, gsd_m, season
        self.n_cols = max(1, math.ceil(size_m[0] / options.tile_m))
        self.n_rows = max(1, math.ceil(size_m[1] / options.tile_m))
        self.builders: dict[tuple[int, int], TileBuilder] = {}

    def at(self, point: tuple[float, float]) -> TileBuilder:
        """The builder of the tile holding ``point`` (layout metres)."""
        key = (
            min(self.n_rows - 1, max(0, int(point[1] // self.options.tile_m))),
            min(self.n_cols - 1, max(0, int(point[0] // self.options.tile_m))),
        )
        if key not in self.builders:
            tb = TileBuilder(self.options, self.light, self.gsd_m, self.season)
            tb.cells = AtlasCells(width_px=max(512, min(4000, round(self.options.tile_m / self.gsd_m) + 40)))
            self.builders[key] = tb
        return self.builders[key]

    def finish(
        self, mosaic_rgb: NDArray[np.uint8], top_left_enu_m: tuple[float, float]
    ) -> tuple[TileMesh, ...]:
        tiles = []
        for (row, col), tb in sorted(self.builders.items()):
            tile = finish_tile(f"objects_r{row:02d}_c{col:02d}", tb, mosaic_rgb, top_left_enu_m)
            if tile is not None:
                tiles.append(tile)
        return tuple(tiles)


__all__ = [
    "AtlasCells",
    "CrownStyle",
    "Light",
    "MeshOptions",
    "SceneMeshes",
    "TileBuilder",
    "TileGrid",
    "TileMesh",
    "finish_tile",
    "orient_outwards",
]
