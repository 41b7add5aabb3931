"""Uploaded geofences (the mission protocol's fence list, ``MAV_MISSION_TYPE_FENCE``), as PX4 reads them.

A fence list holds polygons and circles, each an inclusion or an exclusion zone:

* ``MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION`` / ``_EXCLUSION`` (5001 / 5002): one item per
  vertex, ``param1`` the polygon's vertex count, repeated on each of its consecutive items;
* ``MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION`` / ``_EXCLUSION`` (5003 / 5004): the centre, ``param1``
  the radius in metres (0: no zone, what MAVSDK's ``upload_geofence`` sends for "no circle");
* ``MAV_CMD_NAV_FENCE_RETURN_POINT`` (5000): where a breach returns to (kept, not flown to:
  Return flies home here).

As PX4's ``Geofence::checkPolygons``, the vehicle is inside the fence when it is inside at least
one inclusion zone (or there is none) and outside every exclusion zone. Altitude is
``GF_MAX_VER_DIST``'s business; these zones are horizontal. :func:`fence_from_items` checks a
list as PX4's upload does (a polygon's items agree on its vertex count, at least 3 of them, a
circle's radius is positive); :func:`inside_fence` is the pure test the failsafe check calls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.errors import SimError
from uasnav.frames import GeoReference
from uasnav.sim.mission_items import MissionItem

FENCE_RETURN_POINT = int(mavlink2.MAV_CMD_NAV_FENCE_RETURN_POINT)
FENCE_POLYGON_INCLUSION = int(mavlink2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION)
FENCE_POLYGON_EXCLUSION = int(mavlink2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
FENCE_CIRCLE_INCLUSION = int(mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION)
FENCE_CIRCLE_EXCLUSION = int(mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
FENCE_COMMANDS = frozenset(
    (
        FENCE_RETURN_POINT,
        FENCE_POLYGON_INCLUSION,
        FENCE_POLYGON_EXCLUSION,
        FENCE_CIRCLE_INCLUSION,
        FENCE_CIRCLE_EXCLUSION,
    )
)


@dataclass(frozen=True)
class FencePolygon:
    """A zone's vertices, ENU metres ``((east, north), ...)``, in upload order."""

    vertices_en_m: tuple[tuple[float, float], ...]
    inclusion: bool

    def contains(self, east_m: float, north_m: float) -> bool:
        """Even-odd ray casting (a point on an edge counts either way)."""
        inside = False
        vertices = self.vertices_en_m
        for (e1, n1), (e2, n2) in zip(vertices, vertices[1:] + vertices[:1], strict=True):
            if (n1 > north_m) != (n2 > north_m):
                east_at = e1 + (north_m - n1) * (e2 - e1) / (n2 - n1)
                if east_m < east_at:
                    inside = not inside
        return inside


@dataclass(frozen=True)
class FenceCircle:
    center_en_m: tuple[float, float]
    radius_m: float
    inclusion: bool

    def contains(self, east_m: float, north_m: float) -> bool:
        return math.hypot(east_m - self.center_en_m[0], north_m - self.center_en_m[1]) <= self.radius_m


@dataclass(frozen=True)
class Geofence:
    """The zones of one fence upload (empty: no fence)."""

    zones: tuple[FencePolygon | FenceCircle, ...] = ()
    return_point_en_m: tuple[float, float] | None = None

    @property
    def empty(self) -> bool:
        return not self.zones


#: no fence uploaded
NO_FENCE = Geofence()


def inside_fence(fence: Geofence, east_m: float, north_m: float) -> bool:
    """Inside one inclusion zone at least (or there is none) and outside every exclusion zone."""
    had_inclusion = inside_inclusion = False
    for zone in fence.zones:
        inside = zone.contains(east_m, north_m)
        if zone.inclusion:
            had_inclusion = True
            inside_inclusion = inside_inclusion or inside
        elif inside:
            return False
    return inside_inclusion or not had_inclusion


def fence_from_items(items: Sequence[MissionItem], georef: GeoReference) -> Geofence:
    """The zones of a fence list; SimError naming the first bad item (PX4 refuses such an upload)."""
    zones: list[FencePolygon | FenceCircle] = []
    return_point: tuple[float, float] | None = None
    index = 0
    while index < len(items):
        item = items[index]
        if item.command not in FENCE_COMMANDS:
            raise SimError(f"fence item {item.seq}: command {item.command} is not a fence item (5000-5004)")
        circle = item.command in (FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION)
        if circle and item.param1 == 0.0:
            index += 1  # MAVSDK's "no circle" (a zero radius, often at 0/0): no zone
            continue
        if not item.has_position:
            raise SimError(f"fence item {item.seq}: needs a latitude and longitude (frame {item.frame})")
        if item.command in (FENCE_POLYGON_INCLUSION, FENCE_POLYGON_EXCLUSION):
            count = round(item.param1)
            if count < 3:
                raise SimError(
                    f"fence item {item.seq}: a polygon needs 3 vertices or more, param1 says {item.param1:g}"
                )
            vertices = items[index : index + count]
            if len(vertices) < count or any(
                v.command != item.command or round(v.param1) != count for v in vertices
            ):
                raise SimError(
                    f"fence items {item.seq}..: a polygon of {count} vertices needs {count} consecutive "
                    f"items of command {item.command} that all say {count}"
                )
            zones.append(
                FencePolygon(
                    tuple(_en_m(v, georef) for v in vertices),
                    inclusion=item.command == FENCE_POLYGON_INCLUSION,
                )
            )
            index += count
            continue
        if circle:
            if not (math.isfinite(item.param1) and item.param1 > 0.0):
                raise SimError(
                    f"fence item {item.seq}: a circle needs a positive radius (param1 m), got {item.param1!r}"
                )
            zones.append(
                FenceCircle(_en_m(item, georef), float(item.param1), item.command == FENCE_CIRCLE_INCLUSION)
            )
        else:
            return_point = _en_m(item, georef)
        index += 1
    return Geofence(tuple(zones), return_point)


def _en_m(item: MissionItem, georef: GeoReference) -> tuple[float, float]:
    enu = georef.enu_from_geodetic(item.latitude_deg, item.longitude_deg, georef.altitude_m)
    return float(enu[0]), float(enu[1])


__all__ = [
    "FENCE_CIRCLE_EXCLUSION",
    "FENCE_CIRCLE_INCLUSION",
    "FENCE_POLYGON_EXCLUSION",
    "FENCE_POLYGON_INCLUSION",
    "FENCE_RETURN_POINT",
    "NO_FENCE",
    "FenceCircle",
    "FencePolygon",
    "Geofence",
    "fence_from_items",
    "inside_fence",
]
