"""Where benchmark frames come from: a world's flight conditions, or real mosaics of other dates.

A :class:`BenchSource` is a landmark grid, its reference tiles, and per-condition flight frames.
The frame source is pluggable (``render_frame``): the default renders the exact nadir view of
the condition's ground mosaic (``Mosaic.view``) and applies its image-space effects; a source
that renders from a 3D scene replaces only that function.

For real imagery, each flight date is one condition named by its date (``2016-08-16``), with
its gap to the reference date in years (``condition_gap_years``), so that results are grouped
and plotted against the year gap.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError
from uasnav.perturbation import CONDITIONS, ImageEffects, Perturbation
from uasnav.world.grid import LandmarkGrid
from uasnav.world.mosaic import Mosaic

#: Condition name of the reference mosaic flown over itself (jitter only: a sanity baseline).
SAME_DATE = "same-date"

#: ``(east_m, north_m, heading_ned_rad, footprint_scale, condition, rng) -> BGR uint8 [H, W, 3]``.
FrameRenderer = Callable[[float, float, float, float, str, np.random.Generator], NDArray[np.uint8]]


@dataclass
class BenchSource:
    """What the benchmark renders from: a grid, reference tiles and per-condition flight frames."""

    name: str
    grid: LandmarkGrid
    tile_footprint_m: tuple[float, float]
    tile_size_px: tuple[int, int]
    load_tile_rgb: Callable[[str], NDArray[np.uint8]]
    flight_mosaic: Callable[[str], Mosaic]
    image_effects: Callable[[str], ImageEffects]
    conditions: tuple[str, ...]
    source_key: str
    cache_dir: Path | None = None
    #: Years between the reference and each condition's imagery (real dates only).
    condition_gap_years: dict[str, float] = field(default_factory=dict)
    #: Replaces the mosaic view (e.g. frames rendered from a 3D scene); None: ``Mosaic.view``.
    render_frame: FrameRenderer | None = None
    #: What the frames show: ``flat`` (the mosaic, an orthophoto) or ``3d`` (a 3D scene's camera view).
    scene: str = "flat"

    @property
    def tile_gsd_m(self) -> float:
        return self.tile_footprint_m[0] / self.tile_size_px[0]

    def frame(
        self,
        east_m: float,
        north_m: float,
        heading_ned_rad: float,
        footprint_scale: float,
        condition: str,
        mosaic: Mosaic | None,
        rng: np.random.Generator,
    ) -> NDArray[np.uint8]:
        """BGR frame of a nadir camera whose footprint is the tile's x ``footprint_scale``."""
        if self.render_frame is not None:
            return self.render_frame(east_m, north_m, heading_ned_rad, footprint_scale, condition, rng)
        from uasnav.image_effects import apply_image_effects

        if mosaic is None:
            mosaic = self.flight_mosaic(condition)
        footprint = (self.tile_footprint_m[0] * footprint_scale, self.tile_footprint_m[1] * footprint_scale)
        rgb = mosaic.view(
            east_m, north_m, heading_ned_rad=heading_ned_rad, footprint_m=footprint, size_px=self.tile_size_px
        )
        bgr = np.ascontiguousarray(rgb[..., ::-1])
        return apply_image_effects(bgr, self.image_effects(condition), rng, order="bgr")


def source_from_world(world: Any, conditions: Sequence[str] | None = None) -> BenchSource:
    """A benchmark source over a :class:`uasnav.world.World` and its flight conditions."""
    from uasnav.vision.world_adapter import world_tiles

    tiles = world_tiles(world)
    names = tuple(conditions) if conditions else tuple(n for n in world.condition_names if n != "reference")
    if not names:
        names = ("reference",)
    for name in names:
        if name not in CONDITIONS and name not in world.condition_names:
            raise ConfigError(
                f"unknown condition {name!r}; this world has {', '.join(world.condition_names)}"
            )
    mosaics: dict[str, Mosaic] = {}

    def flight(name: str) -> Mosaic:
        if name not in mosaics:
            mosaics.clear()  # one condition at a time: mosaics are large
            mosaics[name] = world.mosaic(name)
        return mosaics[name]

    def effects(name: str) -> ImageEffects:
        perturbation: Perturbation = CONDITIONS[name] if name in CONDITIONS else world.condition(name)
        return perturbation.image

    first = tiles.load_tile_rgb(tiles.landmark_ids[0])
    return BenchSource(
        name=str(getattr(world, "root", "world")),
        grid=world.grid,
        tile_footprint_m=tiles.footprint_m,
        tile_size_px=(int(first.shape[1]), int(first.shape[0])),
        load_tile_rgb=tiles.load_tile_rgb,
        flight_mosaic=flight,
        image_effects=effects,
        conditions=names,
        source_key=tiles.source_key,
        cache_dir=tiles.cache_dir,
    )


