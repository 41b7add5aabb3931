"""The manifest of a world folder (``world.json``, versioned schema).

Folder layout (paths in the manifest are relative to the folder)::

    world.json                   this manifest
    mosaics/<name>.jpg + .json   one ground mosaic per distinct ground condition, with its sidecar
    tiles/raw/<id>.jpg           reference landmark tiles, raw (default 1280x720 px, 128 m x 72 m)
    tiles/match/<id>.jpg         reference matching tiles (default 640x480 px, 96 m x 72 m)
    layout/                      the procedural semantic layout (absent for mosaic/tile worlds)
    preview.png                  reference mosaic, downsampled, with the area, grid and ids drawn

Conditions that differ only in image space (e.g. ``summer-noon-haze`` vs ``summer-noon-clear``)
point at the same mosaic file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationError

from uasnav.config import FrozenModel, format_validation_error
from uasnav.errors import WorldError
from uasnav.perturbation import Perturbation
from uasnav.world.spec import GridSpec, TileGeometry, WorldSpec

MANIFEST_NAME = "world.json"
MANIFEST_SCHEMA_VERSION = 1


class ConditionRecord(FrozenModel):
    name: str
    perturbation: Perturbation
    mosaic: str  # relative path of the ground mosaic image (shared by image-space-only variants)


class LandmarkRecord(FrozenModel):
    id: str
    index: int
    row: int
    col: int
    center_east_m: float
    center_north_m: float
    raw_tile: str
    match_tile: str
    # Ground covered by each tile, ENU metres: (east_min, north_min, east_max, north_max).
    raw_bounds_enu_m: tuple[float, float, float, float]
    match_bounds_enu_m: tuple[float, float, float, float]


class OriginRecord(FrozenModel):
    latitude_deg: float
    longitude_deg: float
    altitude_m: float = 0.0


class WorldManifest(FrozenModel):
    """Everything ``load_world`` needs, and what was built from what."""

    schema_version: Literal[1] = 1
    uasnav_version: str
    # Bumped whenever the builder draws the same spec differently (layout, appearance): a cached
    # world of an older builder is rebuilt instead of silently flying a different world.
    builder_version: int = 1
    name: str
    source_kind: Literal["procedural", "mosaic", "tiles"]
    spec: WorldSpec
    origin: OriginRecord
    gsd_m: float
    mosaic_size_px: tuple[int, int]
    area_bounds_enu_m: tuple[float, float, float, float]  # east_min, north_min, east_max, north_max
    mosaic_bounds_enu_m: tuple[float, float, float, float]
    grid: GridSpec
    tiles: TileGeometry
    reference_condition: str
    conditions: tuple[ConditionRecord, ...]
    landmarks: tuple[LandmarkRecord, ...]
    layout: str | None = None
    preview: str = "preview.png"
    attribution: str | None = None
    build_timings_s: dict[str, float] = Field(default_factory=dict)

    def condition(self, name: str) -> ConditionRecord | None:
        for record in self.conditions:
            if record.name == name:
                return record
        return None


def write_manifest(manifest: WorldManifest, folder: Path) -> Path:
    path = folder / MANIFEST_NAME
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest.model_dump(mode="json"), indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)  # the manifest appears last and whole: a folder without it is not a world
    return path


def read_manifest(folder: Path) -> WorldManifest:
    path = folder / MANIFEST_NAME
    if not folder.is_dir():
        raise WorldError(
            f"world folder {str(folder)!r} does not exist; build one with `uasnav world build --out DIR`"
        )
    if not path.is_file():
        raise WorldError(
            f"{str(folder)!r} has no {MANIFEST_NAME} (not a world folder, or its build did not finish); "
            "build it with `uasnav world build --out DIR`"
        )
    try:
        data: Any = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise WorldError(f"{path}: not valid JSON ({error}); rebuild the world") from None
    version = data.get("schema_version") if isinstance(data, dict) else None
    if version != MANIFEST_SCHEMA_VERSION:
        raise WorldError(
            f"{path}: schema_version {version!r} is not the supported {MANIFEST_SCHEMA_VERSION}; "
            "rebuild the world with this uasnav"
        )
    try:
        return WorldManifest.model_validate(data)
    except ValidationError as error:
        raise WorldError(format_validation_error(error, str(path)) + "; rebuild the world") from None


__all__ = [
    "MANIFEST_NAME",
    "MANIFEST_SCHEMA_VERSION",
    "ConditionRecord",
    "LandmarkRecord",
    "OriginRecord",
    "WorldManifest",
    "read_manifest",
    "write_manifest",
]
