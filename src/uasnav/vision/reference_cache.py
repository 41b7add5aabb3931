"""Reference features of landmark tiles, computed once and cached on disk.

The cache folder is keyed by the tile source (a world's manifest hash, or any string that names
the tiles exactly) and by the feature config (backend and every parameter), so changing either
can never return stale features. Each landmark's features are one ``.npz`` that also records
the SHA-256 of the tile pixels they came from; a tile that changed under the same key is
recomputed, not trusted.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uasnav.vision.features import FeatureBackend, FeatureConfig, Features, gray_from_rgb

logger = logging.getLogger(__name__)

CACHE_FORMAT_VERSION = 2


def image_digest(image: NDArray[Any]) -> str:
    """SHA-256 of an image's shape, dtype and pixels."""
    digest = hashlib.sha256()
    digest.update(f"{image.shape}|{image.dtype}".encode())
    digest.update(np.ascontiguousarray(image).tobytes())
    return digest.hexdigest()


def cache_key(source_key: str, config: FeatureConfig, gsd_m: float | None = None) -> str:
    """16 hex digits naming (tile source, feature config, tile GSD, cache format).

    The GSD is part of the key: the same tiles declared at another resolution are another
    reference (a preset's parameters are derived from the GSD and the footprint).
    """
    payload = json.dumps(
        {
            "source": source_key,
            "features": config.model_dump(mode="json"),
            "gsd_m": None if gsd_m is None else round(float(gsd_m), 9),
            "format": CACHE_FORMAT_VERSION,
        },
        sort_keys=True,
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


class ReferenceCache:
    """On-disk store of :class:`Features` per landmark id under ``root/<cache_key>/``."""

    def __init__(
        self, root: str | Path, *, source_key: str, config: FeatureConfig, gsd_m: float | None = None
    ) -> None:
        self.directory = Path(root) / cache_key(source_key, config, gsd_m)

    def _path(self, landmark_id: str) -> Path:
        return self.directory / f"{landmark_id}.npz"

    def load(self, landmark_id: str, *, tile_digest: str) -> Features | None:
        path = self._path(landmark_id)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                if str(data["tile_digest"]) != tile_digest:
                    logger.info("cached features of %s are for another tile; recomputing", landmark_id)
                    return None
                kind = str(data["kind"])
                size = data["image_size_px"]
                return Features(
                    data["keypoints_xy"].astype(np.float32),
                    data["descriptors"],
                    data["scores"].astype(np.float32),
                    (int(size[0]), int(size[1])),
                    "binary" if kind == "binary" else "float",
                )
        except (OSError, KeyError, ValueError) as error:
            logger.warning("unreadable feature cache %s (%s); recomputing", path, error)
            return None

    def store(self, landmark_id: str, features: Features, *, tile_digest: str) -> None:
        self.directory.mkdir(parents=True, exist_ok=True)
        path = self._path(landmark_id)
        # Write-then-rename so a crash or a concurrent reader never sees half a file.
        handle, tmp_name = tempfile.mkstemp(dir=self.directory, suffix=".tmp.npz")
        os.close(handle)
        try:
            np.savez(
                tmp_name,
                keypoints_xy=features.keypoints_xy,
                descriptors=features.descriptors,
                scores=features.scores,
                image_size_px=np.array(features.image_size_px, np.int64),
                kind=np.array(features.kind),
                tile_digest=np.array(tile_digest),
            )
            os.replace(tmp_name, path)
        finally:
            if os.path.exists(tmp_name):
                os.unlink(tmp_name)


def reference_features(
    landmark_ids: Iterable[str],
    load_tile_rgb: Callable[[str], NDArray[np.uint8]],
    backend: FeatureBackend,
    *,
    cache: ReferenceCache | None = None,
    progress: bool = False,
) -> dict[str, Features]:
    """Features of every landmark tile, from the cache where it holds them.

    ``load_tile_rgb(landmark_id)`` returns the tile, RGB uint8 ``[H, W, 3]``.
    """
    ids = list(landmark_ids)
    iterator: Iterable[str] = ids
    if progress:
        from tqdm import tqdm

        iterator = tqdm(ids, desc="reference features", unit="tile")
    result: dict[str, Features] = {}
    computed = 0
    for landmark_id in iterator:
        tile_rgb = load_tile_rgb(landmark_id)
        digest = image_digest(tile_rgb)
        features = cache.load(landmark_id, tile_digest=digest) if cache is not None else None
        if features is None:
            features = backend.extract(gray_from_rgb(tile_rgb))
            computed += 1
            if cache is not None:
                cache.store(landmark_id, features, tile_digest=digest)
        result[landmark_id] = features
    logger.info(
        "reference features: %d tiles, %d computed, %d from cache", len(ids), computed, len(ids) - computed
    )
    return result


__all__ = ["ReferenceCache", "cache_key", "image_digest", "reference_features"]
