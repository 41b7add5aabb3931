"""Typed object records of a procedural layout (all geometry in layout metres).

Layout metres: ``x_m`` east from the west edge, ``y_m`` south from the north edge (the layout
raster's column and row directions). Angles (``angle_rad``) are measured in that frame from
+x (east) towards +y (south), i.e. clockwise on a north-up map. Points are ``(x_m, y_m)``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

Point = tuple[float, float]
RoofKind = Literal["gable", "hip", "flat"]
BuildingKind = Literal["house", "garage", "shed"]
ClutterKind = Literal["trampoline", "table", "chair", "umbrella", "lounger", "bin", "play", "tarp"]
CourtKind = Literal["tennis", "basketball"]


@dataclass(frozen=True)
class Street:
    """A street centreline (polyline) with its cross-section."""

    points_m: tuple[Point, ...]
    carriageway_m: float  # asphalt width, curb to curb
    kind: Literal["collector", "local", "culdesac"]
    bulb_radius_m: float = 0.0  # turning circle at the last point (cul-de-sac), asphalt radius


@dataclass(frozen=True)
class Lot:
    """A residential parcel: polygon, lawn look, and the frame its contents were laid out in."""

    index: int
    polygon_m: tuple[Point, ...]
    lawn_variant: int
    vacant: bool
    front_m: Point  # middle of the street frontage
    angle_rad: float  # direction of the frontage (along the street)
    depth_dir: Point  # unit vector from the street into the lot
    street: int = -1  # index of the street it fronts


@dataclass(frozen=True)
class RoofPart:
    """One rectangular roof volume: a gable ridge or hip roof along ``angle_rad``."""

    center_m: Point
    half_length_m: float  # along the ridge
    half_width_m: float  # across the ridge
    angle_rad: float
    eave_m: float
    ridge_m: float
    kind: RoofKind


@dataclass(frozen=True)
class Building:
    """A house, garage or shed made of roof parts (union), with its roof colour."""

    index: int
    lot: int
    kind: BuildingKind
    parts: tuple[RoofPart, ...]
    roof_colour: int
    vents_m: tuple[Point, ...] = ()
    solar_panels: tuple[tuple[Point, ...], ...] = ()  # quads on a roof facet
    roof_patches: tuple[tuple[Point, ...], ...] = ()  # quads of new shingles (repairs) on a facet


@dataclass(frozen=True)
class Paved:
    """A flat paved or planted polygon drawn on the lot: driveway, walkway, patio, bed, deck."""

    polygon_m: tuple[Point, ...]
    material: int
    lot: int = -1


@dataclass(frozen=True)
class Pool:
    center_m: Point
    half_length_m: float
    half_width_m: float
    angle_rad: float
    shape: Literal["rect", "kidney"]
    lot: int


@dataclass(frozen=True)
class Fence:
    points_m: tuple[Point, ...]
    height_m: float
    material: int
    width_m: float = 0.15


@dataclass(frozen=True)
class Hedge:
    points_m: tuple[Point, ...]
    height_m: float
    width_m: float


@dataclass(frozen=True)
class Tree:
    index: int
    center_m: Point
    radius_m: float  # canopy radius
    height_m: float  # top of the canopy
    crown_base_m: float  # bottom of the canopy (trunk height)
    species: str
    variant: int


@dataclass(frozen=True)
class Car:
    index: int
    center_m: Point
    angle_rad: float  # heading of the car's long axis
    length_m: float
    width_m: float
    paint: int
    height_m: float = 1.5


@dataclass(frozen=True)
class Clutter:
    """Something that stands in a yard, at the curb or on a roof one day and not the next.

    A trampoline, an umbrella or a round table is a disc of radius ``half_length_m``; the rest
    are rectangles (``half_length_m`` along ``angle_rad``); a tarp lies on a roof (``height_m`` 0:
    it keeps the roof's height).
    """

    kind: ClutterKind
    center_m: Point
    angle_rad: float
    half_length_m: float
    half_width_m: float
    height_m: float
    colour: int
    lot: int = -1


@dataclass(frozen=True)
class Court:
    """A sports court on a lot: an acrylic surface with painted lines (``marking`` numbers the
    line layout painted last: a re-marking moves and adds lines)."""

    kind: CourtKind
    center_m: Point
    angle_rad: float  # along the court's length
    half_length_m: float
    half_width_m: float
    colour: int
    lot: int
    marking: int = 0


@dataclass(frozen=True)
class ParkingSlot:
    """A place a car can stand (driveway or curb): change-over-time moves cars between these."""

    center_m: Point
    angle_rad: float
    lot: int  # -1 on the street


@dataclass(frozen=True)
class LayoutObjects:
    """Everything a layout is rasterised from."""

    streets: tuple[Street, ...] = ()
    lots: tuple[Lot, ...] = ()
    buildings: tuple[Building, ...] = ()
    paved: tuple[Paved, ...] = ()
    pools: tuple[Pool, ...] = ()
    fences: tuple[Fence, ...] = ()
    hedges: tuple[Hedge, ...] = ()
    trees: tuple[Tree, ...] = ()
    cars: tuple[Car, ...] = ()
    parking_slots: tuple[ParkingSlot, ...] = ()
    construction_sites: tuple[tuple[Point, ...], ...] = ()
    clutter: tuple[Clutter, ...] = ()
    courts: tuple[Court, ...] = ()

    @property
    def houses(self) -> tuple[Building, ...]:
        return tuple(b for b in self.buildings if b.kind == "house")

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> LayoutObjects:
        def tup(value: Any) -> Any:
            return tuple(tup(v) for v in value) if isinstance(value, list) else value

        def make(record_type: type[Any], item: dict[str, Any]) -> Any:
            values = {k: tup(v) for k, v in item.items()}
            if record_type is Building:
                values["parts"] = tuple(RoofPart(**{k: tup(v) for k, v in p.items()}) for p in item["parts"])
            return record_type(**values)

        types: dict[str, type[Any]] = {
            "streets": Street,
            "lots": Lot,
            "buildings": Building,
            "paved": Paved,
            "pools": Pool,
            "fences": Fence,
            "hedges": Hedge,
            "trees": Tree,
            "cars": Car,
            "parking_slots": ParkingSlot,
            "clutter": Clutter,
            "courts": Court,
        }
        kwargs: dict[str, Any] = {
            name: tuple(make(t, item) for item in data.get(name, ())) for name, t in types.items()
        }
        kwargs["construction_sites"] = tup(data["construction_sites"])
        return cls(**kwargs)


__all__ = [
    "Building",
    "Car",
    "Clutter",
    "ClutterKind",
    "Court",
    "CourtKind",
    "Fence",
    "Hedge",
    "LayoutObjects",
    "Lot",
    "ParkingSlot",
    "Paved",
    "Point",
    "Pool",
    "RoofPart",
    "Street",
    "Tree",
]
