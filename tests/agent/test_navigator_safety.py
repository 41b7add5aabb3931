"""The agent's own limits: geofence on the visual estimate, speed cap, altitude band."""

from __future__ import annotations

import math

from uasnav.agent.estimator import PositionEstimate
from uasnav.agent.navigator import Navigator
from uasnav.agent.safety import Geofence, SafetyLimits, limit_command
from uasnav.link.vehicle import VelocityCommand
from uasnav.world.grid import LandmarkGrid

GRID = LandmarkGrid(rows=3, cols=3)
LIMITS = SafetyLimits(
    geofence=Geofence.around_grid(GRID, 10.0), max_speed_m_s=6.0, max_altitude_m=100.0, min_altitude_m=10.0
)


def test_geofence_is_the_grid_area_plus_the_margin() -> None:
    fence = LIMITS.geofence
    assert (fence.min_east_m, fence.max_east_m) == (-70.0, 70.0)
    assert (fence.min_north_m, fence.max_north_m) == (-55.0, 55.0)
    assert fence.contains(0.0, 0.0) and not fence.contains(71.0, 0.0)


def test_speed_is_capped_keeping_the_direction() -> None:
    limited = limit_command(VelocityCommand(8.0, 6.0, 0.0, 0.0), LIMITS, altitude_m=60.0, estimate=None)
    assert math.isclose(limited.command.horizontal_speed_m_s, 6.0)
    assert math.isclose(limited.command.north_m_s / limited.command.east_m_s, 8.0 / 6.0)
    assert limited.was_limited and "capped" in limited.reasons[0]


def test_outside_the_fence_only_inward_motion_remains() -> None:
    outside = PositionEstimate(east_m=75.0, north_m=-60.0, uncertainty_m=1.0)
    limited = limit_command(VelocityCommand(-2.0, 3.0, 0.0, 0.0), LIMITS, altitude_m=60.0, estimate=outside)
    assert limited.command.east_m_s == 0.0  # further east is out
    assert limited.command.north_m_s == 0.0  # further south is out
    inward = limit_command(VelocityCommand(2.0, -3.0, 0.0, 0.0), LIMITS, altitude_m=60.0, estimate=outside)
    assert (inward.command.north_m_s, inward.command.east_m_s) == (2.0, -3.0) and not inward.was_limited


def test_altitude_band() -> None:
    high = limit_command(VelocityCommand(0.0, 0.0, -1.0, 0.0), LIMITS, altitude_m=100.5, estimate=None)
    assert high.command.down_m_s == 0.0
    low = limit_command(VelocityCommand(0.0, 0.0, 1.0, 0.0), LIMITS, altitude_m=9.0, estimate=None)
    assert low.command.down_m_s == 0.0
    fine = limit_command(VelocityCommand(0.0, 0.0, 1.0, 0.0), LIMITS, altitude_m=50.0, estimate=None)
    assert fine.command.down_m_s == 1.0


def test_dead_reckoning_grows_the_uncertainty() -> None:
    estimate = PositionEstimate(0.0, 0.0, 1.0).advanced(VelocityCommand(3.0, 4.0, 0.0, 0.0), 2.0)
    assert (estimate.east_m, estimate.north_m) == (8.0, 6.0)
    assert math.isclose(estimate.uncertainty_m, 1.0 + 0.1 * 10.0)


def test_navigator_respects_the_cap_in_flight() -> None:
    from nav_fakes import FakeCamera, FakeRecognizer, FakeVehicle, OraclePolicy

    from uasnav.agent.navigator import NavigatorConfig

    vehicle = FakeVehicle()
    start = GRID.landmark("r2c0")
    vehicle.east_m, vehicle.north_m = start.center_east_m, start.center_north_m
    camera = FakeCamera(vehicle)
    tight = SafetyLimits(
        geofence=Geofence.around_grid(GRID, 30.0), max_speed_m_s=3.0, max_altitude_m=120.0, min_altitude_m=5.0
    )
    navigator = Navigator(
        NavigatorConfig(start_id="r2c0", goal_id="r0c2", altitude_m=30.0, cruise_speed_m_s=5.0),
        vehicle=vehicle,
        frames=camera,
        recognizer=FakeRecognizer(camera, GRID),
        policy=OraclePolicy(GRID),
        grid=GRID,
        safety=tight,
    )
    outcome = navigator.run()
    assert outcome.reached_goal
    assert max(c.horizontal_speed_m_s for _, c in vehicle.sent) <= 3.0 + 1e-9
    assert any("capped" in reason for c in outcome.log.commands for reason in c.limited_by)
