"""The validated spec of a world to build, and the named presets shipped as package data.

A :class:`WorldSpec` says where the world is (geodetic origin), how large the landmark area is,
the margin around it, the mosaic GSD, the landmark grid, the tile geometry, the source of the
ground imagery (the procedural residential block, a mosaic file, or XYZ tiles) and the conditions
to build. Presets are YAML files in ``uasnav/world/presets/`` (``residential-block`` is the
default world); :func:`load_preset` finds them in the installed package.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from uasnav.config import FrozenModel, parse_yaml, read_yaml, validate_mapping
from uasnav.errors import ConfigError
from uasnav.image_decode import check_pixels
from uasnav.perturbation import CONDITIONS
from uasnav.world.grid import LandmarkGrid
from uasnav.world.xyz_tiles import BoundingBox, FetchSettings, TileSource

DEFAULT_PRESET = "residential-block"
#: The paper's area (Columbus, Ohio) when a procedural spec names no origin.
DEFAULT_ORIGIN_DEG = (40.0, -83.02)
#: The ground's altitude there (metres AMSL, about that of the Olentangy valley by Ohio State): the
#: home of the default world and of a run without a world, as PX4 SITL's PX4_HOME_ALT is its
#: home's ground (488 m at Zurich).
DEFAULT_ORIGIN_ALTITUDE_M = 220.0
#: a procedural world's area and mosaic GSD when the spec gives none
DEFAULT_PROCEDURAL_AREA_M = (400.0, 300.0)
DEFAULT_PROCEDURAL_GSD_M = 0.1
#: the longest side of a landmark tile (the default raw tile is 1280 px)
MAX_TILE_SIDE_PX = 8192


class GridSpec(FrozenModel):
    """The landmark grid (see :class:`uasnav.world.grid.LandmarkGrid` for ids and order)."""

    rows: int = Field(default=10, ge=1, le=100)
    cols: int = Field(default=10, ge=1, le=100)
    spacing_east_m: float = Field(default=40.0, gt=0.0)
    spacing_north_m: float = Field(default=30.0, gt=0.0)
    center_east_m: float = 0.0
    center_north_m: float = 0.0

    def grid(self) -> LandmarkGrid:
        return LandmarkGrid(
            rows=self.rows,
            cols=self.cols,
            spacing_east_m=self.spacing_east_m,
            spacing_north_m=self.spacing_north_m,
            center_east_m=self.center_east_m,
            center_north_m=self.center_north_m,
        )


class TileGeometry(FrozenModel):
    """Landmark tile sizes: the raw satellite tile and the (square-pixel) matching tile.

    Defaults (docs/architecture.md): raw 1280x720 px over 128 m x 72 m (0.1 m/px), matching
    640x480 px over the raw tile's central 96 m x 72 m (0.15 m/px), the same footprint as the
    default camera at 60 m.
    """

    raw_size_px: tuple[int, int] = (1280, 720)
    raw_footprint_m: tuple[float, float] = (128.0, 72.0)
    match_size_px: tuple[int, int] = (640, 480)
    match_footprint_m: tuple[float, float] = (96.0, 72.0)

    @model_validator(mode="after")
    def _positive(self) -> TileGeometry:
        for name in ("raw_size_px", "raw_footprint_m", "match_size_px", "match_footprint_m"):
            w, h = getattr(self, name)
            if not (w > 0 and h > 0):
                raise ValueError(f"{name} must be two positive numbers, got {(w, h)}")
        for name in ("raw_size_px", "match_size_px"):
            w, h = getattr(self, name)
            if max(w, h) > MAX_TILE_SIDE_PX:
                raise ValueError(f"{name} {(w, h)} is larger than {MAX_TILE_SIDE_PX} px a side")
        return self

    @property
    def raw_gsd_m(self) -> tuple[float, float]:
        return (self.raw_footprint_m[0] / self.raw_size_px[0], self.raw_footprint_m[1] / self.raw_size_px[1])

    @property
    def match_gsd_m(self) -> tuple[float, float]:
        return (
            self.match_footprint_m[0] / self.match_size_px[0],
            self.match_footprint_m[1] / self.match_size_px[1],
        )

    @property
    def reach_m(self) -> tuple[float, float]:
        """Half extents (east, north) that the larger tile needs around a landmark."""
        return (
            max(self.raw_footprint_m[0], self.match_footprint_m[0]) / 2.0,
            max(self.raw_footprint_m[1], self.match_footprint_m[1]) / 2.0,
        )


class ProceduralSource(FrozenModel):
    """The generated residential block; ``layout`` holds extra LayoutSpec knobs (density etc.)."""

    kind: Literal["procedural"] = "procedural"
    layout: dict[str, Any] = Field(default_factory=dict)


class MosaicFileSource(FrozenModel):
    """A GeoTIFF or an image + JSON sidecar: a world with a single (reference) condition."""

    kind: Literal["mosaic"] = "mosaic"
    path: Path


class XyzTilesSource(FrozenModel):
    """Imagery fetched from an XYZ tile service for a bounding box at a zoom level."""

    kind: Literal["tiles"] = "tiles"
    tiles: TileSource
    bbox: BoundingBox
    zoom: int = Field(ge=0, le=30)
    fetch: FetchSettings = FetchSettings()


Source = Annotated[ProceduralSource | MosaicFileSource | XyzTilesSource, Field(discriminator="kind")]


class WorldSpec(FrozenModel):
    """Everything that decides a world folder. Unset (``None``) sizes/origins come from the source.

    * procedural: origin defaults to :data:`DEFAULT_ORIGIN_DEG`, area to 400 m x 300 m, GSD to 0.1 m/px;
    * mosaic / tiles: origin to the imagery's centre, GSD to the imagery's, area to the imagery's
      extent less the margin on every side.

    Validate user data with ``uasnav.config.validate_mapping(WorldSpec, data, source=...)`` (or
    :func:`load_spec_file`) to get one :class:`ConfigError` line naming the key; ``build_world``
    re-checks the geometry with the sizes the source decides.
    """

    name: str = Field(default="world", min_length=1, max_length=80)
    seed: int = Field(default=0, ge=0)
    origin_latitude_deg: float | None = Field(default=None, ge=-90.0, le=90.0)
    origin_longitude_deg: float | None = Field(default=None, ge=-180.0, le=180.0)
    origin_altitude_m: float = 0.0
    area_width_m: float | None = Field(default=None, gt=0.0, le=4000.0)
    area_height_m: float | None = Field(default=None, gt=0.0, le=4000.0)
    margin_m: float = Field(default=60.0, ge=0.0, le=1000.0)
    gsd_m: float | None = Field(default=None, gt=0.0, le=50.0)
    grid: GridSpec = GridSpec()
    tiles: TileGeometry = TileGeometry()
    source: Source = ProceduralSource()
    conditions: tuple[str, ...] = ("reference",)
    reference_condition: str = "reference"
    mosaic_format: Literal["jpg", "png", "npy"] = "jpg"
    tile_format: Literal["jpg", "png"] = "jpg"
    jpeg_quality: int = Field(default=95, ge=50, le=100)
    max_tile_upsampling: float = Field(
        default=4.0,
        ge=1.0,
        le=100.0,
        description="most a matching tile may magnify the imagery (match tile m/px vs mosaic m/px)",
    )

    @model_validator(mode="after")
    def _consistent(self) -> WorldSpec:
        unknown = [c for c in (*self.conditions, self.reference_condition) if c not in CONDITIONS]
        if unknown:
            raise ValueError(f"unknown conditions {unknown}; known: {', '.join(sorted(CONDITIONS))}")
        if self.reference_condition not in self.conditions:
            raise ValueError(f"conditions must include the reference condition {self.reference_condition!r}")
        if len(set(self.conditions)) != len(self.conditions):
            raise ValueError(f"conditions has duplicates: {list(self.conditions)}")
        if (self.origin_latitude_deg is None) != (self.origin_longitude_deg is None):
            raise ValueError("give origin_latitude_deg and origin_longitude_deg together")
        if (self.area_width_m is None) != (self.area_height_m is None):
            raise ValueError("give area_width_m and area_height_m together")
        if self.source.kind != "procedural" and self.conditions != (self.reference_condition,):
            raise ValueError(
                f"a world from a {self.source.kind} source has one condition ({self.reference_condition!r}); "
                f"got conditions {list(self.conditions)}"
            )
        if self.area_width_m is not None and self.area_height_m is not None:
            check_grid_fits(self.grid, self.area_width_m, self.area_height_m)
        if (
            self.is_procedural
        ):  # the mosaic's size follows from the spec alone: capped before anything is drawn
            width_m, height_m = (
                (self.area_width_m, self.area_height_m)
                if self.area_width_m is not None and self.area_height_m is not None
                else DEFAULT_PROCEDURAL_AREA_M
            )
            gsd_m = self.gsd_m or DEFAULT_PROCEDURAL_GSD_M
            check_world_raster(
                (round((width_m + 2 * self.margin_m) / gsd_m), round((height_m + 2 * self.margin_m) / gsd_m)),
                gsd_m,
            )
        return self

    @property
    def is_procedural(self) -> bool:
        return self.source.kind == "procedural"


def check_world_raster(size_px: tuple[int, int], gsd_m: float) -> None:
    """ConfigError when a world's mosaic of ``size_px`` is over the decode cap (``uasnav.image_decode``)."""
    check_pixels(
        size_px[0],
        size_px[1],
        what=f"the world mosaic (area plus margins at gsd_m={gsd_m:g} m/px)",
        fix="use a larger gsd_m or a smaller area",
    )


