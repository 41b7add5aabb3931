"""Build a world folder from a :class:`~uasnav.world.spec.WorldSpec` (``uasnav world build``).

Steps (each timed into the manifest's ``build_timings_s``):

1. ``source``: the procedural layout is generated (and saved under ``layout/``), or the mosaic file
   is read, or the XYZ tiles are fetched;
2. ``render`` / ``resample``: one ground mosaic per distinct ground condition, on the world's
   north-up ENU grid centred on the origin (area + margin on every side);
3. ``write_mosaics``: each mosaic with its JSON sidecar (on a background thread, overlapping the
   next render; its time is the writer's own, so the steps can sum to more than ``total``);
4. ``tiles``: the reference condition's landmark tiles (raw and matching);
5. ``preview`` and ``manifest`` (written last: a folder without ``world.json`` is not a world).
"""

from __future__ import annotations

import logging
import math
import shutil
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from uasnav import __version__
from uasnav.errors import ConfigError, WorldError
from uasnav.frames import GeoReference
from uasnav.perturbation import CONDITIONS, Perturbation
from uasnav.world.georef import MosaicGeoref
from uasnav.world.manifest import (
    MANIFEST_NAME,
    ConditionRecord,
    LandmarkRecord,
    OriginRecord,
    WorldManifest,
    write_manifest,
)
from uasnav.world.mosaic import Mosaic
from uasnav.world.mosaic_io import load_mosaic, save_mosaic, write_image_rgb
from uasnav.world.preview import render_preview, write_preview
from uasnav.world.spec import DEFAULT_ORIGIN_DEG, TileGeometry, WorldSpec, check_grid_fits

logger = logging.getLogger(__name__)

_DEFAULT_PROCEDURAL_AREA_M = (400.0, 300.0)
_DEFAULT_PROCEDURAL_GSD_M = 0.1
_WORLD_SUBDIRS = ("mosaics", "tiles", "layout")
# What a build writes; a folder holding only these (and no manifest) is an interrupted build.
_WORLD_ENTRIES = {*_WORLD_SUBDIRS, "preview.png", MANIFEST_NAME, MANIFEST_NAME + ".tmp", "cache"}


def ground_key(perturbation: Perturbation) -> str:
    """Conditions with equal keys have the same ground appearance (they share a mosaic)."""
    return perturbation.ground.model_dump_json()


def world_georef(
    origin: GeoReference, extent_m: tuple[float, float], gsd_m: float
) -> tuple[MosaicGeoref, tuple[int, int]]:
    """The world mosaic grid: north-up, ``extent_m`` rounded to whole pixels, centred on the origin."""
    width_px = round(extent_m[0] / gsd_m)
    height_px = round(extent_m[1] / gsd_m)
    georef = MosaicGeoref(
        gsd_m=gsd_m,
        top_left_east_m=-width_px * gsd_m / 2.0,
        top_left_north_m=height_px * gsd_m / 2.0,
        origin=origin,
    )
    return georef, (width_px, height_px)


def landmark_tiles(
    mosaic: Mosaic, center_enu_m: tuple[float, float], tiles: TileGeometry
) -> tuple[np.ndarray, np.ndarray]:
    """(raw, match) RGB tiles of a landmark: north-up views of the tile footprints."""
    east, north = center_enu_m
    raw = mosaic.view(east, north, footprint_m=tiles.raw_footprint_m, size_px=tiles.raw_size_px)
    match = mosaic.view(east, north, footprint_m=tiles.match_footprint_m, size_px=tiles.match_size_px)
    return raw, match


def _check_tiles_inside(spec: WorldSpec, extent_m: tuple[float, float]) -> None:
    grid = spec.grid.grid()
    reach_e, reach_n = spec.tiles.reach_m
    corners = (grid.landmark(0), grid.landmark(grid.size - 1))
    east_need = max(abs(lm.center_east_m) for lm in corners) + reach_e
    north_need = max(abs(lm.center_north_m) for lm in corners) + reach_n
    if east_need > extent_m[0] / 2.0 + 1e-6 or north_need > extent_m[1] / 2.0 + 1e-6:
        raise ConfigError(
            f"landmark tiles ({spec.tiles.raw_footprint_m[0]:g} m x {spec.tiles.raw_footprint_m[1]:g} m) of the edge "
            f"landmarks reach {east_need:g} m east-west and {north_need:g} m north-south of the origin, beyond the "
            f"mosaic's {extent_m[0] / 2:g} m x {extent_m[1] / 2:g} m half extents; increase margin_m (now {spec.margin_m:g})"
        )