#: A date (YYYYMMDD) or a year alone (YYYY) in a file name, never part of a longer number.
_DATE_IN_NAME = re.compile(r"(?<!\d)((?:19|20)\d{2})(?:(\d{2})(\d{2}))?(?!\d)")


def date_from_name(path: str | Path, *, flag: str = "--dates") -> dt.date:
    """The acquisition date in a file name such as NAIP's ``m_4709963_se_14_1_20160816.tif``.

    The first date (YYYYMMDD) of the name; ``flag`` is the option the error message suggests.
    """
    name = Path(path).name
    match = next((m for m in _DATE_IN_NAME.finditer(name) if m[2] is not None), None)
    if match is None:
        raise ConfigError(f"no date (YYYYMMDD) in the file name {name!r}; give the dates with {flag}")
    try:
        return dt.date(int(match[1]), int(match[2]), int(match[3]))
    except ValueError:
        raise ConfigError(f"{match[0]!r} in {name!r} is not a valid date; use {flag}") from None


def year_from_name(path: str | Path) -> int:
    """The acquisition year in a file name: its date's (``..._20160816.tif`` -> 2016), else its last year alone.

    A name without either is a ConfigError that suggests ``--years``.
    """
    name = Path(path).name
    matches = list(_DATE_IN_NAME.finditer(name))
    if not matches:
        raise ConfigError(f"no date in the file name {name!r}; give the years with --years")
    if any(m[2] is not None for m in matches):
        return date_from_name(path, flag="--years").year
    return int(matches[-1][1])


def gap_years(reference: dt.date, flight: dt.date) -> float:
    """|reference - flight| in years (365.25 days)."""
    return abs((reference - flight).days) / 365.25


def load_coregistered(reference_path: str | Path, other_paths: Sequence[str | Path]) -> list[Mosaic]:
    """Mosaics of one place at several dates, the reference first, all in the reference's ENU frame."""
    from uasnav.world.mosaic_io import load_mosaic

    reference = load_mosaic(reference_path)
    return [reference] + [load_mosaic(path, origin=reference.georef.origin) for path in other_paths]


def common_area_enu_m(mosaics: Sequence[Mosaic]) -> tuple[float, float, float, float]:
    """``(east0, north0, east1, north1)`` (m): the area that every one of ``mosaics`` covers."""
    bounds = [m.bounds_enu_m() for m in mosaics]
    return (
        max(b[0] for b in bounds),
        max(b[1] for b in bounds),
        min(b[2] for b in bounds),
        min(b[3] for b in bounds),
    )


