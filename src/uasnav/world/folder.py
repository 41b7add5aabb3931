"""A built world folder, loaded in one call: ``load_world(path) -> World``.

``World.mosaic(condition)`` reads a condition's ground mosaic from disk, or, for a condition that
was not built (any :class:`~uasnav.perturbation.Perturbation` or preset name, epochs such as
``summer-noon-clear+4y`` included) in a world with a procedural layout, renders it on demand
through the procedural renderer and caches it under ``cache/mosaics/`` in the world folder
(keyed by the builder version, the world spec, the ground condition and the epoch model). Mosaics are cached in
memory (a few at a time: one default mosaic is ~65 MB). Image-space effects of a perturbation
are *not* in the mosaic: they are applied per frame (``uasnav.image_effects``).
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import tempfile
from collections import OrderedDict
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError, UasnavError, WorldError
from uasnav.frames import GeoReference
from uasnav.perturbation import CONDITIONS, Perturbation
from uasnav.world.build_journal import BuildJournal
from uasnav.world.builder import RENDER_CACHE_DIR, ground_key, landmark_tiles
from uasnav.world.georef import MosaicGeoref
from uasnav.world.grid import Landmark, LandmarkGrid
from uasnav.world.manifest import MANIFEST_NAME, WorldManifest, read_manifest
from uasnav.world.mosaic import Mosaic
from uasnav.world.mosaic_io import (
    load_image_with_sidecar,
    read_image_rgb,
    read_sidecar,
    save_mosaic,
    sidecar_path,
)
from uasnav.world.preview import render_preview, write_preview
from uasnav.world.spec import TileGeometry

logger = logging.getLogger(__name__)

_MOSAIC_CACHE_SIZE = 3
TileKind = Literal["match", "raw"]


class World:
    """A world folder's contents (see ``uasnav.world.manifest`` for the files)."""

    def __init__(self, root: Path, manifest: WorldManifest) -> None:
        self.root = root
        self.manifest = manifest
        self.grid: LandmarkGrid = manifest.grid.grid()
        o = manifest.origin
        self.georef = GeoReference(o.latitude_deg, o.longitude_deg, o.altitude_m)
        self.tile_spec: TileGeometry = manifest.tiles
        self._mosaics: OrderedDict[str, Mosaic] = OrderedDict()
        self._tiles: dict[tuple[str, str], NDArray[np.uint8]] = {}
        self._layout: Any = None

    def __repr__(self) -> str:
        return f"World({self.manifest.name!r}, {self.root}, {len(self.condition_names)} conditions, grid {self.grid.rows}x{self.grid.cols})"

    # --- facts ------------------------------------------------------------------------------

    @property
    def name(self) -> str:
        return self.manifest.name

    @property
    def condition_names(self) -> tuple[str, ...]:
        """Conditions with a mosaic on disk, in build order (the reference first)."""
        return tuple(record.name for record in self.manifest.conditions)

    @property
    def reference_condition(self) -> Perturbation:
        record = self.manifest.condition(self.manifest.reference_condition)
        if record is None:  # pragma: no cover - the builder always writes it
            raise WorldError(f"{self.root}: the reference condition is missing from {MANIFEST_NAME}")
        return record.perturbation

    @property
    def has_layout(self) -> bool:
        return self.manifest.layout is not None

    @property
    def gsd_m(self) -> float:
        return self.manifest.gsd_m

    @property
    def area_bounds_enu_m(self) -> tuple[float, float, float, float]:
        return self.manifest.area_bounds_enu_m

    @property
    def mosaic_georef(self) -> MosaicGeoref:
        """The georeference shared by every mosaic of this world (from the reference sidecar)."""
        reference = self.manifest.condition(self.manifest.reference_condition)
        if reference is None:  # pragma: no cover - the builder always writes it
            raise WorldError(f"{self.root}: the reference condition is missing from {MANIFEST_NAME}")
        return read_sidecar(sidecar_path(self.root / reference.mosaic)).georef()

    def layout(self) -> Any:
        """The procedural layout (``uasnav.world.procedural.Layout``), loaded on first use."""
        if self.manifest.layout is None:
            raise WorldError(
                f"world {self.name!r} was built from a {self.manifest.source_kind} source and has no procedural layout"
            )
        if self._layout is None:
            from uasnav.world.procedural import Layout

            self._layout = Layout.load(self.root / self.manifest.layout)
        return self._layout

    # --- mosaics ----------------------------------------------------------------------------

    def resolve_condition(self, condition: str | Perturbation | None) -> Perturbation:
        """A condition name (built or preset) or a Perturbation, as a Perturbation."""
        if condition is None:
            return self.reference_condition
        if isinstance(condition, Perturbation):
            return condition
        record = self.manifest.condition(condition)
        if record is not None:
            return record.perturbation
        if condition in CONDITIONS:
            return CONDITIONS[condition]
        raise ConfigError(
            f"unknown condition {condition!r}; this world has {', '.join(self.condition_names)} "
            f"(and renders any of: {', '.join(sorted(CONDITIONS))})"
        )

    def clear_cache(self) -> None:
        """Drop the in-memory mosaics and tiles (each default mosaic is ~65 MB)."""
        self._mosaics.clear()
        self._tiles.clear()

    def condition(self, name: str) -> Perturbation:
        """The Perturbation of a condition name (built in this world, or a preset)."""
        return self.resolve_condition(name)

    def mosaic(self, condition: str | Perturbation | None = None) -> Mosaic:
        """The ground mosaic of a condition (default: the reference), from disk or rendered."""
        perturbation = self.resolve_condition(condition)
        key = ground_key(perturbation)
        cached = self._mosaics.get(key)
        if cached is not None:
            self._mosaics.move_to_end(key)
            return cached
        mosaic = self._read_or_render(perturbation, key)
        self._mosaics[key] = mosaic
        while len(self._mosaics) > _MOSAIC_CACHE_SIZE:
            self._mosaics.popitem(last=False)
        return mosaic

    def _read_or_render(self, perturbation: Perturbation, key: str) -> Mosaic:
        for record in self.manifest.conditions:
            if ground_key(record.perturbation) == key:
                path = self.root / record.mosaic
                mosaic = load_image_with_sidecar(path)
                if mosaic.shape_px != tuple(self.manifest.mosaic_size_px):
                    raise WorldError(
                        f"{path} is {mosaic.shape_px} px but {MANIFEST_NAME} says {self.manifest.mosaic_size_px}; rebuild the world"
                    )
                return mosaic
        if not self.has_layout:
            raise WorldError(
                f"world {self.name!r} (from a {self.manifest.source_kind} source) has only the conditions "
                f"{', '.join(self.condition_names)}; condition {perturbation.name!r} cannot be rendered without a "
                "procedural layout"
            )
        cache_path = self._render_cache_path(perturbation)
        if cache_path.is_file():
            try:
                cached = load_image_with_sidecar(cache_path)
                if cached.shape_px == tuple(self.manifest.mosaic_size_px):
                    return cached
            except (OSError, ValueError, UasnavError) as error:
                logger.warning("ignoring unreadable cached mosaic %s: %s", cache_path, error)
        from uasnav.world.procedural import render_ground

        logger.info("rendering condition %r of world %r on demand", perturbation.name, self.name)
        image = render_ground(
            self.layout(),
            perturbation.ground,
            latitude_deg=self.georef.latitude_deg,
            longitude_deg=self.georef.longitude_deg,
        )
        mosaic = Mosaic(image, self.mosaic_georef, attribution=self.manifest.attribution)
        return self._cache_rendered(mosaic, cache_path)

    def _render_cache_path(self, perturbation: Perturbation) -> Path:
        """Where an on-demand mosaic of ``perturbation`` is cached: keyed by everything that draws it."""
        from uasnav.world.builder import BUILDER_VERSION
        from uasnav.world.procedural.epoch_model import DEFAULT_EPOCH_MODEL

        # The model draws every ground now (the map's lean, the day, the season), not epochs alone.
        parts = [
            str(BUILDER_VERSION),
            self.manifest.spec.model_dump_json(),
            ground_key(perturbation),
            DEFAULT_EPOCH_MODEL.key(),
        ]
        digest = hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]
        safe = re.sub(r"[^A-Za-z0-9_.+-]", "_", perturbation.name)[:80]
        return self.root / RENDER_CACHE_DIR / f"{safe}-{digest}.{self.manifest.spec.mosaic_format}"

    def _cache_rendered(self, mosaic: Mosaic, path: Path) -> Mosaic:
        """Write an on-demand mosaic to the folder's cache and return it as read back.

        Reading it back makes this process see exactly what later processes read from the cache
        (a JPEG round trip), so a sweep's runs agree whichever rendered the mosaic. A folder that
        cannot be written keeps nothing and returns the rendered mosaic.
        """
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            journal = BuildJournal(self.root)
            if journal.exists():  # a rebuild deletes it, and nothing that is not the build's
                journal.will_write(path, sidecar_path(path))
            with tempfile.TemporaryDirectory(dir=path.parent, prefix=".tmp-") as scratch:
                staged = save_mosaic(
                    mosaic, Path(scratch) / path.name, jpeg_quality=self.manifest.spec.jpeg_quality
                )
                os.replace(sidecar_path(staged), sidecar_path(path))
                os.replace(staged, path)
            return load_image_with_sidecar(path)
        except OSError as error:
            logger.warning(
                "could not cache the rendered mosaic in %s (%s); rendering again next time", path, error
            )
            return mosaic

    # --- landmarks --------------------------------------------------------------------------

    def landmark(self, key: Landmark | int | str) -> Landmark:
        return key if isinstance(key, Landmark) else self.grid.landmark(key)

    def landmark_tile(
        self,
        landmark: Landmark | int | str,
        *,
        condition: str | Perturbation | None = None,
        kind: TileKind = "match",
    ) -> NDArray[np.uint8]:
        """A landmark's tile, RGB ``uint8 [H, W, 3]`` (``kind`` "match" 640x480 or "raw" 1280x720 by default).

        The reference condition's tiles are read from disk once and returned read-only (copy
        before drawing on them); other conditions are cut from their mosaic with the same geometry.
        """
        if kind not in ("match", "raw"):
            raise ConfigError(f"tile kind must be 'match' or 'raw', got {kind!r}")
        lm = self.landmark(landmark)
        perturbation = self.resolve_condition(condition)
        if ground_key(perturbation) == ground_key(self.reference_condition):
            cache_key = (lm.id, kind)
            tile = self._tiles.get(cache_key)
            if tile is None:
                record = self.manifest.landmarks[lm.index]
                tile = read_image_rgb(self.root / (record.match_tile if kind == "match" else record.raw_tile))
                tile.flags.writeable = False
                self._tiles[cache_key] = tile
            return tile
        raw, match = landmark_tiles(self.mosaic(perturbation), lm.center_enu_m, self.tile_spec)
        return match if kind == "match" else raw

    # --- reporting --------------------------------------------------------------------------

    def summary(self) -> str:
        """A human-readable multi-line summary (what ``uasnav world show`` prints)."""
        m = self.manifest
        w_px, h_px = m.mosaic_size_px
        e0, n0, e1, n1 = m.area_bounds_enu_m
        me0, mn0, me1, mn1 = m.mosaic_bounds_enu_m
        mosaics = sorted({record.mosaic for record in m.conditions})
        lines = [
            f"world        {m.name} ({m.source_kind}, seed {m.spec.seed}, schema v{m.schema_version}, uasnav {m.uasnav_version})",
            f"folder       {self.root}",
            f"origin       lat {m.origin.latitude_deg:.7f} deg, lon {m.origin.longitude_deg:.7f} deg, alt {m.origin.altitude_m:g} m",
            f"mosaic       {w_px} x {h_px} px at {m.gsd_m:g} m/px = {w_px * m.gsd_m:g} m x {h_px * m.gsd_m:g} m "
            f"(ENU east {me0:g}..{me1:g}, north {mn0:g}..{mn1:g}); CRS local ENU, north-up",
            f"area         {e1 - e0:g} m x {n1 - n0:g} m (east {e0:g}..{e1:g}, north {n0:g}..{n1:g})",
            f"grid         {self.grid.rows} x {self.grid.cols} landmarks, {self.grid.spacing_east_m:g} m east-west x "
            f"{self.grid.spacing_north_m:g} m north-south; r0c0 at {self.grid.landmark(0).center_enu_m}, "
            f"r{self.grid.rows - 1}c{self.grid.cols - 1} at {self.grid.landmark(self.grid.size - 1).center_enu_m}",
            f"tiles        raw {m.tiles.raw_size_px[0]}x{m.tiles.raw_size_px[1]} px over {m.tiles.raw_footprint_m[0]:g} m x "
            f"{m.tiles.raw_footprint_m[1]:g} m; match {m.tiles.match_size_px[0]}x{m.tiles.match_size_px[1]} px over "
            f"{m.tiles.match_footprint_m[0]:g} m x {m.tiles.match_footprint_m[1]:g} m",
            f"conditions   {len(m.conditions)} ({len(mosaics)} ground mosaics); reference {m.reference_condition!r}",
        ]
        lines.extend(f"  - {record.name:<28} {record.mosaic}" for record in m.conditions)
        lines.append(f"layout       {m.layout or '(none: single-condition imagery world)'}")
        if m.attribution:
            lines.append(f"attribution  {m.attribution}")
        if m.build_timings_s:
            lines.append("build        " + ", ".join(f"{k} {v:.2f} s" for k, v in m.build_timings_s.items()))
        return "\n".join(lines)

    def write_preview(self, path: str | Path | None = None) -> Path:
        """(Re)write the preview PNG (default: the folder's ``preview.png``)."""
        target = Path(path) if path is not None else self.root / self.manifest.preview
        image = render_preview(
            self.mosaic(), self.grid, self.area_bounds_enu_m, tile_footprint_m=self.tile_spec.raw_footprint_m
        )
        return write_preview(image, target)


def load_world(path: str | Path) -> World:
    """The world in folder ``path`` (or the folder of a ``world.json`` path)."""
    root = Path(path)
    if root.name == MANIFEST_NAME and root.is_file():
        root = root.parent
    return World(root, read_manifest(root))


__all__ = ["TileKind", "World", "load_world"]
