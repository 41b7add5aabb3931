"""Solar position: meridian transit, equinox/solstice elevations, morning/evening sides, errors."""

from __future__ import annotations

import datetime as dt
import math

import pytest

from uasnav.errors import ConfigError
from uasnav.perturbation import SunSpec
from uasnav.world.sun import (
    MIN_ELEVATION_DEG,
    apparent_solar_time_h,
    solar_declination_rad,
    solar_position,
    sun_position,
)

EQUINOX = dt.date(2025, 3, 20)
SOLSTICE = dt.date(2025, 6, 21)


@pytest.mark.parametrize("latitude_deg", [10.0, 40.0, 60.0])
def test_equinox_noon_elevation_is_90_minus_latitude_and_due_south(latitude_deg: float) -> None:
    sun = sun_position(
        SunSpec(date=EQUINOX, solar_time_h=12.0), latitude_deg=latitude_deg, longitude_deg=-83.0
    )
    assert sun.elevation_deg == pytest.approx(90.0 - latitude_deg, abs=1.0)
    assert sun.azimuth_deg == pytest.approx(180.0, abs=0.01)


def test_solstice_noon_elevation_adds_the_tilt() -> None:
    sun = solar_position(SOLSTICE, 12.0, latitude_deg=40.0)
    assert sun.elevation_deg == pytest.approx(90.0 - 40.0 + 23.44, abs=0.3)
    assert math.degrees(solar_declination_rad(SOLSTICE)) == pytest.approx(23.44, abs=0.1)


def test_southern_hemisphere_noon_sun_is_due_north() -> None:
    sun = solar_position(SOLSTICE, 12.0, latitude_deg=-35.0)
    assert min(sun.azimuth_deg, 360.0 - sun.azimuth_deg) == pytest.approx(0.0, abs=0.01)
    assert sun.elevation_deg == pytest.approx(90.0 - 35.0 - 23.44, abs=0.3)


def test_morning_sun_in_the_east_evening_sun_in_the_west_and_symmetric() -> None:
    morning = solar_position(SOLSTICE, 9.0, latitude_deg=40.0)
    evening = solar_position(SOLSTICE, 15.0, latitude_deg=40.0)
    assert 0.0 < morning.azimuth_deg < 180.0
    assert 180.0 < evening.azimuth_deg < 360.0
    assert morning.elevation_deg == pytest.approx(evening.elevation_deg, abs=1e-9)
    assert morning.azimuth_deg + evening.azimuth_deg == pytest.approx(360.0, abs=1e-9)
    # Equinox at 6 h the sun rises due east.
    sunrise = solar_position(EQUINOX, 6.0, latitude_deg=40.0)
    assert sunrise.azimuth_deg == pytest.approx(90.0, abs=1.0)
    assert sunrise.elevation_deg == pytest.approx(0.0, abs=1.0)


def test_shadows_fall_away_from_the_sun_with_length_h_over_tan_el() -> None:
    sun = sun_position(SunSpec(elevation_deg=30.0, azimuth_deg=135.0), latitude_deg=40.0, longitude_deg=0.0)
    east, north = sun.shadow_direction_en()
    # Sun in the south-east: shadows point north-west.
    assert east < 0.0 and north > 0.0
    assert math.hypot(east, north) == pytest.approx(1.0)
    assert sun.shadow_length_m(10.0) == pytest.approx(10.0 / math.tan(math.radians(30.0)))


def test_direct_spec_is_taken_as_given() -> None:
    sun = sun_position(SunSpec(elevation_deg=42.0, azimuth_deg=250.0), latitude_deg=40.0, longitude_deg=0.0)
    assert sun.elevation_deg == pytest.approx(42.0)
    assert sun.azimuth_deg == pytest.approx(250.0)


def test_night_and_grazing_sun_raise_config_error_naming_the_value() -> None:
    with pytest.raises(ConfigError, match=r"elevation -?\d+\.\d deg"):
        sun_position(SunSpec(date=EQUINOX, solar_time_h=0.5), latitude_deg=40.0, longitude_deg=0.0)
    with pytest.raises(ConfigError, match="elevation_deg"):
        sun_position(
            SunSpec(elevation_deg=MIN_ELEVATION_DEG - 1.0, azimuth_deg=90.0),
            latitude_deg=40.0,
            longitude_deg=0.0,
        )
    with pytest.raises(ConfigError, match="latitude"):
        solar_position(EQUINOX, 12.0, latitude_deg=95.0)


def test_apparent_solar_time_from_utc_uses_longitude_and_equation_of_time() -> None:
    # Mid April the equation of time is within half a minute of zero.
    noon = dt.datetime(2025, 4, 15, 12, 0, tzinfo=dt.UTC)
    assert apparent_solar_time_h(noon, longitude_deg=0.0) == pytest.approx(12.0, abs=0.02)
    # 83 deg W is 5 h 32 min behind Greenwich.
    assert apparent_solar_time_h(noon, longitude_deg=-83.0) == pytest.approx(12.0 - 83.0 / 15.0, abs=0.02)
    # Early November the sun runs about 16 minutes fast.
    nov = dt.datetime(2025, 11, 3, 12, 0)
    assert apparent_solar_time_h(nov, longitude_deg=0.0) == pytest.approx(12.0 + 16.4 / 60.0, abs=0.02)