def source_from_mosaics(
    reference_path: str | Path,
    flight_paths: Sequence[str | Path],
    *,
    dates: Mapping[str, dt.date] | None = None,
    tile_size_px: tuple[int, int] = (256, 192),
    spacing_tiles: float = 2.4,
    same_date: bool = True,
    conditions: Sequence[str] | None = None,
) -> BenchSource:
    """Tiles from a reference mosaic, flights over co-registered mosaics of other dates.

    The landmark grid is laid over the area all mosaics cover, at the reference's GSD: tiles of
    ``tile_size_px``, spaced by the tile size over ``spacing_tiles`` (2.4 as in the default
    world, 96 m tiles on a 40 m grid). Each flight mosaic is one condition named by its date
    (from ``dates`` keyed by path, else from the file name); ``same-date`` flies over the
    reference itself when ``same_date``.
    """
    if not flight_paths:
        raise ConfigError("give at least one flight mosaic (--mosaic-b)")
    dates = dict(dates or {})
    reference_date = dates.get(str(reference_path)) or date_from_name(reference_path)
    gaps: dict[str, float] = {}
    for path in flight_paths:
        date = dates.get(str(path)) or date_from_name(path)
        name = date.isoformat()
        if name in gaps or date == reference_date:
            raise ConfigError(
                f"flight mosaic {Path(path).name!r} has the date {name} of another mosaic; give distinct dates"
            )
        gaps[name] = gap_years(reference_date, date)
    names = [*([SAME_DATE] if same_date else []), *gaps]
    unknown = [name for name in conditions or () if name not in names]
    if unknown:  # before any mosaic is read
        raise ConfigError(
            f"--conditions: unknown condition{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}; "
            f"choose from {', '.join(names)} (conditions are named by date)"
        )
    reference, *others = load_coregistered(reference_path, flight_paths)
    flights = dict(zip(gaps, others, strict=True))
    if same_date:
        flights = {SAME_DATE: reference, **flights}
        gaps = {SAME_DATE: 0.0, **gaps}
    # The tiles come from the reference alone: its bytes and the tile geometry name them.
    digest = hashlib.sha256(Path(reference_path).read_bytes())
    digest.update(json.dumps([tile_size_px, spacing_tiles]).encode())
    return source_over_mosaics(
        name=f"{Path(reference_path).name} ({reference_date.isoformat()}) -> "
        + ", ".join(n for n in flights if n != SAME_DATE),
        reference=reference,
        flights=flights,
        gaps_years=gaps,
        tile_size_px=tile_size_px,
        spacing_tiles=spacing_tiles,
        source_key=digest.hexdigest(),
    )