def check_grid_fits(grid: GridSpec, area_width_m: float, area_height_m: float) -> None:
    """ValueError (a ConfigError through validation) when the grid's cells leave the area.

    The area is centred on the ENU origin; the grid's cells (each ``spacing`` wide, centred on a
    landmark) must lie inside it.
    """
    lg = grid.grid()
    width, height = lg.extent_m
    east_reach = abs(grid.center_east_m) + width / 2.0
    north_reach = abs(grid.center_north_m) + height / 2.0
    if east_reach > area_width_m / 2.0 + 1e-6 or north_reach > area_height_m / 2.0 + 1e-6:
        raise ConfigError(
            f"grid {grid.rows} x {grid.cols} at {grid.spacing_east_m:g} m x {grid.spacing_north_m:g} m covers "
            f"{width:g} m x {height:g} m (centred at {grid.center_east_m:g}, {grid.center_north_m:g}), larger than "
            f"the area {area_width_m:g} m x {area_height_m:g} m; use fewer rows/cols, a smaller spacing or a larger area"
        )


def check_tile_resolution(spec: WorldSpec, gsd_m: float, area_m: tuple[float, float]) -> None:
    """ConfigError when the matching tiles would magnify the imagery more than ``max_tile_upsampling``.

    A landmark tile of 96 m over 640 px (0.15 m/px) cut from 5 m/px imagery is 19 source pixels
    wide blown up 33 times: nothing to match. The message says which tile sizes and grid
    spacing (scaled together, so tiles overlap as before) fit the imagery and its area.
    """
    tiles, grid = spec.tiles, spec.grid
    tile_gsd_m = min(tiles.match_gsd_m)
    magnification = gsd_m / tile_gsd_m
    if magnification <= spec.max_tile_upsampling * (1.0 + 1e-9):
        return
    k = magnification / spec.max_tile_upsampling

    def nice(x_m: float) -> int:  # rounded up, to 10 m from 100 m on
        return math.ceil(x_m / 10.0) * 10 if x_m >= 100.0 else math.ceil(x_m)

    match = tuple(nice(x * k) for x in tiles.match_footprint_m)
    raw = tuple(nice(x * k) for x in tiles.raw_footprint_m)
    spacing = (nice(grid.spacing_east_m * k), nice(grid.spacing_north_m * k))
    # As many of the spec's rows/cols as keep the cells in the area and the edge tiles on the mosaic.
    half_extent = (area_m[0] / 2.0 + spec.margin_m, area_m[1] / 2.0 + spec.margin_m)
    reach = (max(raw[0], match[0]) / 2.0, max(raw[1], match[1]) / 2.0)
    cols, rows = (
        min(
            n,
            math.floor(area_m[i] / spacing[i] + 1e-9),
            math.floor(2.0 * (half_extent[i] - reach[i]) / spacing[i] + 1e-9) + 1,
        )
        for i, n in enumerate((grid.cols, grid.rows))
    )
    if rows >= 1 and cols >= 1:
        fit = (
            f"--set tiles.match_footprint_m=[{match[0]},{match[1]}] --set tiles.raw_footprint_m=[{raw[0]},{raw[1]}] "
            f"--set grid.spacing_east_m={spacing[0]} --set grid.spacing_north_m={spacing[1]}"
            + (
                f" --set grid.rows={rows} --set grid.cols={cols}"
                if (rows, cols) != (grid.rows, grid.cols)
                else ""
            )
            + f" ({rows} x {cols} landmarks then cover {cols * spacing[0]} m x {rows * spacing[1]} m of the "
            f"{area_m[0]:.0f} m x {area_m[1]:.0f} m area)"
        )
    else:
        fit = f"no grid: even one {spacing[0]} m x {spacing[1]} m cell exceeds the {area_m[0]:.0f} m x {area_m[1]:.0f} m area"
    raise ConfigError(
        f"imagery at {gsd_m:.3g} m/px is too coarse for {tiles.match_footprint_m[0]:g} m x "
        f"{tiles.match_footprint_m[1]:g} m matching tiles of {tiles.match_size_px[0]}x{tiles.match_size_px[1]} px "
        f"({tile_gsd_m:.3g} m/px: magnified {magnification:.1f}x, max_tile_upsampling={spec.max_tile_upsampling:g}); "
        f"what fits: {fit}; or use imagery of at most {tile_gsd_m * spec.max_tile_upsampling:.3g} m/px"
    )


