"""The scalar ENU -> geodetic path used by telemetry equals pymap3d's array path."""

from __future__ import annotations

import numpy as np
import pytest

from uasnav.frames import GeoReference


@pytest.mark.parametrize("origin", [(40.0017, -83.0197, 220.0), (-33.9, 151.2, 0.0), (69.0, 18.9, 1200.0)])
def test_geodetic_from_enu_point_matches_pymap3d(origin: tuple[float, float, float]) -> None:
    georef = GeoReference(*origin)
    rng = np.random.default_rng(0)
    for east, north, up in rng.uniform([-5000, -5000, -50], [5000, 5000, 500], size=(50, 3)):
        lat, lon, alt = georef.geodetic_from_enu((east, north, up))
        fast = georef.geodetic_from_enu_point(float(east), float(north), float(up))
        # 1e-9 deg is 0.1 mm on the ground.
        assert fast[0] == pytest.approx(float(lat), abs=1e-9)
        assert fast[1] == pytest.approx(float(lon), abs=1e-9)
        assert fast[2] == pytest.approx(float(alt), abs=1e-6)