def _prepare_folder(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise WorldError(f"--out {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        names = {p.name for p in out.iterdir()}
        if (out / MANIFEST_NAME).is_file():
            if not overwrite:
                raise WorldError(f"{str(out)!r} already holds a world; pass --force to rebuild it")
        elif not names <= _WORLD_ENTRIES:
            raise WorldError(
                f"--out {str(out)!r} is not empty and not a world folder; choose an empty or new folder"
            )
        # Rebuilding (or an interrupted build): remove what a build wrote, so no stale condition survives.
        (out / MANIFEST_NAME).unlink(missing_ok=True)
        for name in _WORLD_SUBDIRS:
            shutil.rmtree(out / name, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)


class _Timer:
    def __init__(self) -> None:
        self.timings_s: dict[str, float] = {}

    def add(self, name: str, start_s: float) -> None:
        self.timings_s[name] = self.timings_s.get(name, 0.0) + time.perf_counter() - start_s


def build_world(
    spec: WorldSpec, out_dir: str | Path, *, overwrite: bool = True, progress: bool = False
) -> Path:
    """Build the world folder for ``spec`` into ``out_dir``; returns the folder (see module docstring).

    ``overwrite`` allows rebuilding over an existing world folder (never over other files);
    ``progress`` shows a tqdm bar over the steps.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise WorldError(f"--out {str(out)!r} exists and is not a folder")
    timer = _Timer()
    total_start = time.perf_counter()

    perturbations = [CONDITIONS[name] for name in spec.conditions]
    groups: dict[str, list[Perturbation]] = {}
    for p in perturbations:
        groups.setdefault(ground_key(p), []).append(p)
    steps = 1 + len(groups) + spec.grid.rows * spec.grid.cols // 10 + 2

    source_mosaic: Mosaic | None = None
    layout: Any = None
    start = time.perf_counter()
    if spec.source.kind == "procedural":
        lat, lon = (
            (spec.origin_latitude_deg, spec.origin_longitude_deg)
            if spec.origin_latitude_deg is not None and spec.origin_longitude_deg is not None
            else DEFAULT_ORIGIN_DEG
        )
        origin = GeoReference(lat, lon, spec.origin_altitude_m)
        gsd_m = spec.gsd_m or _DEFAULT_PROCEDURAL_GSD_M
        area = (
            (spec.area_width_m, spec.area_height_m)
            if spec.area_width_m is not None and spec.area_height_m is not None
            else _DEFAULT_PROCEDURAL_AREA_M
        )
        attribution = None
    else:
        given_origin = (
            GeoReference(spec.origin_latitude_deg, spec.origin_longitude_deg, spec.origin_altitude_m)
            if spec.origin_latitude_deg is not None and spec.origin_longitude_deg is not None
            else None
        )
        if spec.source.kind == "mosaic":
            source_mosaic = load_mosaic(spec.source.path)
            # The world's ENU origin: the spec's, else the imagery's centre (a sidecar's own origin
            # may be its corner).
            source_mosaic = source_mosaic.rebased(
                given_origin or GeoReference(*source_mosaic.center_latlon())
            )
            origin = source_mosaic.georef.origin
            # Re-fitting a georeference leaves float dust (0.4999999998): keep 9 significant digits.
            gsd_m = spec.gsd_m or float(f"{source_mosaic.gsd_m:.9g}")
            attribution = source_mosaic.attribution
            imagery_bounds = _inner_bounds(source_mosaic)
            imagery_size_m = source_mosaic.size_m
        else:
            # Tiles: the geometry follows from the box, so it is checked before any request.
            from uasnav.world.xyz_tiles import bbox_bounds_enu_m, native_gsd_m

            src = spec.source
            lat_c, lon_c = src.bbox.center_deg
            origin = given_origin or GeoReference(lat_c, lon_c)
            gsd_m = spec.gsd_m or float(f"{native_gsd_m(lat_c, src.zoom, src.tiles.tile_size_px):.9g}")
            attribution = src.tiles.attribution or None
            imagery_bounds = bbox_bounds_enu_m(src.bbox, origin)
            imagery_size_m = (imagery_bounds[2] - imagery_bounds[0], imagery_bounds[3] - imagery_bounds[1])
        if spec.area_width_m is not None and spec.area_height_m is not None:
            area = (spec.area_width_m, spec.area_height_m)
        else:
            # The largest area centred on the origin that leaves the margin on the imagery, in
            # whole half-pixels so that the world grid (whole pixels) stays on the imagery.
            e0, n0, e1, n1 = imagery_bounds
            half_e = math.floor(min(e1, -e0) / gsd_m * 2.0 + 1e-9) * gsd_m / 2.0
            half_n = math.floor(min(n1, -n0) / gsd_m * 2.0 + 1e-9) * gsd_m / 2.0
            area = (2.0 * (half_e - spec.margin_m), 2.0 * (half_n - spec.margin_m))
            if area[0] <= 0 or area[1] <= 0:
                raise ConfigError(
                    f"the imagery ({imagery_size_m[0]:.0f} m x {imagery_size_m[1]:.0f} m) is smaller than "
                    f"twice margin_m={spec.margin_m:g}; use a smaller margin or larger imagery"
                )
    check_grid_fits(spec.grid, area[0], area[1])
    extent = (area[0] + 2.0 * spec.margin_m, area[1] + 2.0 * spec.margin_m)
    if spec.source.kind != "procedural":
        e0, n0, e1, n1 = imagery_bounds
        if extent[0] / 2.0 > min(e1, -e0) + 1e-6 or extent[1] / 2.0 > min(n1, -n0) + 1e-6:
            raise ConfigError(
                f"area {area[0]:g} m x {area[1]:g} m plus margin_m={spec.margin_m:g} on each side needs "
                f"{extent[0]:g} m x {extent[1]:g} m centred on the origin, more than the imagery covers (east "
                f"{e0:.1f}..{e1:.1f} m, north {n0:.1f}..{n1:.1f} m); use a smaller area or margin"
            )
    _check_tiles_inside(spec, extent)
    georef, size_px = world_georef(origin, extent, gsd_m)
    layout_rel: str | None = None
    # Inputs are checked and imagery read before anything is written or a progress bar drawn.
    _prepare_folder(out, overwrite)
    bar = tqdm(total=steps, desc=f"world {spec.name}", unit="step", disable=not progress, leave=False)
    try:
        if spec.source.kind == "procedural":
            from uasnav.world.procedural import LayoutSpec, generate_layout

            bar.set_postfix_str("layout")
            layout_spec = LayoutSpec(
                width_m=size_px[0] * gsd_m,
                height_m=size_px[1] * gsd_m,
                gsd_m=gsd_m,
                seed=spec.seed,
                **spec.source.layout,
            )
            layout = generate_layout(layout_spec)
            layout_rel = "layout"
            layout.save(out / layout_rel)
        timer.add("source", start)
        bar.update(1)

        # One mosaic per distinct ground; image-space-only variants share it.
        records: list[ConditionRecord] = []
        reference: Mosaic | None = None
        reference_key = ground_key(CONDITIONS[spec.reference_condition])

        def write(mosaic: Mosaic, path: Path) -> None:
            begin = time.perf_counter()
            save_mosaic(mosaic, path, jpeg_quality=spec.jpeg_quality)
            timer.add("write_mosaics", begin)

        pending: Future[None] | None = None
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="uasnav-world-writer") as writer:
            for key, members in groups.items():
                name = members[0].name
                bar.set_postfix_str(name)
                start = time.perf_counter()
                if layout is not None:
                    from uasnav.world.procedural import render_ground

                    image = render_ground(
                        layout,
                        members[0].ground,
                        latitude_deg=origin.latitude_deg,
                        longitude_deg=origin.longitude_deg,
                    )
                    if image.shape[:2] != (size_px[1], size_px[0]):
                        raise WorldError(
                            f"procedural renderer returned {image.shape} for condition {name!r}, expected "
                            f"({size_px[1]}, {size_px[0]}, 3)"
                        )
                    mosaic = Mosaic(image, georef)
                    timer.add("render", start)
                elif spec.source.kind == "tiles":
                    from uasnav.world.xyz_tiles import TileFetcher

                    bar.set_postfix_str("fetching tiles")
                    src = spec.source
                    fetched = TileFetcher(src.tiles, src.fetch).mosaic(
                        src.bbox, src.zoom, target=(georef, size_px)
                    )
                    mosaic = Mosaic(fetched.image_rgb, georef, attribution=attribution)
                    timer.add("resample", start)
                else:
                    if source_mosaic is None:  # pragma: no cover - guarded by the spec
                        raise WorldError("no source mosaic")
                    e0 = georef.top_left_east_m
                    n1 = georef.top_left_north_m
                    mosaic = source_mosaic.crop(
                        e0, n1 - size_px[1] * gsd_m, e0 + size_px[0] * gsd_m, n1, gsd_m=gsd_m
                    )
                    mosaic = Mosaic(mosaic.image_rgb, georef, attribution=attribution)
                    timer.add("resample", start)
                rel = f"mosaics/{name}.{spec.mosaic_format}"
                # Encode and write on a background thread while the next ground renders; at most one
                # write in flight, so at most one extra mosaic is held in memory.
                if pending is not None:
                    pending.result()
                pending = writer.submit(write, mosaic, out / rel)
                records.extend(ConditionRecord(name=p.name, perturbation=p, mosaic=rel) for p in members)
                if key == reference_key:
                    reference = mosaic
                bar.update(1)
            if pending is not None:
                pending.result()
        if reference is None:  # pragma: no cover - the spec requires the reference condition
            raise WorldError(f"reference condition {spec.reference_condition!r} was not built")

        start = time.perf_counter()
        bar.set_postfix_str("landmark tiles")
        grid = spec.grid.grid()
        landmark_records: list[LandmarkRecord] = []
        for i, landmark in enumerate(grid.landmarks):
            raw, match = landmark_tiles(reference, landmark.center_enu_m, spec.tiles)
            raw_rel = f"tiles/raw/{landmark.id}.{spec.tile_format}"
            match_rel = f"tiles/match/{landmark.id}.{spec.tile_format}"
            write_image_rgb(raw, out / raw_rel, jpeg_quality=spec.jpeg_quality)
            write_image_rgb(match, out / match_rel, jpeg_quality=spec.jpeg_quality)
            landmark_records.append(
                LandmarkRecord(
                    id=landmark.id,
                    index=landmark.index,
                    row=landmark.row,
                    col=landmark.col,
                    center_east_m=landmark.center_east_m,
                    center_north_m=landmark.center_north_m,
                    raw_tile=raw_rel,
                    match_tile=match_rel,
                    raw_bounds_enu_m=_bounds(landmark.center_enu_m, spec.tiles.raw_footprint_m),
                    match_bounds_enu_m=_bounds(landmark.center_enu_m, spec.tiles.match_footprint_m),
                )
            )
            if i % 10 == 9:
                bar.update(1)
        timer.add("tiles", start)

        area_bounds = (-area[0] / 2.0, -area[1] / 2.0, area[0] / 2.0, area[1] / 2.0)
        start = time.perf_counter()
        bar.set_postfix_str("preview")
        preview = render_preview(reference, grid, area_bounds, tile_footprint_m=spec.tiles.raw_footprint_m)
        write_preview(preview, out / "preview.png")
        timer.add("preview", start)
        bar.update(1)

        timer.timings_s["total"] = time.perf_counter() - total_start
        manifest = WorldManifest(
            uasnav_version=__version__,
            name=spec.name,
            source_kind=spec.source.kind,
            spec=_without_secrets(spec),
            origin=OriginRecord(
                latitude_deg=origin.latitude_deg,
                longitude_deg=origin.longitude_deg,
                altitude_m=origin.altitude_m,
            ),
            gsd_m=gsd_m,
            mosaic_size_px=size_px,
            area_bounds_enu_m=area_bounds,
            mosaic_bounds_enu_m=reference.bounds_enu_m(),
            grid=spec.grid,
            tiles=spec.tiles,
            reference_condition=spec.reference_condition,
            conditions=tuple(records),
            landmarks=tuple(landmark_records),
            layout=layout_rel,
            attribution=attribution,
            build_timings_s={k: round(v, 4) for k, v in timer.timings_s.items()},
        )
        write_manifest(manifest, out)
        bar.update(1)
        logger.info("built world %r in %s (%.1f s)", spec.name, out, timer.timings_s["total"])
        return out
    finally:
        bar.close()


def _bounds(
    center_enu_m: tuple[float, float], footprint_m: tuple[float, float]
) -> tuple[float, float, float, float]:
    (e, n), (w, h) = center_enu_m, footprint_m
    return (e - w / 2.0, n - h / 2.0, e + w / 2.0, n + h / 2.0)


def _without_secrets(spec: WorldSpec) -> WorldSpec:
    """The spec as stored in the manifest: a tile service's API key is replaced by ``***``."""
    if spec.source.kind != "tiles" or not spec.source.tiles.api_key:
        return spec
    data = spec.model_dump()
    data["source"]["tiles"]["api_key"] = "***"
    return WorldSpec.model_validate(data)


def _inner_bounds(mosaic: Mosaic) -> tuple[float, float, float, float]:
    """ENU bounds of the largest north-up rectangle on a (possibly slightly rotated) mosaic."""
    e0, n0, e1, n1 = mosaic.bounds_enu_m()
    psi = abs(math.remainder(mosaic.georef.rotation_rad, math.pi / 2))
    # A small rotation shaves ~ extent * sin(psi) off each side; shrink generously by that.
    shave_e = (n1 - n0) * math.sin(psi)
    shave_n = (e1 - e0) * math.sin(psi)
    return (e0 + shave_e, n0 + shave_n, e1 - shave_e, n1 - shave_n)


__all__ = ["build_world", "ground_key", "landmark_tiles", "world_georef"]