# --- presets ----------------------------------------------------------------------------------


def _presets_dir() -> resources.abc.Traversable:
    return resources.files("uasnav.world").joinpath("presets")


def preset_names() -> tuple[str, ...]:
    """Names of the world presets shipped in the package."""
    return tuple(
        sorted(p.name[: -len(".yaml")] for p in _presets_dir().iterdir() if p.name.endswith(".yaml"))
    )


def preset_data(name: str) -> dict[str, Any]:
    """The raw mapping of a preset (for overrides before validation)."""
    entry = _presets_dir().joinpath(f"{name}.yaml")
    if not entry.is_file():
        raise ConfigError(
            f"unknown world preset {name!r}; presets: {', '.join(preset_names()) or '(none installed)'}"
        )
    data = parse_yaml(entry.read_text(encoding="utf-8"), source=f"world preset {name!r}")
    if not isinstance(data, dict):
        raise ConfigError(f"world preset {name!r} is not a mapping")
    return data


def load_preset(name: str = DEFAULT_PRESET) -> WorldSpec:
    """A preset by name, validated."""
    return validate_mapping(WorldSpec, preset_data(name), source=f"world preset {name!r}")


def load_spec_file(path: str | Path) -> WorldSpec:
    """A world spec from a YAML file (errors name the file and key)."""
    return validate_mapping(WorldSpec, read_yaml(path), source=str(path))


__all__ = [
    "DEFAULT_ORIGIN_ALTITUDE_M",
    "DEFAULT_ORIGIN_DEG",
    "DEFAULT_PRESET",
    "GridSpec",
    "MosaicFileSource",
    "ProceduralSource",
    "TileGeometry",
    "WorldSpec",
    "XyzTilesSource",
    "check_grid_fits",
    "load_preset",
    "load_spec_file",
    "preset_data",
    "preset_names",
]
