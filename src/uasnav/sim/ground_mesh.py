"""The ground as textured meshes: a north-up mosaic baked into OBJ/MTL/PNG tiles with URDF wrappers.

Why files: PyBullet's EGL renderer ignores textures attached at run time with
``changeVisualShape``, but renders a texture referenced by an OBJ's MTL (``map_Kd``) under a
white URDF material; TinyRenderer renders both. Baking once gives both renderers the same ground.

Why tiles: GL drivers cap texture sizes (and a 4000x3000 texture is wasteful to upload in one
piece); ``tile_px`` (default 1024) keeps every texture within any driver's limit.

Geometry (the pixel convention of docs/architecture.md): mosaic pixel ``(c, r)`` is centred at
ENU ``(east0 + (c + 0.5) * gsd_m, north0 - (r + 0.5) * gsd_m)``, so a tile's quad spans the
*edges* of its texels and its UVs run 0..1 over them (OBJ ``v`` = 0 at the image's bottom row).
Each texture has a one-texel border from its neighbours (see :func:`_obj_text`). The ground is
flat at z = 0 and visual only: the vehicle's collision plane is someone else's. This module
does not import PyBullet; :mod:`uasnav.sim.pybullet_scene` loads what it bakes.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import secrets
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from uasnav.errors import SimError, WorldError
from uasnav.image_decode import read_image
from uasnav.world.cache import cache_root

logger = logging.getLogger(__name__)

DEFAULT_TILE_PX = 1024
# Desktop GL 4.x guarantees GL_MAX_TEXTURE_SIZE >= 16384; stay far below (upload time, memory).
MAX_TILE_PX = 4096
_BAKE_FORMAT_VERSION = 3


@dataclass(frozen=True)
class GroundTexture:
    """A north-up image of flat ground and where it lies in the world ENU frame.

    ``image_rgb`` is ``uint8 [H, W, 3]``; pixel ``(c, r)`` is centred at
    ``(top_left_east_m + (c + 0.5) * gsd_m, top_left_north_m - (r + 0.5) * gsd_m)``.
    """

    image_rgb: NDArray[np.uint8]
    gsd_m: float
    top_left_east_m: float
    top_left_north_m: float

    def __post_init__(self) -> None:
        image = self.image_rgb
        if (
            not isinstance(image, np.ndarray)
            or image.dtype != np.uint8
            or image.ndim != 3
            or image.shape[2] != 3
        ):
            got = f"{image.dtype} {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
            raise WorldError(f"ground image_rgb must be a uint8 [H, W, 3] array, got {got}")
        if image.shape[0] < 2 or image.shape[1] < 2:
            raise WorldError(
                f"ground image must be at least 2x2 pixels, got {image.shape[1]}x{image.shape[0]}"
            )
        if not (math.isfinite(self.gsd_m) and self.gsd_m > 0):
            raise WorldError(
                f"ground gsd_m must be a positive number of metres per pixel, got {self.gsd_m!r}"
            )
        if not (math.isfinite(self.top_left_east_m) and math.isfinite(self.top_left_north_m)):
            raise WorldError(
                f"ground top-left corner must be finite, got ({self.top_left_east_m!r}, {self.top_left_north_m!r})"
            )

    @classmethod
    def from_mosaic(cls, mosaic: Any) -> GroundTexture:
        """From a :class:`uasnav.world` ``Mosaic`` (``image_rgb`` + ``georef`` with gsd and top-left corner).

        Read by attribute so that the simulator does not depend on how the world package
        spells its georeference type; a rotated georeference is refused (the ground is north-up).
        """
        georef = getattr(mosaic, "georef", None)
        if georef is None:
            raise WorldError(f"expected a Mosaic with image_rgb and georef, got {type(mosaic).__name__}")
        rotation = float(getattr(georef, "rotation_rad", 0.0) or 0.0)
        if abs(rotation) > 1e-9:
            raise WorldError(f"the ground mesh needs a north-up mosaic, got rotation_rad={rotation!r}")
        east0 = _first_attr(georef, ("top_left_east_m", "east0_m", "origin_east_m"))
        north0 = _first_attr(georef, ("top_left_north_m", "north0_m", "origin_north_m"))
        if east0 is None or north0 is None:
            corner = getattr(georef, "top_left_enu_m", None)
            if corner is None:
                raise WorldError(
                    f"mosaic georef {type(georef).__name__} has no top-left ENU corner "
                    "(top_left_east_m/top_left_north_m or top_left_enu_m)"
                )
            east0, north0 = float(corner[0]), float(corner[1])
        return cls(np.ascontiguousarray(mosaic.image_rgb), float(georef.gsd_m), float(east0), float(north0))

    @property
    def width_px(self) -> int:
        return int(self.image_rgb.shape[1])

    @property
    def height_px(self) -> int:
        return int(self.image_rgb.shape[0])

    @property
    def bounds_enu_m(self) -> tuple[float, float, float, float]:
        """(west, south, east, north) edges in metres."""
        west = self.top_left_east_m
        north = self.top_left_north_m
        return west, north - self.height_px * self.gsd_m, west + self.width_px * self.gsd_m, north

    def pixel_from_enu(self, east_m: float, north_m: float) -> tuple[float, float]:
        """(col, row) of an ENU point, pixel centres at integers."""
        return (
            (east_m - self.top_left_east_m) / self.gsd_m - 0.5,
            (self.top_left_north_m - north_m) / self.gsd_m - 0.5,
        )

    def resampled(self, gsd_m: float) -> GroundTexture:
        """The same ground at another GSD (area-averaged when coarser), same top-left corner.

        The far edge moves by less than one new pixel because the pixel count is rounded.
        """
        if not (math.isfinite(gsd_m) and gsd_m > 0):
            raise SimError(f"texture gsd_m must be positive, got {gsd_m!r}")
        if abs(gsd_m - self.gsd_m) < 1e-12:
            return self
        scale = self.gsd_m / gsd_m
        width = max(2, round(self.width_px * scale))
        height = max(2, round(self.height_px * scale))
        interpolation = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
        image = cv2.resize(self.image_rgb, (width, height), interpolation=interpolation)
        # Keep the covered extent exact in x; the pixel grid is square so y follows.
        exact_gsd = self.width_px * self.gsd_m / width
        return GroundTexture(
            np.ascontiguousarray(image), exact_gsd, self.top_left_east_m, self.top_left_north_m
        )

    def digest(self) -> str:
        """A content hash (image bytes + georeference) used to reuse baked meshes."""
        h = hashlib.blake2b(digest_size=16)
        h.update(np.ascontiguousarray(self.image_rgb).tobytes())
        h.update(
            repr((self.image_rgb.shape, self.gsd_m, self.top_left_east_m, self.top_left_north_m)).encode()
        )
        return h.hexdigest()


def _first_attr(obj: Any, names: tuple[str, ...]) -> float | None:
    for name in names:
        value = getattr(obj, name, None)
        if value is not None:
            return float(value)
    return None


@dataclass(frozen=True)
class GroundTile:
    """One baked tile: its URDF (what PyBullet loads) and its ENU extent."""

    urdf_path: Path
    obj_path: Path
    texture_path: Path
    west_m: float
    south_m: float
    east_m: float
    north_m: float
    texture_size_px: tuple[int, int]  # (width, height) of the interior; the PNG adds a 1-texel border


@dataclass(frozen=True)
class GroundMesh:
    """All tiles of one baked ground, and the texture they were baked from."""

    directory: Path
    tiles: tuple[GroundTile, ...]
    gsd_m: float
    bounds_enu_m: tuple[float, float, float, float]  # west, south, east, north


def _obj_text(
    name: str, west: float, south: float, east: float, north: float, size_px: tuple[int, int]
) -> str:
    # One quad (two triangles, counter-clockwise seen from above so the normal points up). The
    # texture carries a one-texel border copied from the neighbouring tiles, and the UVs span
    # only its interior: bilinear sampling at a tile edge then blends with the true neighbour
    # instead of wrapping around to the tile's opposite side (a visible seam in EGL).
    width, height = size_px
    png_width = _png_width(width)
    u0, u1 = 1.0 / png_width, (width + 1.0) / png_width
    v0, v1 = 1.0 / (height + 2), (height + 1.0) / (height + 2)
    return (
        f"# uasnav ground tile {name}\n"
        f"mtllib {name}.mtl\n"
        f"o {name}\n"
        f"v {west:.6f} {south:.6f} 0\n"
        f"v {east:.6f} {south:.6f} 0\n"
        f"v {east:.6f} {north:.6f} 0\n"
        f"v {west:.6f} {north:.6f} 0\n"
        f"vt {u0:.9f} {v0:.9f}\nvt {u1:.9f} {v0:.9f}\nvt {u1:.9f} {v1:.9f}\nvt {u0:.9f} {v1:.9f}\n"
        "vn 0 0 1\n"
        "usemtl ground\n"
        "f 1/1/1 2/2/1 3/3/1\n"
        "f 1/1/1 3/3/1 4/4/1\n"
    )


def _png_width(interior_width_px: int) -> int:
    """Texture width: interior + 2 border texels, rounded up to a multiple of 4.

    PyBullet uploads RGB rows assuming 4-byte alignment; a row of 3 * width bytes that is not a
    multiple of 4 arrives sheared (measured with EGL). The extra columns are never sampled.
    """
    return -(-(interior_width_px + 2) // 4) * 4


def _mtl_text(name: str) -> str:
    # White ambient/diffuse, no specular: the texture colour is the rendered colour.
    return f"newmtl ground\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nNs 0\nillum 1\nmap_Kd {name}.png\n"


def _urdf_text(name: str) -> str:
    # Visual only: no <collision>, zero mass, so the tile never touches the physics.
    return (
        f'<?xml version="1.0"?>\n<robot name="{name}">\n  <link name="ground">\n'
        '    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>\n'
        f'    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="{name}.obj" scale="1 1 1"/></geometry>'
        '<material name="white"><color rgba="1 1 1 1"/></material></visual>\n'
        "  </link>\n</robot>\n"
    )


def default_cache_dir() -> Path:
    """``$UASNAV_CACHE/ground``: baked grounds and 3D scenes live in the one cache, not in /tmp."""
    return cache_root() / "ground"


CACHE_KEEP = 8
CACHE_MIN_AGE_S = 3600.0
_STAGING_MARK = ".tmp-"


@contextlib.contextmanager
def staged_directory(final: Path) -> Iterator[Path]:
    """A fresh folder beside ``final`` to bake into, renamed to ``final`` when the block succeeds.

    Two processes may bake the same key at once (two sweep workers flying conditions that share
    a ground): each writes its own folder and the first rename wins; the other's identical bake
    is dropped. Nobody ever reads a half-written bake, and a failed one leaves nothing behind.
    """
    final.parent.mkdir(parents=True, exist_ok=True)
    staging = final.with_name(f"{final.name}{_STAGING_MARK}{os.getpid()}-{secrets.token_hex(4)}")
    staging.mkdir()
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    try:
        staging.rename(final)
    except OSError:  # another process renamed its bake of the same key into place first
        shutil.rmtree(staging, ignore_errors=True)


def prune_cache(
    root: Path | None = None, *, keep: int = CACHE_KEEP, min_age_s: float = CACHE_MIN_AGE_S
) -> int:
    """Delete old bakes from the default cache: all but the ``keep`` newest, if unused for ``min_age_s``.

    Only folders holding a ``ground.json`` (a bake of this module) or a ``scene.json`` (a 3D
    scene of ``uasnav.sim.world_scene``) are touched; the age limit leaves alone a bake another
    process may be about to load. Returns how many were removed.
    """
    import time

    root = root if root is not None else default_cache_dir()
    if not root.is_dir():
        return 0
    bakes = []
    now = time.time()
    for child in root.iterdir():
        if _STAGING_MARK in child.name and child.is_dir():
            # A bake whose process died before renaming it into place.
            if now - child.stat().st_mtime >= min_age_s:
                shutil.rmtree(child, ignore_errors=True)
            continue
        for manifest in (child / "ground.json", child / "scene.json"):
            if child.is_dir() and manifest.is_file():
                bakes.append((manifest.stat().st_mtime, child))
                break
    bakes.sort(reverse=True)
    removed = 0
    for mtime, folder in bakes[keep:]:
        if now - mtime >= min_age_s:
            shutil.rmtree(folder, ignore_errors=True)
            removed += 1
    return removed


def bake_ground_mesh(
    texture: GroundTexture,
    out_dir: str | Path | None = None,
    *,
    tile_px: int = DEFAULT_TILE_PX,
    texture_gsd_m: float | None = None,
) -> GroundMesh:
    """Write ``texture`` as tiles of at most ``tile_px`` x ``tile_px`` texels; reuse an identical bake.

    ``texture_gsd_m`` resamples first (e.g. to the camera's 0.15 m/px at 60 m: finer texels are
    never seen). ``out_dir`` defaults to a content-addressed folder under :func:`default_cache_dir`.
    """
    if not (16 <= tile_px <= MAX_TILE_PX):
        raise SimError(f"tile_px must be in [16, {MAX_TILE_PX}], got {tile_px!r}")
    if texture_gsd_m is not None:
        texture = texture.resampled(texture_gsd_m)
    key = f"{texture.digest()}-{tile_px}"
    directory = Path(out_dir) if out_dir is not None else default_cache_dir() / key
    manifest_path = directory / "ground.json"
    if manifest_path.is_file():
        mesh = _read_manifest(manifest_path, key)
        if mesh is not None:
            logger.debug("reusing baked ground in %s", directory)
            manifest_path.touch()  # recently used: pruning keeps it
            return mesh
    if out_dir is not None:
        directory.mkdir(parents=True, exist_ok=True)
        return _bake_ground_tiles(texture, directory, key, tile_px)
    if directory.exists() and _read_manifest(manifest_path, key) is None:
        shutil.rmtree(directory, ignore_errors=True)  # an incomplete bake left by an older version
    with staged_directory(directory) as staging:
        _bake_ground_tiles(texture, staging, key, tile_px)
    mesh = _read_manifest(manifest_path, key)
    if mesh is None:
        raise SimError(
            f"the ground bake in {directory} is incomplete after baking; delete the folder and retry"
        )
    prune_cache()
    return mesh


def _bake_ground_tiles(texture: GroundTexture, directory: Path, key: str, tile_px: int) -> GroundMesh:
    """Write the tiles and their manifest (last) into ``directory``."""
    gsd = texture.gsd_m
    east0, north0 = texture.top_left_east_m, texture.top_left_north_m
    # One replicated texel around the whole mosaic, so every tile can take a one-texel border.
    image_bgr = cv2.copyMakeBorder(
        np.ascontiguousarray(texture.image_rgb[:, :, ::-1]), 1, 1, 1, 1, cv2.BORDER_REPLICATE
    )
    tiles: list[GroundTile] = []
    for row0 in range(0, texture.height_px, tile_px):
        for col0 in range(0, texture.width_px, tile_px):
            row1 = min(row0 + tile_px, texture.height_px)
            col1 = min(col0 + tile_px, texture.width_px)
            name = f"ground_r{row0 // tile_px:03d}_c{col0 // tile_px:03d}"
            west, east = east0 + col0 * gsd, east0 + col1 * gsd
            north, south = north0 - row0 * gsd, north0 - row1 * gsd
            texture_path = directory / f"{name}.png"
            # PNG, lossless: the rendered colour must equal the mosaic colour.
            # Padded image index = texture index + 1, so this slice is the tile plus its border.
            tile_bgr = image_bgr[row0 : row1 + 2, col0 : col1 + 2]
            extra = _png_width(col1 - col0) - tile_bgr.shape[1]
            if extra:
                tile_bgr = cv2.copyMakeBorder(tile_bgr, 0, 0, 0, extra, cv2.BORDER_REPLICATE)
            if not cv2.imwrite(str(texture_path), tile_bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
                raise SimError(f"could not write ground texture {texture_path}")
            obj_path = directory / f"{name}.obj"
            obj_path.write_text(
                _obj_text(name, west, south, east, north, (col1 - col0, row1 - row0)), encoding="ascii"
            )
            (directory / f"{name}.mtl").write_text(_mtl_text(name), encoding="ascii")
            urdf_path = directory / f"{name}.urdf"
            urdf_path.write_text(_urdf_text(name), encoding="ascii")
            tiles.append(
                GroundTile(
                    urdf_path, obj_path, texture_path, west, south, east, north, (col1 - col0, row1 - row0)
                )
            )
    mesh = GroundMesh(directory, tuple(tiles), gsd, texture.bounds_enu_m)
    _write_manifest(directory / "ground.json", key, mesh)
    logger.info(
        "baked ground %dx%d px at %.3f m/px into %d tiles in %s",
        texture.width_px,
        texture.height_px,
        gsd,
        len(tiles),
        directory,
    )
    return mesh


def ground_texture_of(mesh: GroundMesh) -> GroundTexture:
    """The texture a ground was baked from, at its bake GSD, put back together from its tiles.

    Tiles are lossless PNGs of the (resampled) texture plus a one-texel border, so this is
    exactly what was baked: a renderer that warps it sees the texels EGL samples.
    """
    west, _, _, north = mesh.bounds_enu_m
    gsd = mesh.gsd_m
    placed = []
    for tile in mesh.tiles:
        col0 = round((tile.west_m - west) / gsd)
        row0 = round((north - tile.north_m) / gsd)
        placed.append((row0, col0, tile))
    height = max(row0 + tile.texture_size_px[1] for row0, _, tile in placed)
    width = max(col0 + tile.texture_size_px[0] for _, col0, tile in placed)
    image = np.zeros((height, width, 3), dtype=np.uint8)
    for row0, col0, tile in placed:
        png = read_image(tile.texture_path, cv2.IMREAD_COLOR)
        if png is None:
            raise SimError(
                f"cannot read the ground tile {tile.texture_path}; delete {mesh.directory} to bake it again"
            )
        w, h = tile.texture_size_px
        image[row0 : row0 + h, col0 : col0 + w] = png[1 : 1 + h, 1 : 1 + w, ::-1]
    return GroundTexture(image, gsd, west, north)


def _write_manifest(path: Path, key: str, mesh: GroundMesh) -> None:
    data = {
        "format": _BAKE_FORMAT_VERSION,
        "key": key,
        "gsd_m": mesh.gsd_m,
        "bounds_enu_m": list(mesh.bounds_enu_m),
        "tiles": [
            {
                "name": t.urdf_path.stem,
                "west_m": t.west_m,
                "south_m": t.south_m,
                "east_m": t.east_m,
                "north_m": t.north_m,
                "texture_size_px": list(t.texture_size_px),
            }
            for t in mesh.tiles
        ],
    }
    # Written last, so a half-written bake is never mistaken for a complete one.
    path.write_text(json.dumps(data, indent=1), encoding="utf-8")


def _read_manifest(path: Path, key: str) -> GroundMesh | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("format") != _BAKE_FORMAT_VERSION or data.get("key") != key:
            return None
        directory = path.parent
        tiles = []
        for t in data["tiles"]:
            name = t["name"]
            tile = GroundTile(
                directory / f"{name}.urdf",
                directory / f"{name}.obj",
                directory / f"{name}.png",
                float(t["west_m"]),
                float(t["south_m"]),
                float(t["east_m"]),
                float(t["north_m"]),
                (int(t["texture_size_px"][0]), int(t["texture_size_px"][1])),
            )
            if not (tile.urdf_path.is_file() and tile.obj_path.is_file() and tile.texture_path.is_file()):
                return None
            tiles.append(tile)
        west, south, east, north = (float(v) for v in data["bounds_enu_m"])
        return GroundMesh(directory, tuple(tiles), float(data["gsd_m"]), (west, south, east, north))
    except (OSError, ValueError, KeyError, TypeError):
        return None


# --- object meshes (the 3D scene, issue 14) -----------------------------------------------------


@dataclass(frozen=True)
class ObjectTile:
    """One baked body of the 3D scene: many objects, one OBJ, one texture atlas."""

    urdf_path: Path
    obj_path: Path
    texture_path: Path
    triangle_count: int


@dataclass(frozen=True)
class ObjectMesh:
    """The baked object bodies of a 3D scene."""

    directory: Path
    tiles: tuple[ObjectTile, ...]

    @property
    def triangle_count(self) -> int:
        return sum(t.triangle_count for t in self.tiles)


_OBJECT_FORMAT_VERSION = 1


def bake_object_tiles(tiles: Any, out_dir: str | Path) -> ObjectMesh:
    """Write object tiles (``uasnav.world.procedural.meshes.TileMesh``-like records) as OBJ/MTL/PNG/URDF.

    Every face gets the normal (0, 0, 1): with the flat lighting of :mod:`.pybullet_scene` the
    rendered colour is then the texel's on walls too (the light is baked into the atlas).
    """
    directory = Path(out_dir)
    directory.mkdir(parents=True, exist_ok=True)
    baked = []
    for tile in tiles:
        name = str(tile.name)
        atlas = np.asarray(tile.atlas_rgb, dtype=np.uint8)
        if atlas.shape[1] % 4:
            raise SimError(f"object atlas {name} is {atlas.shape[1]} px wide; widths must be multiples of 4")
        if max(atlas.shape[:2]) > MAX_TILE_PX:
            raise SimError(f"object atlas {name} is {atlas.shape[1]}x{atlas.shape[0]} px, over {MAX_TILE_PX}")
        texture_path = directory / f"{name}.png"
        if not cv2.imwrite(
            str(texture_path), np.ascontiguousarray(atlas[:, :, ::-1]), [cv2.IMWRITE_PNG_COMPRESSION, 1]
        ):
            raise SimError(f"could not write object texture {texture_path}")
        obj_path = directory / f"{name}.obj"
        faces = np.asarray(tile.faces, dtype=np.int64) + 1
        with obj_path.open("w", encoding="ascii") as handle:
            handle.write(f"# uasnav 3D scene tile {name}\nmtllib {name}.mtl\no {name}\n")
            np.savetxt(handle, np.asarray(tile.vertices_enu_m, dtype=np.float64), fmt="v %.4f %.4f %.4f")
            np.savetxt(handle, np.asarray(tile.uv, dtype=np.float64), fmt="vt %.7f %.7f")
            handle.write("vn 0 0 1\nusemtl ground\n")
            np.savetxt(handle, np.repeat(faces, 2, axis=1), fmt="f %d/%d/1 %d/%d/1 %d/%d/1")
        (directory / f"{name}.mtl").write_text(_mtl_text(name), encoding="ascii")
        urdf_path = directory / f"{name}.urdf"
        urdf_path.write_text(_urdf_text(name), encoding="ascii")
        baked.append(ObjectTile(urdf_path, obj_path, texture_path, int(faces.shape[0])))
    mesh = ObjectMesh(directory, tuple(baked))
    manifest = {
        "format": _OBJECT_FORMAT_VERSION,
        "tiles": [{"name": t.urdf_path.stem, "triangles": t.triangle_count} for t in mesh.tiles],
    }
    (directory / "objects.json").write_text(json.dumps(manifest, indent=1), encoding="utf-8")
    return mesh


def read_object_tiles(directory: str | Path) -> ObjectMesh | None:
    """The object bake in ``directory``, or None when it is missing or incomplete."""
    directory = Path(directory)
    try:
        data = json.loads((directory / "objects.json").read_text(encoding="utf-8"))
        if data.get("format") != _OBJECT_FORMAT_VERSION:
            return None
        tiles = []
        for t in data["tiles"]:
            name = t["name"]
            tile = ObjectTile(
                directory / f"{name}.urdf",
                directory / f"{name}.obj",
                directory / f"{name}.png",
                int(t["triangles"]),
            )
            if not (tile.urdf_path.is_file() and tile.obj_path.is_file() and tile.texture_path.is_file()):
                return None
            tiles.append(tile)
        return ObjectMesh(directory, tuple(tiles))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def read_ground_mesh(directory: str | Path) -> GroundMesh | None:
    """A complete ground bake in ``directory`` (whatever its key), or None."""
    manifest_path = Path(directory) / "ground.json"
    try:
        key = json.loads(manifest_path.read_text(encoding="utf-8")).get("key")
    except (OSError, ValueError):
        return None
    return _read_manifest(manifest_path, str(key)) if key is not None else None


__all__ = [
    "DEFAULT_TILE_PX",
    "GroundMesh",
    "GroundTexture",
    "GroundTile",
    "ObjectMesh",
    "ObjectTile",
    "bake_ground_mesh",
    "bake_object_tiles",
    "default_cache_dir",
    "ground_texture_of",
    "prune_cache",
    "read_ground_mesh",
    "read_object_tiles",
    "staged_directory",
]
