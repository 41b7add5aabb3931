"""PX4 SITL home conventions (issue 11, #11): PX4_HOME_LAT/LON/ALT and ``--home`` place the home;
a procedural world moves with it, a georeferenced world stays and refuses a home outside it."""

from __future__ import annotations

import json
import math
import os

import pytest
from pymavlink import mavutil
from sitl_support import free_udp_port, sim_process

from uasnav.errors import ConfigError
from uasnav.frames import GeoReference
from uasnav.sim.home import Home, home_from_environment, parse_home, place_vehicle
from uasnav.sim.simulator import SimConfig, Simulator

PX4_DEFAULT_HOME = (47.397742, 8.545594, 488.0)


def _metres_apart(a: tuple[float, float], b: tuple[float, float]) -> float:
    north = (a[0] - b[0]) * 111_195.0
    east = (a[1] - b[1]) * 111_195.0 * math.cos(math.radians(a[0]))
    return math.hypot(north, east)


def test_parse_home_and_the_px4_environment() -> None:
    assert parse_home("47.397742,8.545594,488") == Home(*PX4_DEFAULT_HOME)
    assert parse_home(" 40.0 , -83.0 ") == Home(40.0, -83.0, None)
    for bad, expected in [
        ("47.3", "LAT,LON"),
        ("a,1", "latitude must be a number"),
        ("91,0", r"\[-90, 90\]"),
    ]:
        with pytest.raises(ConfigError, match=expected):
            parse_home(bad)
    env = {"PX4_HOME_LAT": "47.397742", "PX4_HOME_LON": "8.545594", "PX4_HOME_ALT": "488"}
    assert home_from_environment(env) == Home(*PX4_DEFAULT_HOME)
    assert home_from_environment({}) is None
    assert home_from_environment({"PX4_HOME_ALT": "300"}) == Home(None, None, 300.0)
    with pytest.raises(ConfigError, match="PX4_HOME_LAT is set but PX4_HOME_LON is not"):
        home_from_environment({"PX4_HOME_LAT": "47.4"})
    with pytest.raises(ConfigError, match="PX4_HOME_ALT must be a number, got 'high'"):
        home_from_environment({**env, "PX4_HOME_ALT": "high"})
    with pytest.raises(ConfigError, match="PX4_HOME_LON must be finite"):
        home_from_environment({**env, "PX4_HOME_LON": "nan"})


def test_without_a_world_the_origin_moves_so_that_the_start_is_at_home() -> None:
    default = GeoReference(40.0, -83.0, 220.0)
    origin, start = place_vehicle(
        Home(*PX4_DEFAULT_HOME), default_origin=default, start_enu_m=(30.0, -20.0, 0.0)
    )
    assert start == (30.0, -20.0, 0.0)
    lat, lon, alt = origin.geodetic_from_enu_point(30.0, -20.0, 0.0)
    assert _metres_apart((lat, lon), PX4_DEFAULT_HOME[:2]) < 1e-3 and alt == pytest.approx(488.0, abs=1e-3)
    # Only an altitude: same place, the ground that high.
    origin, _ = place_vehicle(Home(None, None, 300.0), default_origin=default, start_enu_m=(0.0, 0.0, 0.0))
    assert (origin.latitude_deg, origin.longitude_deg, origin.altitude_m) == pytest.approx(
        (40.0, -83.0, 300.0)
    )


def test_the_default_world_and_a_run_without_a_world_share_one_home(tiny_world) -> None:
    """One documented home: 40.000000, -83.020000 at the ground's 220 m AMSL (the paper's area, as
    PX4 SITL's home is its ground's AMSL altitude), with the default world (a small build of its
    preset here) or without a world."""
    from uasnav.world.spec import DEFAULT_PRESET, load_preset

    spec = load_preset(DEFAULT_PRESET)
    documented = (40.0, -83.02, 220.0)
    assert (spec.origin_latitude_deg, spec.origin_longitude_deg, spec.origin_altitude_m) == documented
    bare = SimConfig(mavlink=None, camera=False)
    with Simulator(bare) as without_world, Simulator(bare, world=tiny_world) as with_world:
        for sim in (without_world, with_world):
            georef = sim.georef
            assert (georef.latitude_deg, georef.longitude_deg, georef.altitude_m) == pytest.approx(documented)
            # HOME_POSITION's altitude: the vehicle standing on that ground (its centre 0.1 m up).
            assert sim.commander.home_amsl_m == pytest.approx(220.0, abs=0.2)
        assert without_world.commander.home_amsl_m == with_world.commander.home_amsl_m


def _at_home(latitude_deg: float, longitude_deg: float, altitude_m: float | None = None, **more) -> SimConfig:
    """A simulator config (no MAVLink, no camera) with its home there."""
    return SimConfig(
        mavlink=None,
        camera=False,
        home_latitude_deg=latitude_deg,
        home_longitude_deg=longitude_deg,
        home_altitude_m=altitude_m,
        **more,
    )


