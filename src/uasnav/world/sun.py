"""Solar position for the ground renderer: where the sun is, and so where shadows fall.

The algorithm is the classic one for local apparent solar time:

* solar declination ``delta`` from the day of year by Spencer's (1971) Fourier series
  (error below about 0.035 deg);
* hour angle ``H = 15 deg * (t - 12)`` from the local *apparent* solar time ``t``
  (:attr:`uasnav.perturbation.SunSpec.solar_time_h`; 12 h puts the sun on the meridian, so the
  equation of time and the longitude are not needed for it);
* ``sin(el) = sin(lat) sin(delta) + cos(lat) cos(delta) cos(H)`` and the azimuth from north,
  clockwise, from the matching ``atan2``.

Atmospheric refraction is ignored (it lifts the apparent sun by about 0.5 deg at the horizon and
under 0.1 deg above 10 deg elevation). Overall accuracy is about 0.1 deg in elevation and azimuth
above the 2.5 deg floor this module enforces, which is far finer than the shadow of a 0.1 m pixel
needs. :func:`apparent_solar_time_h` converts a UTC clock time and longitude to apparent solar
time with Spencer's equation of time (error about 0.5 min).
"""

from __future__ import annotations

import datetime as dt
import math
from typing import NamedTuple

from uasnav.errors import ConfigError
from uasnav.perturbation import SunSpec

#: Below this elevation shadows are tens of times longer than the objects and the ground is
#: effectively in twilight; a condition asking for it is a mistake.
MIN_ELEVATION_DEG = 3.0


class SunPosition(NamedTuple):
    """Sun direction: elevation above the horizon and azimuth from north, clockwise (radians)."""

    elevation_rad: float
    azimuth_rad: float

    @property
    def elevation_deg(self) -> float:
        return math.degrees(self.elevation_rad)

    @property
    def azimuth_deg(self) -> float:
        return math.degrees(self.azimuth_rad)

    def shadow_direction_en(self) -> tuple[float, float]:
        """Unit (east, north) vector along which shadows fall: away from the sun."""
        return (-math.sin(self.azimuth_rad), -math.cos(self.azimuth_rad))

    def shadow_length_m(self, height_m: float) -> float:
        """Horizontal length of the shadow of a vertical edge ``height_m`` tall on flat ground."""
        return height_m / math.tan(self.elevation_rad)


def _day_angle_rad(date: dt.date) -> float:
    day_of_year = date.timetuple().tm_yday
    return 2.0 * math.pi * (day_of_year - 1) / 365.0


def solar_declination_rad(date: dt.date) -> float:
    """Spencer (1971) declination for ``date``; error below about 6e-4 rad."""
    g = _day_angle_rad(date)
    return (
        0.006918
        - 0.399912 * math.cos(g)
        + 0.070257 * math.sin(g)
        - 0.006758 * math.cos(2 * g)
        + 0.000907 * math.sin(2 * g)
        - 0.002697 * math.cos(3 * g)
        + 0.00148 * math.sin(3 * g)
    )


def equation_of_time_min(date: dt.date) -> float:
    """Apparent minus mean solar time in minutes (Spencer 1971; error about 0.5 min)."""
    g = _day_angle_rad(date)
    return 229.18 * (
        0.000075
        + 0.001868 * math.cos(g)
        - 0.032077 * math.sin(g)
        - 0.014615 * math.cos(2 * g)
        - 0.040849 * math.sin(2 * g)
    )


def apparent_solar_time_h(utc: dt.datetime, *, longitude_deg: float) -> float:
    """Local apparent solar time (hours, [0, 24)) at ``longitude_deg`` east for a UTC time."""
    if utc.tzinfo is not None:
        utc = utc.astimezone(dt.UTC).replace(tzinfo=None)
    hours = utc.hour + utc.minute / 60.0 + utc.second / 3600.0
    solar_h = hours + longitude_deg / 15.0 + equation_of_time_min(utc.date()) / 60.0
    return solar_h % 24.0


def solar_position(date: dt.date, solar_time_h: float, *, latitude_deg: float) -> SunPosition:
    """Elevation and azimuth (unchecked: may be below the horizon) for apparent solar time."""
    if not -90.0 <= latitude_deg <= 90.0:
        raise ConfigError(f"latitude_deg must be within [-90, 90], got {latitude_deg!r}")
    lat = math.radians(latitude_deg)
    decl = solar_declination_rad(date)
    hour_angle = math.radians(15.0 * (solar_time_h - 12.0))
    sin_el = math.sin(lat) * math.sin(decl) + math.cos(lat) * math.cos(decl) * math.cos(hour_angle)
    elevation = math.asin(max(-1.0, min(1.0, sin_el)))
    # Azimuth measured from south towards west, then turned to "from north, clockwise".
    az_south = math.atan2(
        math.sin(hour_angle), math.cos(hour_angle) * math.sin(lat) - math.tan(decl) * math.cos(lat)
    )
    azimuth = (az_south + math.pi) % (2.0 * math.pi)
    return SunPosition(elevation, azimuth)


def sun_position(sun: SunSpec, *, latitude_deg: float, longitude_deg: float) -> SunPosition:
    """The sun of a :class:`SunSpec` at a site; :class:`ConfigError` if it is below 2.5 deg.

    ``longitude_deg`` is accepted for the site's completeness; with apparent solar time (the
    meaning of ``SunSpec.solar_time_h``) it does not change the result.
    """
    del longitude_deg  # apparent solar time already accounts for it (see module docstring)
    if sun.is_direct:
        assert sun.elevation_rad is not None and sun.azimuth_rad is not None  # validated by SunSpec
        position = SunPosition(sun.elevation_rad, sun.azimuth_rad)
        where = f"elevation_deg={sun.elevation_deg}"
    else:
        assert sun.date is not None and sun.solar_time_h is not None  # validated by SunSpec
        position = solar_position(sun.date, sun.solar_time_h, latitude_deg=latitude_deg)
        where = f"date={sun.date.isoformat()} solar_time_h={sun.solar_time_h} at latitude {latitude_deg} deg"
    if position.elevation_deg < MIN_ELEVATION_DEG:
        raise ConfigError(
            f"sun elevation {position.elevation_deg:.1f} deg ({where}) is below {MIN_ELEVATION_DEG} deg: "
            "night or twilight, no usable shadows; choose a time nearer noon or a higher elevation_deg"
        )
    return position


__all__ = [
    "MIN_ELEVATION_DEG",
    "SunPosition",
    "apparent_solar_time_h",
    "equation_of_time_min",
    "solar_declination_rad",
    "solar_position",
    "sun_position",
]
