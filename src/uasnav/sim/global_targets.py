"""Global (latitude/longitude) targets of commands and missions: converted, checked, explained.

Every position command (``DO_REPOSITION``, ``DO_ORBIT``, ``DO_SET_HOME``) and every mission
waypoint names a geodetic point; the vehicle flies in ENU metres about its world's origin. A
point farther than :data:`MAX_TARGET_DISTANCE_M` from that origin is refused (a typo or a
mission for another place, not a flight), with a STATUSTEXT that says where it is and how to
place the home.
"""

from __future__ import annotations

import math

from uasnav.frames import GeoReference
from uasnav.sim.home import great_circle_m

# Global targets farther than this from the world origin are refused (a typo, not a flight).
MAX_TARGET_DISTANCE_M = 50_000.0
MAX_TARGET_HEIGHT_M = 10_000.0
_CACHE_SIZE = 4096


class GlobalTargets:
    """Geodetic points of the vehicle's world (``georef``: the ENU origin) as ENU metres."""

    def __init__(self, georef: GeoReference) -> None:
        self.georef = georef
        self._xy_cache: dict[tuple[int, int], tuple[float, float]] = {}

    def enu_from_global(self, latitude_deg: float, longitude_deg: float) -> tuple[float, float]:
        enu = self.georef.enu_from_geodetic(latitude_deg, longitude_deg, self.georef.altitude_m)
        return float(enu[0]), float(enu[1])

    def cached_enu(
        self, key: tuple[int, int], latitude_deg: float, longitude_deg: float
    ) -> tuple[float, float]:
        """:meth:`enu_from_global` remembered under ``key`` (a mission item's integer x, y).

        A mission's waypoint is converted every control cycle otherwise.
        """
        cached = self._xy_cache.get(key)
        if cached is None:
            cached = self.enu_from_global(latitude_deg, longitude_deg)
            if len(self._xy_cache) > _CACHE_SIZE:
                self._xy_cache.clear()
            self._xy_cache[key] = cached
        return cached

    def target_ok(self, latitude_deg: float, longitude_deg: float) -> bool:
        """A finite, valid latitude/longitude within :data:`MAX_TARGET_DISTANCE_M` of the origin."""
        if not (-90.0 <= latitude_deg <= 90.0 and -180.0 <= longitude_deg <= 180.0):
            return False  # also False for NaN
        east, north = self.enu_from_global(latitude_deg, longitude_deg)
        return (
            math.isfinite(east) and math.isfinite(north) and math.hypot(east, north) <= MAX_TARGET_DISTANCE_M
        )

    def far_target_text(self, what: str, lat: float, lon: float) -> str:
        """``what`` at ``lat, lon`` is invalid or too far from the world: say where, and how to fix it."""
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return f"{what}: invalid latitude/longitude {lat}, {lon}"
        origin = self.georef
        distance_km = great_circle_m(lat, lon, origin.latitude_deg, origin.longitude_deg) / 1000.0
        return (
            f"{what} ({lat:.6f}, {lon:.6f}) is {distance_km:.0f} km "
            f"from the vehicle's world at {origin.latitude_deg:.6f}, {origin.longitude_deg:.6f} "
            f"(at most {MAX_TARGET_DISTANCE_M / 1000:.0f} km; place the home with PX4_HOME_LAT/LON or --home)"
        )


__all__ = ["MAX_TARGET_DISTANCE_M", "MAX_TARGET_HEIGHT_M", "GlobalTargets"]