def source_over_mosaics(
    *,
    name: str,
    reference: Mosaic,
    flights: Mapping[str, Mosaic] | Callable[[str], Mosaic],
    tile_size_px: tuple[int, int],
    spacing_tiles: float,
    source_key: str,
    gaps_years: Mapping[str, float] | None = None,
    conditions: Sequence[str] | None = None,
    tile_gsd_m: float | None = None,
    image_effects: Callable[[str], ImageEffects] | None = None,
    flight_bounds: Sequence[Mosaic] = (),
    cache_dir: Path | None = None,
) -> BenchSource:
    """A landmark grid laid over the area every mosaic covers, tiles cut from ``reference``.

    Tiles of ``tile_size_px`` at ``tile_gsd_m`` (default: the reference's own GSD), spaced by the
    tile footprint over ``spacing_tiles`` (2.4 as in the default world, 96 m tiles on a 40 m
    grid); each flight mosaic is one condition. ``flights`` is a mapping, or a function of the
    condition name (mosaics rendered on demand; ``flight_bounds`` then gives the area they cover,
    default the reference's).
    """
    gsd_m = reference.gsd_m if tile_gsd_m is None else tile_gsd_m
    if not (math.isfinite(gsd_m) and gsd_m > 0):
        raise ConfigError(f"tile GSD must be a positive number of metres per pixel, got {gsd_m!r}")
    footprint = (tile_size_px[0] * gsd_m, tile_size_px[1] * gsd_m)
    covering = [reference, *(flights.values() if isinstance(flights, Mapping) else flight_bounds)]
    east0, north0, east1, north1 = common_area_enu_m(covering)
    spacing = (footprint[0] / spacing_tiles, footprint[1] / spacing_tiles)
    # Room for the largest jittered view (offset half a spacing, altitude +20 %, any heading).
    reach = 0.5 * math.hypot(footprint[0], footprint[1]) * 1.2 + 0.5 * max(spacing)
    cols = int((east1 - east0 - 2 * reach) // spacing[0]) + 1
    rows = int((north1 - north0 - 2 * reach) // spacing[1]) + 1
    if cols < 3 or rows < 3:
        raise ConfigError(
            f"the common area of the mosaics ({east1 - east0:.0f} m x {north1 - north0:.0f} m) holds only a "
            f"{cols} x {rows} grid of {footprint[0]:.0f} m tiles; use smaller tiles (--pair-tile-px / --tile-px)"
        )
    grid = LandmarkGrid(
        rows=rows,
        cols=cols,
        spacing_east_m=spacing[0],
        spacing_north_m=spacing[1],
        center_east_m=(east0 + east1) / 2.0,
        center_north_m=(north0 + north1) / 2.0,
    )

    def tile(landmark_id: str) -> NDArray[np.uint8]:
        lm = grid.landmark(landmark_id)
        return reference.view(
            lm.center_east_m, lm.center_north_m, footprint_m=footprint, size_px=tile_size_px
        )

    names = tuple(conditions) if conditions is not None else tuple(flights)  # type: ignore[arg-type]
    flight = flights.__getitem__ if isinstance(flights, Mapping) else flights
    key = hashlib.sha256(json.dumps([source_key, tile_size_px, spacing_tiles, gsd_m]).encode()).hexdigest()
    return BenchSource(
        name=name,
        grid=grid,
        tile_footprint_m=footprint,
        tile_size_px=tile_size_px,
        load_tile_rgb=tile,
        flight_mosaic=flight,
        image_effects=image_effects if image_effects is not None else (lambda name: ImageEffects()),
        conditions=names,
        source_key=key if tile_gsd_m is not None else source_key,
        condition_gap_years=dict(gaps_years or {}),
        cache_dir=cache_dir,
    )


def source_from_world_mosaics(
    world: Any,
    conditions: Sequence[str] | None = None,
    *,
    tile_size_px: tuple[int, int],
    tile_gsd_m: float | None = None,
    spacing_tiles: float = 2.4,
) -> BenchSource:
    """Orthophoto against orthophoto on a world: tiles of ``tile_size_px`` cut from the world's
    reference mosaic (at ``tile_gsd_m``, default the world's matching-tile GSD), flights over each
    condition's mosaic with its image effects, on a grid of the default tile/spacing proportions.

    The issue-21 proxy of a real drone-scale pair: smaller tiles (256 x 192, 352 x 264) hold less
    ground, so the evidence of the right tile comes closer to chance, as it did on the real pair.
    """
    from uasnav.vision.world_adapter import world_tiles

    base = source_from_world(world, conditions)
    tiles = world_tiles(world)
    gsd_m = tile_gsd_m if tile_gsd_m is not None else tiles.gsd_m
    reference = world.mosaic(world.reference_condition.name)
    return source_over_mosaics(
        name=f"{base.name} (reference mosaic, {tile_size_px[0]}x{tile_size_px[1]} px tiles)",
        reference=reference,
        flights=base.flight_mosaic,
        conditions=base.conditions,
        tile_size_px=tile_size_px,
        spacing_tiles=spacing_tiles,
        source_key=f"{base.source_key}|mosaic",
        tile_gsd_m=gsd_m,
        image_effects=base.image_effects,
        cache_dir=tiles.cache_dir,
    )


def source_from_mosaic_pair(
    path_a: str | Path,
    path_b: str | Path,
    *,
    tile_size_px: tuple[int, int] = (256, 192),
    spacing_tiles: float = 2.4,
) -> BenchSource:
    """Two co-registered dates: :func:`source_from_mosaics` with one flight date.

    Conditions ``date-a`` (the reference flown over itself) and ``date-b`` (the second date).
    """
    source = source_from_mosaics(
        path_a,
        [path_b],
        tile_size_px=tile_size_px,
        spacing_tiles=spacing_tiles,
        dates=_pair_dates(path_a, path_b),
    )
    (flight_name,) = [n for n in source.conditions if n != SAME_DATE]
    renamed = {SAME_DATE: "date-a", flight_name: "date-b"}
    mosaics = {new: source.flight_mosaic(old) for old, new in renamed.items()}
    source.flight_mosaic = lambda name: mosaics[name]
    source.condition_gap_years = {renamed[k]: v for k, v in source.condition_gap_years.items()}
    source.conditions = ("date-a", "date-b")
    return source


def _pair_dates(path_a: str | Path, path_b: str | Path) -> dict[str, dt.date]:
    """Dates of a pair from the names where they carry one, else two nominal distinct dates."""
    try:
        return {str(path_a): date_from_name(path_a), str(path_b): date_from_name(path_b)}
    except ConfigError:
        return {str(path_a): dt.date(2000, 1, 1), str(path_b): dt.date(2000, 1, 2)}


__all__ = [
    "SAME_DATE",
    "BenchSource",
    "FrameRenderer",
    "common_area_enu_m",
    "date_from_name",
    "gap_years",
    "load_coregistered",
    "source_from_mosaic_pair",
    "source_from_mosaics",
    "source_from_world",
    "source_from_world_mosaics",
    "source_over_mosaics",
    "year_from_name",
]
