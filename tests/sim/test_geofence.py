"""Uploaded fence lists (uasnav.sim.geofence): zones as PX4 reads them, and bad lists refused."""

from __future__ import annotations

import pytest

from uasnav.errors import SimError
from uasnav.frames import GeoReference
from uasnav.sim.geofence import (
    FENCE_CIRCLE_EXCLUSION,
    FENCE_CIRCLE_INCLUSION,
    FENCE_POLYGON_EXCLUSION,
    FENCE_POLYGON_INCLUSION,
    FENCE_RETURN_POINT,
    NO_FENCE,
    fence_from_items,
    inside_fence,
)
from uasnav.sim.mission_items import MavFrame, MissionItem, deg_e7

GEO = GeoReference(47.397742, 8.545594, 488.0)


def _item(seq: int, command: int, east_m: float, north_m: float, param1: float) -> MissionItem:
    lat, lon, _ = GEO.geodetic_from_enu((east_m, north_m, 0.0))
    return MissionItem(
        seq,
        int(MavFrame.GLOBAL),
        command,
        0,
        1,
        param1,
        0.0,
        0.0,
        0.0,
        deg_e7(float(lat)),
        deg_e7(float(lon)),
        0.0,
        1,
    )


def _polygon(start: int, command: int, corners: list[tuple[float, float]]) -> list[MissionItem]:
    return [_item(start + i, command, e, n, len(corners)) for i, (e, n) in enumerate(corners)]


def test_inside_one_inclusion_zone_and_outside_every_exclusion_zone() -> None:
    square = [(-50.0, -50.0), (50.0, -50.0), (50.0, 50.0), (-50.0, 50.0)]
    hole = [(10.0, 10.0), (20.0, 10.0), (20.0, 20.0)]  # a triangle cut out of it
    items = _polygon(0, FENCE_POLYGON_INCLUSION, square) + _polygon(4, FENCE_POLYGON_EXCLUSION, hole)
    items += [
        _item(7, FENCE_CIRCLE_INCLUSION, 120.0, 0.0, 25.0),  # a second place the vehicle may be
        _item(8, FENCE_CIRCLE_EXCLUSION, -30.0, -30.0, 5.0),
        _item(9, FENCE_RETURN_POINT, 0.0, 0.0, 0.0),
    ]
    fence = fence_from_items(items, GEO)
    assert len(fence.zones) == 4 and fence.return_point_en_m == pytest.approx((0.0, 0.0), abs=0.01)
    assert inside_fence(fence, 0.0, 0.0) and inside_fence(fence, 49.0, -49.0)
    assert not inside_fence(fence, 51.0, 0.0) and not inside_fence(fence, 0.0, -51.0)
    assert not inside_fence(fence, 18.0, 12.0)  # in the excluded triangle
    assert inside_fence(fence, 12.0, 18.0)  # beside it, on the square's side of its hypotenuse
    assert inside_fence(fence, 140.0, 0.0) and not inside_fence(fence, 150.0, 0.0)  # the circle
    assert not inside_fence(fence, -30.0, -27.0) and inside_fence(fence, -30.0, -24.0)
    # Exclusions alone: everywhere but inside them.
    only_hole = fence_from_items(_polygon(0, FENCE_POLYGON_EXCLUSION, hole), GEO)
    assert inside_fence(only_hole, 500.0, -500.0) and not inside_fence(only_hole, 18.0, 12.0)
    assert NO_FENCE.empty and inside_fence(NO_FENCE, 1e6, 1e6)


def test_a_bad_fence_list_is_refused_naming_the_item() -> None:
    triangle = [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0)]
    short = _polygon(0, FENCE_POLYGON_INCLUSION, triangle)[:2]
    with pytest.raises(SimError, match="a polygon of 3 vertices needs 3 consecutive items"):
        fence_from_items(short, GEO)
    two = _polygon(0, FENCE_POLYGON_INCLUSION, triangle[:2])
    with pytest.raises(SimError, match="3 vertices or more, param1 says 2"):
        fence_from_items(two, GEO)
    with pytest.raises(SimError, match="positive radius"):
        fence_from_items([_item(0, FENCE_CIRCLE_INCLUSION, 0.0, 0.0, -5.0)], GEO)
    # MAVSDK's "no circle" (radius 0 at 0/0, beside a polygon, as its geofence example sends it)
    # is no zone: the vehicle inside the polygon is inside the fence.
    no_circle = MissionItem(3, int(MavFrame.GLOBAL), FENCE_CIRCLE_INCLUSION, 0, 1, 0.0, 0, 0, 0, 0, 0, 0.0, 1)
    with_dummy = fence_from_items([*_polygon(0, FENCE_POLYGON_INCLUSION, triangle), no_circle], GEO)
    assert len(with_dummy.zones) == 1 and inside_fence(with_dummy, 2.0, 2.0)
    with pytest.raises(SimError, match="command 16 is not a fence item"):
        fence_from_items([_item(0, 16, 0.0, 0.0, 0.0)], GEO)
    assert fence_from_items([], GEO).empty
