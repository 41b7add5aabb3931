"""Build a world folder from a :class:`~uasnav.world.spec.WorldSpec` (``uasnav world build``).

Steps (each timed into the manifest's ``build_timings_s``; times summed over processes, so the
steps can sum to more than ``total``):

1. ``source``: the procedural layout is generated, or the mosaic file is read, or the XYZ tiles
   are fetched;
2. ``render`` / ``resample``: one ground mosaic per distinct ground condition, on the world's
   north-up ENU grid centred on the origin (area + margin on every side);
3. ``write_mosaics``: each mosaic with its JSON sidecar;
4. ``tiles``: the reference condition's landmark tiles (raw and matching); ``preview``;
   ``save_layout`` (the procedural layout under ``layout/``);
5. ``manifest`` (written last: a folder without ``world.json`` is not a world).

Procedural worlds render in forked processes (``workers``, default up to 2), see
:func:`_render_procedural`: ``changed_layout`` is the parent's time for the flight epoch and its
render caches, ``workers_cpu`` the workers' CPU time. Imagery worlds resample in-process, writing
on a background thread while the next ground resamples.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import os
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from uasnav import __version__
from uasnav.errors import ConfigError, WorldError
from uasnav.frames import GeoReference
from uasnav.perturbation import CONDITIONS, Perturbation
from uasnav.signals import init_worker, signals_blocked
from uasnav.world.build_journal import (
    BuildJournal,
    files_under,
    recorded_paths,
    remove_recorded,
    start_journal,
)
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
from uasnav.world.mosaic_io import load_mosaic, save_mosaic, sidecar_path, write_image_rgb
from uasnav.world.preview import render_preview, write_preview
from uasnav.world.spec import (
    DEFAULT_ORIGIN_DEG,
    DEFAULT_PROCEDURAL_AREA_M,
    DEFAULT_PROCEDURAL_GSD_M,
    TileGeometry,
    WorldSpec,
    check_grid_fits,
    check_tile_resolution,
    check_world_raster,
)

logger = logging.getLogger(__name__)

# Render processes when ``build_world(workers=None)``: set to 1 to render in-process (e.g. in a
# process whose other threads must not be forked).
WORKERS_ENV = "UASNAV_WORLD_WORKERS"
#: Bump when the builder draws the same spec differently; cached worlds of older versions are
#: rebuilt (see :func:`stale_reason`). 2: layouts with surface and canopy height rasters; 3: the map
#: an orthophoto with its own lean and resolution, days (cars, clutter), seasons (lawns, leaves), courts;
#: 4: sunflecks in leafy crowns' shadows that move with the sun (not solid ellipses).
BUILDER_VERSION = 4
#: Mosaics rendered on demand (conditions and epochs not built) are cached here by ``World.mosaic``.
RENDER_CACHE_DIR = "cache/mosaics"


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


def check_build_folder(out: Path, overwrite: bool) -> bool:
    """Whether ``out`` holds an earlier build to clear first (False: new or empty); WorldError when
    it may not take a build: a file, or a folder of files no build wrote (named), or a world
    without ``overwrite``. Writes nothing (``uasnav world build`` calls it before taking the
    folder's lock)."""
    if out.exists() and not out.is_dir():
        raise WorldError(f"--out {str(out)!r} exists and is not a folder")
    if not (out.is_dir() and files_under(out)):
        return False
    has_manifest = (out / MANIFEST_NAME).is_file()
    if recorded_paths(out) is None:
        if has_manifest:
            raise WorldError(
                f"--out {str(out)!r} holds a world built by an older uasnav, which kept no record of the "
                "files it wrote, so none is deleted; remove the folder yourself, or build into a new one"
            )
        files = files_under(out)
        shown = ", ".join(files[:8]) + (f" and {len(files) - 8} more" if len(files) > 8 else "")
        raise WorldError(
            f"--out {str(out)!r} holds files that no world build wrote ({shown}); "
            "choose an empty or new folder"
        )
    if has_manifest and not overwrite:
        raise WorldError(f"{str(out)!r} already holds a world; pass --force to rebuild it")
    return True


def _prepare_folder(out: Path, overwrite: bool) -> BuildJournal:
    """Make ``out`` ready for a build: new, empty, or a build's own (its journal); never a user's files.

    A folder an earlier build wrote (its journal, ``build_journal.py``) is rebuilt (``overwrite``)
    or, without a manifest, resumed: only the files the journal records are deleted first, so
    no stale condition survives and nothing else is touched. Any other non-empty folder is
    refused, naming what it holds (:func:`check_build_folder`).
    """
    if check_build_folder(out, overwrite):
        # Rebuilding (or an interrupted build): remove what a build wrote, so no stale condition survives.
        remove_recorded(out)
    out.mkdir(parents=True, exist_ok=True)
    return start_journal(out)


class _Timer:
    def __init__(self) -> None:
        self.timings_s: dict[str, float] = {}
        # CPU seconds of the parallel build's parts (for ``benchmarks/world_build.py``'s idle estimate).
        self.cpu_s: dict[str, Any] = {"flights": []}

    def add(self, name: str, start_s: float) -> None:
        self.timings_s[name] = self.timings_s.get(name, 0.0) + time.perf_counter() - start_s


def build_world(
    spec: WorldSpec,
    out_dir: str | Path,
    *,
    overwrite: bool = True,
    progress: bool = False,
    workers: int | None = None,
) -> Path:
    """Build the world folder for ``spec`` into ``out_dir``; returns the folder (see module docstring).

    ``overwrite`` allows rebuilding over an existing world folder (never over other files);
    ``progress`` shows a tqdm bar over the steps; ``workers``: processes that render procedural
    ground conditions (default: ``$UASNAV_WORLD_WORKERS``, else up to 2, the CPUs this process may
    use; 1 renders in-process; more than 1 forks, so pass 1 from a process with threads that must
    not be forked).
    The result does not depend on ``workers``: each mosaic is a pure function of layout and condition.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise WorldError(f"--out {str(out)!r} exists and is not a folder")
    if workers is not None and workers < 1:
        raise ConfigError(f"workers={workers} must be at least 1")
    timer = _Timer()
    total_start = time.perf_counter()

    perturbations = [CONDITIONS[name] for name in spec.conditions]
    groups: dict[str, list[Perturbation]] = {}
    for p in perturbations:
        groups.setdefault(ground_key(p), []).append(p)
    steps = 1 + len(groups) + 2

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
        gsd_m = spec.gsd_m or DEFAULT_PROCEDURAL_GSD_M
        area = (
            (spec.area_width_m, spec.area_height_m)
            if spec.area_width_m is not None and spec.area_height_m is not None
            else DEFAULT_PROCEDURAL_AREA_M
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
    check_tile_resolution(spec, gsd_m, area)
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
    check_world_raster(size_px, gsd_m)  # before any raster of that size is drawn
    layout_rel: str | None = None
    # Inputs are checked and imagery read before anything is written or a progress bar drawn.
    journal = _prepare_folder(out, overwrite)
    # On a terminal only (disable=None): a pipe or a log gets no carriage-return lines.
    bar = tqdm(
        total=steps, desc=f"world {spec.name}", unit="step", disable=None if progress else True, leave=False
    )
    try:
        grid = spec.grid.grid()
        landmark_records = [_landmark_record(landmark, spec) for landmark in grid.landmarks]
        area_bounds = (-area[0] / 2.0, -area[1] / 2.0, area[0] / 2.0, area[1] / 2.0)
        products = _ReferenceProducts(spec, grid, area_bounds, out, journal)
        records: list[ConditionRecord] = []
        reference_key = ground_key(CONDITIONS[spec.reference_condition])
        for members in groups.values():
            rel = f"mosaics/{members[0].name}.{spec.mosaic_format}"
            records.extend(ConditionRecord(name=p.name, perturbation=p, mosaic=rel) for p in members)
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
            layout_cpu = time.process_time()
            layout = generate_layout(layout_spec)
            timer.cpu_s["layout"] = time.process_time() - layout_cpu
            layout_rel = "layout"
            n_workers = _worker_count(workers, len(groups))
            timer.add("source", start)
            job = _ProceduralJob(
                layout=layout,
                groups=list(groups.values()),
                reference_key=reference_key,
                georef=georef,
                size_px=size_px,
                origin=origin,
                spec=spec,
                out=out,
                products=products,
            )
            _render_procedural(job, n_workers, timer, bar)
        else:
            timer.add("source", start)
            _resample_sources(
                spec,
                groups,
                source_mosaic,
                georef,
                size_px,
                attribution,
                reference_key,
                out,
                products,
                timer,
                bar,
            )
        bar.set_postfix_str("manifest")
        bar.update(1)

        timer.timings_s["total"] = time.perf_counter() - total_start
        manifest = WorldManifest(
            uasnav_version=__version__,
            builder_version=BUILDER_VERSION,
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
            mosaic_bounds_enu_m=_mosaic_bounds(georef, size_px),
            grid=spec.grid,
            tiles=spec.tiles,
            reference_condition=spec.reference_condition,
            conditions=tuple(records),
            landmarks=tuple(landmark_records),
            layout=layout_rel,
            attribution=attribution,
            build_timings_s={k: round(v, 4) for k, v in timer.timings_s.items()},
        )
        journal.will_write(out / MANIFEST_NAME, out / (MANIFEST_NAME + ".tmp"))
        write_manifest(manifest, out)
        bar.set_postfix_str("written")
        bar.update(1)
        logger.info("built world %r in %s (%.1f s)", spec.name, out, timer.timings_s["total"])
        return out
    finally:
        bar.close()


def _mosaic_bounds(georef: MosaicGeoref, size_px: tuple[int, int]) -> tuple[float, float, float, float]:
    """ENU bounding box of the world mosaic's outer pixel corners (as :meth:`Mosaic.bounds_enu_m`)."""
    w, h = size_px
    east, north = georef.enu_from_pixel(
        np.array([-0.5, w - 0.5, w - 0.5, -0.5]), np.array([-0.5, -0.5, h - 0.5, h - 0.5])
    )
    return (float(east.min()), float(north.min()), float(east.max()), float(north.max()))


def _landmark_record(landmark: Any, spec: WorldSpec) -> LandmarkRecord:
    return LandmarkRecord(
        id=landmark.id,
        index=landmark.index,
        row=landmark.row,
        col=landmark.col,
        center_east_m=landmark.center_east_m,
        center_north_m=landmark.center_north_m,
        raw_tile=f"tiles/raw/{landmark.id}.{spec.tile_format}",
        match_tile=f"tiles/match/{landmark.id}.{spec.tile_format}",
        raw_bounds_enu_m=_bounds(landmark.center_enu_m, spec.tiles.raw_footprint_m),
        match_bounds_enu_m=_bounds(landmark.center_enu_m, spec.tiles.match_footprint_m),
    )


@dataclass(frozen=True)
class _ReferenceProducts:
    """What is cut from the reference mosaic: landmark tiles and the preview."""

    spec: WorldSpec
    grid: Any
    area_bounds_enu_m: tuple[float, float, float, float]
    out: Path
    journal: BuildJournal

    def write(self, reference: Mosaic) -> dict[str, float]:
        """Write the tiles and the preview; returns their times (s)."""
        timings: dict[str, float] = {}
        start = time.perf_counter()
        quality = self.spec.jpeg_quality
        tiles = [
            (landmark, self.out / f"tiles/{kind}/{landmark.id}.{self.spec.tile_format}")
            for landmark in self.grid.landmarks
            for kind in ("raw", "match")
        ]
        self.journal.will_write(*(path for _, path in tiles))
        for landmark in self.grid.landmarks:
            raw, match = landmark_tiles(reference, landmark.center_enu_m, self.spec.tiles)
            write_image_rgb(
                raw, self.out / f"tiles/raw/{landmark.id}.{self.spec.tile_format}", jpeg_quality=quality
            )
            write_image_rgb(
                match, self.out / f"tiles/match/{landmark.id}.{self.spec.tile_format}", jpeg_quality=quality
            )
        timings["tiles"] = time.perf_counter() - start
        start = time.perf_counter()
        preview = render_preview(
            reference, self.grid, self.area_bounds_enu_m, tile_footprint_m=self.spec.tiles.raw_footprint_m
        )
        self.journal.will_write(self.out / "preview.png")
        write_preview(preview, self.out / "preview.png")
        timings["preview"] = time.perf_counter() - start
        return timings


@dataclass(frozen=True)
class _ProceduralJob:
    """Everything a render worker needs; inherited by forked workers (the layout copy-on-write)."""

    layout: Any
    groups: list[list[Perturbation]]
    reference_key: str
    georef: MosaicGeoref
    size_px: tuple[int, int]
    origin: GeoReference
    spec: WorldSpec
    out: Path
    products: _ReferenceProducts

    def render(self, index: int) -> Mosaic:
        from uasnav.world.procedural import render_ground

        members = self.groups[index]
        image = render_ground(
            self.layout,
            members[0].ground,
            latitude_deg=self.origin.latitude_deg,
            longitude_deg=self.origin.longitude_deg,
        )
        if image.shape[:2] != (self.size_px[1], self.size_px[0]):
            raise WorldError(
                f"procedural renderer returned {image.shape} for condition {members[0].name!r}, expected "
                f"({self.size_px[1]}, {self.size_px[0]}, 3)"
            )
        return Mosaic(image, self.georef)

    def mosaic_path(self, index: int) -> Path:
        return self.out / f"mosaics/{self.groups[index][0].name}.{self.spec.mosaic_format}"

    def is_reference(self, index: int) -> bool:
        return ground_key(self.groups[index][0]) == self.reference_key

    def run_task(self, index: int) -> dict[str, float]:
        """Render, write and (for the reference) cut tiles of group ``index``; -1 saves the layout."""
        if index < 0:
            start = time.perf_counter()
            layout_dir = self.out / "layout"
            self.products.journal.will_write(layout_dir / "layout.json", layout_dir / "layout.npz")
            self.layout.save(layout_dir)
            self.products.journal.record_tree(layout_dir)  # whatever else the layout wrote
            return {"save_layout": time.perf_counter() - start}
        start = time.perf_counter()
        mosaic = self.render(index)
        timings = {"render": time.perf_counter() - start}
        start = time.perf_counter()
        path = self.mosaic_path(index)
        self.products.journal.will_write(path, sidecar_path(path))
        save_mosaic(mosaic, path, jpeg_quality=self.spec.jpeg_quality)
        timings["write_mosaics"] = time.perf_counter() - start
        if self.is_reference(index):
            timings.update(self.products.write(mosaic))
        return timings


# The job of the forked render workers (set by the parent just before it forks them).
_FORK_JOB: _ProceduralJob | None = None


def _fork_task(index: int) -> tuple[int, dict[str, float], float]:
    if _FORK_JOB is None:  # pragma: no cover - set before the pool forks
        raise WorldError("render worker started without a job")
    cpu = time.process_time()
    timings = _FORK_JOB.run_task(index)
    return index, timings, time.process_time() - cpu


def _worker_count(workers: int | None, n_groups: int) -> int:
    if workers is not None and workers < 1:
        raise ConfigError(f"workers={workers} must be at least 1")
    if "fork" not in multiprocessing.get_all_start_methods():
        return 1  # workers share the layout copy-on-write, which needs fork
    available = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if workers is None and os.environ.get(WORKERS_ENV):
        value = os.environ[WORKERS_ENV]
        if not value.isdigit() or int(value) < 1:
            raise ConfigError(f"{WORKERS_ENV}={value!r} must be a whole number of at least 1")
        workers = int(value)
    wanted = workers if workers is not None else min(2, available)
    return max(1, min(wanted, n_groups))


def _task_order(job: _ProceduralJob) -> list[int]:
    """Reference (longest: tiles, preview) and layout save first, then flights grouped by epoch and leaf state.

    Grouping by leaf state lets a worker keep one cached composite; long tasks first balance the
    workers' tails.
    """
    leaf_off = {"winter-bare", "winter-snow"}
    flights = [i for i in range(len(job.groups)) if not job.is_reference(i)]
    # Epochs grouped too: a worker keeps one epoch's layout at a time (``epochs.epoch_layout``).
    flights.sort(
        key=lambda i: (job.groups[i][0].ground.epoch_years, job.groups[i][0].ground.season in leaf_off)
    )
    return [i for i in range(len(job.groups)) if job.is_reference(i)] + [-1] + flights


def _render_procedural(job: _ProceduralJob, n_workers: int, timer: _Timer, bar: Any) -> None:
    """Render and write every ground of ``job`` (and the reference products) with ``n_workers``.

    In parallel: one forked process renders the reference (base layout) and writes its tiles,
    preview and the layout archive while this process rasterises the changed (flight) epoch;
    then ``n_workers`` forked workers, sharing both layouts copy-on-write, render the flights.
    """
    order = _task_order(job)
    if n_workers <= 1:
        for index in order:
            bar.set_postfix_str("layout" if index < 0 else job.groups[index][0].name)
            _add_timings(timer, job.run_task(index))
            bar.update(1)
        return
    global _FORK_JOB
    _FORK_JOB = job
    context = multiprocessing.get_context("fork")
    first = [i for i in order if i < 0 or job.is_reference(i)]
    flights = [i for i in order if i not in first]
    cpu_children = 0.0
    parent_pid = os.getpid()
    try:
        receiver, sender = context.Pipe(duplex=False)
        # No thread of this process may run while it forks (a lock held by one would stay held).
        # Children start with the parent's signal handlers: they reset them first thing
        # (uasnav.signals), and no signal may arrive before they have.
        reference_process = context.Process(
            target=_reference_process,
            args=(first, sender, parent_pid),
            name="uasnav-world-reference",
            daemon=True,
        )
        with signals_blocked():
            reference_process.start()
        sender.close()
        try:
            # Meanwhile: the flight epochs and their render caches, once, for all workers to share.
            from uasnav.world.procedural.render import warm_caches

            start = time.perf_counter()
            epoch_cpu = time.process_time()
            epochs: dict[str, list[str]] = {}
            for i in flights:
                ground = job.groups[i][0].ground
                epochs.setdefault(ground.change.model_dump_json(), []).append(ground.season)
            for i in flights:
                ground = job.groups[i][0].ground
                seasons = epochs.pop(ground.change.model_dump_json(), None)
                if seasons is not None:
                    warm_caches(job.layout.changed(ground.change), seasons)
            timer.add("changed_layout", start)
            timer.cpu_s["epochs"] = time.process_time() - epoch_cpu
            if flights:
                with signals_blocked():
                    pool = context.Pool(
                        min(n_workers, len(flights)), initializer=init_worker, initargs=(parent_pid,)
                    )
                with pool:  # leaving it (also on SIGINT/SIGTERM in this process) terminates the workers
                    for index, timings, cpu_s in pool.imap_unordered(_fork_task, flights, chunksize=1):
                        _add_timings(timer, timings)
                        cpu_children += cpu_s
                        timer.cpu_s["flights"].append(cpu_s)
                        bar.set_postfix_str(job.groups[index][0].name)
                        bar.update(1)
            # The reference process's last steps (tiles, preview, layout), shown as each ends.
            bar.set_postfix_str("reference tiles and preview")
            while True:
                result = receiver.recv()
                if not (isinstance(result, tuple) and len(result) == 2 and result[0] == _STEP_DONE):
                    break
                bar.set_postfix_str(
                    "layout saved" if result[1] < 0 else "reference tiles and preview written"
                )
                bar.update(1)
        except EOFError:
            result = WorldError(
                f"the reference render process died (exit code {reference_process.exitcode}); "
                "is the machine out of memory? try --workers 1"
            )
        except BaseException:
            # Interrupted (a signal raised here) or failed: the reference render is not needed.
            reference_process.terminate()
            raise
        finally:
            reference_process.join(timeout=60.0)
            if reference_process.is_alive():  # pragma: no cover - only after an error above
                reference_process.kill()
                reference_process.join(timeout=10.0)
            receiver.close()
    finally:
        _FORK_JOB = None
    if isinstance(result, BaseException):
        raise result
    timings, cpu_s = result
    _add_timings(timer, timings)
    cpu_children += cpu_s
    timer.cpu_s["reference"] = cpu_s
    timer.timings_s["workers_cpu"] = cpu_children
    logger.debug(
        "rendered %d grounds in %d workers (%.1f s CPU)",
        len(job.groups),
        n_workers,
        cpu_children,
        extra={"uasnav_build_cpu_s": dict(timer.cpu_s, workers=n_workers)},
    )


def _add_timings(timer: _Timer, timings: dict[str, float]) -> None:
    for name, seconds in timings.items():
        timer.timings_s[name] = timer.timings_s.get(name, 0.0) + seconds


#: what the reference process sends after each of its steps (then its timings, or an error)
_STEP_DONE = "step-done"


def _reference_process(indices: list[int], sender: Any, parent_pid: int) -> None:
    """Body of the forked reference process: run ``indices``, send (timings, CPU s) or the error."""
    init_worker(parent_pid)
    try:
        if _FORK_JOB is None:  # pragma: no cover - set before the fork
            raise WorldError("reference process started without a job")
        cpu = time.process_time()
        timings: dict[str, float] = {}
        for index in indices:
            for name, seconds in _FORK_JOB.run_task(index).items():
                timings[name] = timings.get(name, 0.0) + seconds
            sender.send((_STEP_DONE, index))  # the parent's progress bar moves on
        sender.send((timings, time.process_time() - cpu))
    except BaseException as error:  # sent to the parent, which raises it
        sender.send(error)
    finally:
        sender.close()


def _resample_sources(
    spec: WorldSpec,
    groups: dict[str, list[Perturbation]],
    source_mosaic: Mosaic | None,
    georef: MosaicGeoref,
    size_px: tuple[int, int],
    attribution: str | None,
    reference_key: str,
    out: Path,
    products: _ReferenceProducts,
    timer: _Timer,
    bar: Any,
) -> None:
    """Resample a mosaic file or fetched tiles onto the world grid, once per ground group."""
    gsd_m = georef.gsd_m
    reference: Mosaic | None = None

    def write(mosaic: Mosaic, path: Path) -> None:
        begin = time.perf_counter()
        products.journal.will_write(path, sidecar_path(path))
        save_mosaic(mosaic, path, jpeg_quality=spec.jpeg_quality)
        timer.add("write_mosaics", begin)

    pending: Future[None] | None = None
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="uasnav-world-writer") as writer:
        for key, members in groups.items():
            name = members[0].name
            bar.set_postfix_str(name)
            start = time.perf_counter()
            if spec.source.kind == "tiles":
                from uasnav.world.xyz_tiles import TileFetcher

                bar.set_postfix_str("fetching tiles")
                src = spec.source
                fetched = TileFetcher(src.tiles, src.fetch).mosaic(
                    src.bbox, src.zoom, target=(georef, size_px)
                )
                mosaic = Mosaic(fetched.image_rgb, georef, attribution=attribution)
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
            # Encode and write on a background thread while the next ground resamples; at most
            # one write in flight, so at most one extra mosaic is held in memory.
            if pending is not None:
                pending.result()
            pending = writer.submit(write, mosaic, out / f"mosaics/{name}.{spec.mosaic_format}")
            if key == reference_key:
                reference = mosaic
            bar.update(1)
        if pending is not None:
            pending.result()
    if reference is None:  # pragma: no cover - the spec requires the reference condition
        raise WorldError(f"reference condition {spec.reference_condition!r} was not built")
    for name, seconds in products.write(reference).items():
        timer.timings_s[name] = timer.timings_s.get(name, 0.0) + seconds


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


def stale_reason(world: Any, spec: WorldSpec | None = None) -> str | None:
    """Why a cached world no longer matches what this uasnav would build, or None when current.

    ``spec``: the spec the cache is meant to hold (a preset); differences in it, or a world
    built by an older builder, make the cache stale.
    """
    manifest = world.manifest
    if manifest.builder_version != BUILDER_VERSION:
        return f"built by world builder version {manifest.builder_version}, this uasnav builds version {BUILDER_VERSION}"
    if spec is not None and manifest.spec.model_dump(mode="json") != _without_secrets(spec).model_dump(
        mode="json"
    ):
        return "built from a different world spec"
    return None


__all__ = [
    "BUILDER_VERSION",
    "WORKERS_ENV",
    "build_world",
    "check_build_folder",
    "ground_key",
    "landmark_tiles",
    "stale_reason",
    "world_georef",
]
