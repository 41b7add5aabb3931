"""MavsdkVehicle against the simulator's real MAVLink endpoint over UDP on 127.0.0.1 (no mocks)."""

from __future__ import annotations

import logging
import math
import socket
import time
from collections.abc import Iterator
from typing import Any

import pytest

from uasnav.errors import ConfigError, LinkError
from uasnav.link.mavsdk_vehicle import MavsdkVehicle, validate_connection_url
from uasnav.link.vehicle import FlightMode, LandedState, VelocityCommand


def test_connection_urls_are_validated() -> None:
    for url in (
        "udpin://127.0.0.1:14540",
        "udpout://10.0.0.2:14580",
        "serial:///dev/ttyUSB0:57600",
        "tcpout://1.2.3.4:5760",
    ):
        assert validate_connection_url(url) == url
    with pytest.raises(ConfigError, match=r"udpin://127\.0\.0\.1:14540"):
        validate_connection_url("127.0.0.1:14540")


def test_connect_without_a_vehicle_times_out_within_its_deadline() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as silent:
        silent.bind(("127.0.0.1", 0))  # a bound port where nothing answers
        vehicle = MavsdkVehicle(f"udpout://127.0.0.1:{silent.getsockname()[1]}")
        started = time.monotonic()
        with pytest.raises(LinkError, match="no autopilot heartbeat") as info:
            vehicle.connect(timeout_s=1.5)
        elapsed = time.monotonic() - started
        vehicle.close()
    assert 1.4 <= elapsed < 15.0  # never before the deadline; generous after it (loaded machine)
    assert info.value.result == "NO_SYSTEM"


@pytest.fixture
def sim_vehicle() -> Iterator[tuple[Any, MavsdkVehicle]]:
    sim_mod = pytest.importorskip("uasnav.sim.simulator")
    from uasnav.sim.mavlink_endpoint import MavlinkConfig

    config = sim_mod.SimConfig(
        world=None,
        camera=False,
        gps=False,
        speed_factor=3.0,
        # The vehicle binds any free port; MAVSDK sends to it first (udpout) and is answered.
        mavlink=MavlinkConfig(api_local_port=0, gcs_enabled=False),
    )
    sim = sim_mod.Simulator(config).start()
    assert sim.endpoint is not None
    vehicle = MavsdkVehicle(f"udpout://127.0.0.1:{sim.endpoint.api_port}")
    try:
        vehicle.connect(timeout_s=20.0)
        yield sim, vehicle
    finally:
        vehicle.close()
        sim.close()


@pytest.mark.sitl
def test_arm_takeoff_velocity_land_through_mavsdk(
    sim_vehicle: tuple[Any, MavsdkVehicle], caplog: pytest.LogCaptureFixture
) -> None:
    sim, vehicle = sim_vehicle
    telemetry = vehicle.telemetry()
    assert telemetry.connected and not telemetry.armed
    assert telemetry.landed_state is LandedState.ON_GROUND
    assert math.isnan(getattr(telemetry, "north_m", math.nan)), "no horizontal position in telemetry"
    # Take-off selects Takeoff mode and arms (PX4's order: a GPS-denied vehicle cannot arm in
    # Hold), then holds at the top in Takeoff mode (Hold needs a global position).
    vehicle.takeoff(10.0, timeout_s=30.0)
    telemetry = vehicle.telemetry()
    assert telemetry.armed and telemetry.flight_mode is FlightMode.TAKEOFF
    assert telemetry.landed_state is LandedState.IN_AIR
    assert abs(telemetry.altitude_m - 10.0) < 1.0
    assert abs(sim.state.position_enu_m[2] - 10.0) < 1.0  # the truth agrees with the telemetry
    vehicle.start_velocity_control()
    assert vehicle.telemetry().flight_mode is FlightMode.OFFBOARD
    vehicle.set_velocity_ned(VelocityCommand(north_m_s=2.0, east_m_s=-1.0, down_m_s=0.0, yaw_ned_rad=0.0))
    settle_until_s = sim.time_s + 6.0  # 6 s of simulated time (2 s of wall time at x3 when idle)
    deadline = time.monotonic() + 60.0
    while sim.time_s < settle_until_s and time.monotonic() < deadline:
        time.sleep(0.05)
    v_east, v_north, v_up = sim.state.velocity_enu_m_s
    assert abs(v_north - 2.0) < 0.2 and abs(v_east + 1.0) < 0.2 and abs(v_up) < 0.2
    assert abs(vehicle.telemetry().yaw_ned_rad) < math.radians(3.0)
    # GPS-denied: PX4 refuses to return home, and the refusal carries MAVSDK's result.
    with pytest.raises(LinkError, match="COMMAND_DENIED") as info:
        vehicle.return_to_launch()
    assert info.value.result is not None and info.value.result.name == "COMMAND_DENIED"
    assert vehicle.telemetry().flight_mode is FlightMode.OFFBOARD  # refused: still flying offboard
    with caplog.at_level(logging.WARNING, logger="uasnav.link"):
        vehicle.land()  # straight from Offboard: no Hold asked for (and refused) on the way
    link_warnings = [
        r for r in caplog.records if r.name.startswith("uasnav.link") and r.levelno >= logging.WARNING
    ]
    assert not link_warnings, caplog.text
    deadline = time.monotonic() + 120.0  # about 8 s on an idle machine
    while vehicle.telemetry().armed and time.monotonic() < deadline:
        time.sleep(0.1)
    telemetry = vehicle.telemetry()
    assert not telemetry.armed and telemetry.landed_state is LandedState.ON_GROUND
    assert sim.state.position_enu_m[2] < 0.2


@pytest.mark.sitl
def test_requests_to_a_vanished_vehicle_fail_within_their_deadline(
    sim_vehicle: tuple[Any, MavsdkVehicle],
) -> None:
    sim, vehicle = sim_vehicle
    sim.stop()  # the vehicle goes silent (its loop stops; sockets stay, nobody answers)
    started = time.monotonic()
    with pytest.raises(LinkError) as info:
        vehicle.arm(timeout_s=1.0)
    assert time.monotonic() - started < 15.0  # its 1 s deadline plus MAVSDK's retries; generous
    assert info.value.result is not None


@pytest.mark.sitl
def test_a_take_off_ends_soon_after_the_link_is_lost(sim_vehicle: tuple[Any, MavsdkVehicle]) -> None:
    """The vehicle goes silent while it climbs: the take-off gave up only at its timeout (issue 18);
    now once MAVSDK has declared the link lost and ``link_loss_grace_s`` (3 s) has passed."""
    import threading

    sim, vehicle = sim_vehicle
    silenced_at_s: list[float] = []

    def silence_in_the_climb() -> None:
        deadline = time.monotonic() + 120.0
        while not vehicle.telemetry().altitude_m > 2.0 and time.monotonic() < deadline:
            time.sleep(0.05)
        silenced_at_s.append(time.monotonic())
        sim.stop()  # nothing answers any more, as a vehicle out of radio range

    watcher = threading.Thread(target=silence_in_the_climb, daemon=True)
    watcher.start()
    with pytest.raises(LinkError, match="link to the vehicle lost") as info:
        vehicle.takeoff(40.0, timeout_s=120.0)
    watcher.join(5.0)
    assert info.value.result == "CONNECTION_LOST"
    assert silenced_at_s, "the climb began"
    # MAVSDK's heartbeat timeout (3 s) and the grace (3 s): seconds, not the 120 s timeout.
    assert time.monotonic() - silenced_at_s[0] < 60.0
