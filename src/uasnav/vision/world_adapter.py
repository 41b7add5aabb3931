"""What vision needs from a :class:`uasnav.world.World`, read in one place.

The contract (docs/architecture.md): ``world.grid`` (a LandmarkGrid), ``world.landmark_tile(
landmark, kind="match")`` (RGB, 640x480 over 96 m x 72 m by default), ``world.tile_spec``
(footprints), ``world.manifest`` and ``world.root``. The tile GSD is the matching footprint's
width over the tile's pixel width; the cache key is the SHA-256 of the manifest.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import VisionError

logger = logging.getLogger(__name__)

#: The documented default matching tile: 96 m x 72 m in 640 x 480 px.
DEFAULT_TILE_FOOTPRINT_M = (96.0, 72.0)


@dataclass(frozen=True)
class WorldTiles:
    landmark_ids: tuple[str, ...]
    load_tile_rgb: Callable[[str], NDArray[np.uint8]]
    gsd_m: float
    footprint_m: tuple[float, float]
    centers_enu_m: dict[str, tuple[float, float]]
    source_key: str
    cache_dir: Path | None


def _first_attr(obj: Any, names: tuple[str, ...]) -> Any:
    for name in names:
        value = getattr(obj, name, None)
        if value is not None:
            return value
    return None


def tile_footprint_m(world: Any) -> tuple[float, float]:
    """(width, height) in metres of the matching tile, from ``world.tile_spec``."""
    spec = getattr(world, "tile_spec", None)
    value = _first_attr(spec, ("match_footprint_m", "footprint_m", "matching_footprint_m")) if spec else None
    if value is None:
        logger.info(
            "world.tile_spec names no matching footprint; using the default %s m", DEFAULT_TILE_FOOTPRINT_M
        )
        return DEFAULT_TILE_FOOTPRINT_M
    return (float(value[0]), float(value[1]))


def manifest_digest(world: Any) -> str:
    """SHA-256 of the world's manifest (a pydantic model, a mapping, or the manifest file)."""
    manifest = getattr(world, "manifest", None)
    if manifest is not None and hasattr(manifest, "model_dump"):
        payload = json.dumps(manifest.model_dump(mode="json"), sort_keys=True, default=str)
    elif isinstance(manifest, dict):
        payload = json.dumps(manifest, sort_keys=True, default=str)
    else:
        root = Path(getattr(world, "root", ""))
        files = sorted(root.glob("manifest.*")) if root.is_dir() else []
        if not files:
            raise VisionError(f"world at {str(root)!r} has no manifest to key the feature cache on")
        payload = files[0].read_text(encoding="utf-8")
    return hashlib.sha256(payload.encode()).hexdigest()


def world_tiles(world: Any) -> WorldTiles:
    """Landmark ids, a tile loader, GSD, centres and cache identity of a world."""
    grid = world.grid
    landmarks = {lm.id: lm for lm in grid.landmarks}
    footprint = tile_footprint_m(world)

    def load(landmark_id: str) -> NDArray[np.uint8]:
        return np.asarray(world.landmark_tile(landmarks[landmark_id], kind="match"))

    first = load(next(iter(landmarks)))
    gsd_m = footprint[0] / first.shape[1]
    root = getattr(world, "root", None)
    return WorldTiles(
        landmark_ids=tuple(landmarks),
        load_tile_rgb=load,
        gsd_m=gsd_m,
        footprint_m=footprint,
        centers_enu_m={lid: lm.center_enu_m for lid, lm in landmarks.items()},
        source_key=manifest_digest(world),
        cache_dir=None if root is None else Path(root) / "cache" / "vision",
    )


__all__ = ["DEFAULT_TILE_FOOTPRINT_M", "WorldTiles", "manifest_digest", "tile_footprint_m", "world_tiles"]