def test_a_procedural_world_moves_with_the_home(tiny_world) -> None:
    config = _at_home(*PX4_DEFAULT_HOME)
    with Simulator(config, world=tiny_world) as sim:
        assert (sim.georef.latitude_deg, sim.georef.longitude_deg, sim.georef.altitude_m) == pytest.approx(
            PX4_DEFAULT_HOME
        )
        assert sim.state.position_enu_m[:2] == pytest.approx((0.0, 0.0))  # the world's ENU frame is kept
        landmark = tiny_world.grid.landmarks[0]
        lat, lon, _ = sim.georef.geodetic_from_enu_point(landmark.center_east_m, landmark.center_north_m, 0.0)
        assert _metres_apart((lat, lon), PX4_DEFAULT_HOME[:2]) == pytest.approx(
            math.hypot(landmark.center_east_m, landmark.center_north_m), abs=0.05
        )


@pytest.fixture(scope="module")
def real_world(tmp_path_factory: pytest.TempPathFactory):
    """A world built from an image + sidecar (a stand-in for a GeoTIFF): it has a place of its own."""
    import numpy as np

    from uasnav.world import build_world, load_preset, load_world
    from uasnav.world.mosaic_io import write_image_rgb

    folder = tmp_path_factory.mktemp("real-world")
    rng = np.random.default_rng(0)
    write_image_rgb(rng.integers(0, 255, size=(300, 400, 3), dtype=np.uint8), folder / "area.png")
    (folder / "area.json").write_text(
        json.dumps({"gsd_m": 0.5, "origin_latitude_deg": 40.01, "origin_longitude_deg": -83.0})
    )
    spec = load_preset("residential-block").replaced(
        name="imagery",
        source={"kind": "mosaic", "path": str(folder / "area.png")},
        conditions=["reference"],
        area_width_m=80.0,
        area_height_m=60.0,
        margin_m=14.0,
        gsd_m=0.5,
        tiles={
            "raw_size_px": [64, 36],
            "raw_footprint_m": [32.0, 18.0],
            "match_size_px": [48, 36],
            "match_footprint_m": [24.0, 18.0],
        },
        grid={"rows": 2, "cols": 2, "spacing_east_m": 40.0, "spacing_north_m": 30.0},
        origin_latitude_deg=None,
        origin_longitude_deg=None,
    )
    return load_world(build_world(spec, folder / "world"))


def test_a_georeferenced_world_stays_and_the_vehicle_starts_at_a_home_over_it(real_world) -> None:
    world_origin = real_world.georef
    inside = world_origin.geodetic_from_enu_point(25.0, -12.0, 0.0)
    with Simulator(_at_home(float(inside[0]), float(inside[1]), 250.0), world=real_world) as sim:
        assert (sim.georef.latitude_deg, sim.georef.longitude_deg) == (
            world_origin.latitude_deg,
            world_origin.longitude_deg,
        )
        assert sim.georef.altitude_m == 250.0  # the flat ground is at the home's altitude
        assert sim.state.position_enu_m[:2] == pytest.approx((25.0, -12.0), abs=1e-6)
        assert sim.commander.home_enu_m[:2] == pytest.approx((25.0, -12.0), abs=1e-6)


def test_a_home_far_outside_a_georeferenced_world_is_refused(real_world) -> None:
    with pytest.raises(ConfigError) as error:
        Simulator(_at_home(*PX4_DEFAULT_HOME[:2]), world=real_world)
    message = str(error.value)
    assert "outside the georeferenced world 'imagery'" in message and "km from its origin" in message
    assert "40.0" in message and "PX4_HOME_LAT" in message
    inside = real_world.georef.geodetic_from_enu_point(5.0, 5.0, 0.0)
    with pytest.raises(ConfigError, match="not both"):
        Simulator(
            _at_home(float(inside[0]), float(inside[1]), start_position_enu_m=(10.0, 0.0, 0.0)),
            world=real_world,
        )


@pytest.mark.sitl
def test_uasnav_sim_reads_px4_home_variables_and_reports_them_in_home_position() -> None:
    api_port = free_udp_port()
    env = {**os.environ, "PX4_HOME_LAT": "47.397742", "PX4_HOME_LON": "8.545594", "PX4_HOME_ALT": "488"}
    args = ["--no-camera", "--api-port", str(api_port), "--api-local-port", "0", "--gcs-local-port", "0",
            "--gcs-port", str(free_udp_port())]  # fmt: skip
    with sim_process(args, env) as sim:
        assert "at home 47.397742, 8.545594, 488.0 m AMSL" in sim.wait_for_banner()
        conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{api_port}", source_system=245, source_component=190
        )
        try:
            assert conn.wait_heartbeat(timeout=20) is not None
            conn.mav.command_long_send(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)
            home = conn.recv_match(type="HOME_POSITION", blocking=True, timeout=10)
            assert home is not None
            assert (home.latitude * 1e-7, home.longitude * 1e-7) == pytest.approx(
                PX4_DEFAULT_HOME[:2], abs=2e-7
            )
            assert home.altitude * 1e-3 == pytest.approx(488.0, abs=0.3)
        finally:
            conn.close()
        assert sim.stop() == 0
