"""Where the vehicle's home is, by PX4 SITL's conventions.

PX4 SITL places its home from the environment: ``PX4_HOME_LAT``, ``PX4_HOME_LON`` (degrees,
WGS84) and ``PX4_HOME_ALT`` (metres AMSL), each optional; unset, its default is Zurich
(47.397742, 8.545594, 488 m), where MAVSDK's mission examples put their waypoints.
``uasnav sim`` reads the same variables, and ``--home LAT,LON[,ALT]`` (which wins over them).
The home is where the vehicle stands at start-up (``HOME_POSITION``, and the ENU origin when it
starts at the world's origin):

* **no world, or a procedural world**: the world has no place of its own, so it moves with the
  home: the geodetic origin is chosen so that the start position lies exactly at the home;
* **a georeferenced world** (built from a GeoTIFF or map tiles): the imagery keeps its place.
  The vehicle starts at the home, which must lie over the world's imagery; a home elsewhere is
  refused with the distance and the area the world covers. ``PX4_HOME_ALT`` sets the altitude
  of the (flat) ground there.

Without any of them the vehicle starts where it always did: at the world's origin (or
``--start``), with the world's georeference (or :data:`uasnav.sim.simulator.DEFAULT_ORIGIN`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from uasnav.errors import ConfigError
from uasnav.frames import GeoReference

ENV_LATITUDE = "PX4_HOME_LAT"
ENV_LONGITUDE = "PX4_HOME_LON"
ENV_ALTITUDE = "PX4_HOME_ALT"
MAX_HOME_ALTITUDE_M = 10_000.0
_EARTH_RADIUS_M = 6_371_008.8


@dataclass(frozen=True)
class Home:
    """A requested home; ``None`` parts keep the world's (or default) value."""

    latitude_deg: float | None = None
    longitude_deg: float | None = None
    altitude_m: float | None = None

    def __post_init__(self) -> None:
        if (self.latitude_deg is None) != (self.longitude_deg is None):
            raise ConfigError("a home needs both latitude and longitude (or neither)")
        if self.latitude_deg is not None and not -90.0 <= self.latitude_deg <= 90.0:
            raise ConfigError(f"home latitude must be in [-90, 90] degrees, got {self.latitude_deg!r}")
        if self.longitude_deg is not None and not -180.0 <= self.longitude_deg <= 180.0:
            raise ConfigError(f"home longitude must be in [-180, 180] degrees, got {self.longitude_deg!r}")
        if self.altitude_m is not None and not abs(self.altitude_m) <= MAX_HOME_ALTITUDE_M:
            raise ConfigError(
                f"home altitude must be within +-{MAX_HOME_ALTITUDE_M:g} m AMSL, got {self.altitude_m!r}"
            )

    @property
    def has_position(self) -> bool:
        return self.latitude_deg is not None


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ConfigError(f"{what} must be finite, got {text!r}")
    return value


def parse_home(text: str) -> Home:
    """``LAT,LON`` or ``LAT,LON,ALT`` (degrees, degrees, metres AMSL), as ``--home`` takes it."""
    parts = [part.strip() for part in text.split(",")]
    if len(parts) not in (2, 3):
        raise ConfigError(f"--home {text!r} must be LAT,LON or LAT,LON,ALT, e.g. 47.397742,8.545594,488")
    lat = _number(parts[0], f"--home {text!r}: latitude")
    lon = _number(parts[1], f"--home {text!r}: longitude")
    alt = _number(parts[2], f"--home {text!r}: altitude") if len(parts) == 3 else None
    return Home(lat, lon, alt)


def home_from_environment(environ: Mapping[str, str] | None = None) -> Home | None:
    """The home that ``PX4_HOME_LAT/LON/ALT`` ask for, or None when none is set."""
    env = os.environ if environ is None else environ
    values = {name: env.get(name, "").strip() for name in (ENV_LATITUDE, ENV_LONGITUDE, ENV_ALTITUDE)}
    if not any(values.values()):
        return None
    if bool(values[ENV_LATITUDE]) != bool(values[ENV_LONGITUDE]):
        given, missing = (
            (ENV_LATITUDE, ENV_LONGITUDE) if values[ENV_LATITUDE] else (ENV_LONGITUDE, ENV_LATITUDE)
        )
        raise ConfigError(f"{given} is set but {missing} is not: set both (or use --home LAT,LON,ALT)")
    numbers = {name: _number(text, name) if text else None for name, text in values.items()}
    return Home(numbers[ENV_LATITUDE], numbers[ENV_LONGITUDE], numbers[ENV_ALTITUDE])


def great_circle_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Great-circle distance on the mean Earth sphere (for messages; 0.5 % accurate)."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp, dl = p2 - p1, math.radians(lon2 - lon1)
    h = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2.0 * _EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(h)))


def _origin_with_start_at(home: GeoReference, start_enu_m: tuple[float, float, float]) -> GeoReference:
    """The origin that puts ENU ``start_enu_m`` exactly at ``home`` (to float precision)."""
    east, north, up = start_enu_m
    lat, lon, _ = home.geodetic_from_enu_point(-east, -north, 0.0)
    return GeoReference(float(lat), float(lon), home.altitude_m - up)


def place_vehicle(
    home: Home | None,
    *,
    default_origin: GeoReference,
    start_enu_m: tuple[float, float, float],
    world: Any = None,
) -> tuple[GeoReference, tuple[float, float, float]]:
    """(the simulator's geodetic origin, the vehicle's ENU start) for ``home`` (module docstring).

    ``default_origin`` is the origin without a home (the world's georeference, or the default
    origin without a world); ``start_enu_m`` the configured start (``--start``).
    """
    if home is None:
        return default_origin, start_enu_m
    source_kind = getattr(getattr(world, "manifest", None), "source_kind", None)
    georeferenced = world is not None and source_kind != "procedural"
    if not georeferenced:
        lat, lon = home.latitude_deg, home.longitude_deg
        if lat is None or lon is None:  # only an altitude: the same place, the ground that high
            at_start = default_origin.geodetic_from_enu_point(start_enu_m[0], start_enu_m[1], 0.0)
            lat, lon = float(at_start[0]), float(at_start[1])
        altitude = home.altitude_m if home.altitude_m is not None else default_origin.altitude_m
        return _origin_with_start_at(GeoReference(lat, lon, altitude), start_enu_m), start_enu_m
    # A georeferenced world keeps its place: the home must be over its imagery.
    altitude = home.altitude_m if home.altitude_m is not None else default_origin.altitude_m
    origin = GeoReference(default_origin.latitude_deg, default_origin.longitude_deg, altitude)
    if home.latitude_deg is None or home.longitude_deg is None:
        return origin, start_enu_m
    if any(abs(v) > 1e-9 for v in start_enu_m[:2]):
        raise ConfigError(
            "give either a home (--home / PX4_HOME_LAT, PX4_HOME_LON) or a start position (--start) "
            f"for the georeferenced world {world.name!r}, not both: the vehicle starts at its home"
        )
    east, north, _ = (float(v) for v in origin.enu_from_geodetic(home.latitude_deg, home.longitude_deg))
    e0, n0, e1, n1 = world.manifest.mosaic_bounds_enu_m
    if not (e0 <= east <= e1 and n0 <= north <= n1):
        corners = [origin.geodetic_from_enu_point(e, n, 0.0) for e, n in ((e0, n0), (e1, n1))]
        (south, west, _), (north_deg, east_deg, _) = corners
        distance_km = (
            great_circle_m(home.latitude_deg, home.longitude_deg, origin.latitude_deg, origin.longitude_deg)
            / 1000.0
        )
        raise ConfigError(
            f"home {home.latitude_deg:.6f}, {home.longitude_deg:.6f} is outside the georeferenced world "
            f"{world.name!r} ({distance_km:,.1f} km from its origin; its imagery covers latitude "
            f"{south:.5f}..{north_deg:.5f}, longitude {west:.5f}..{east_deg:.5f}). A world built from "
            "real imagery keeps its place: give a home over it, or unset PX4_HOME_LAT/PX4_HOME_LON"
        )
    return origin, (east, north, 0.0)


__all__ = [
    "ENV_ALTITUDE",
    "ENV_LATITUDE",
    "ENV_LONGITUDE",
    "Home",
    "great_circle_m",
    "home_from_environment",
    "parse_home",
    "place_vehicle",
]
