"""The position estimator and the arrival rule on their own: fixes, dead reckoning, arrival."""

from __future__ import annotations

import math

import pytest

from uasnav.agent.arrival import ArrivalRule
from uasnav.agent.estimator import PositionEstimator, optical_axis_ground_offset_m
from uasnav.link.vehicle import FlightMode, LandedState, Telemetry, VelocityCommand
from uasnav.world.grid import LandmarkGrid

LANDMARK = LandmarkGrid(rows=3, cols=3).landmark("r1c1")


def _attitude(roll_rad: float = 0.0, pitch_rad: float = 0.0, altitude_m: float = 60.0) -> Telemetry:
    return Telemetry(
        time_s=0.0,
        connected=True,
        armed=True,
        flight_mode=FlightMode.OFFBOARD,
        landed_state=LandedState.IN_AIR,
        altitude_m=altitude_m,
        roll_rad=roll_rad,
        pitch_rad=pitch_rad,
        yaw_ned_rad=0.0,
    )


def test_a_level_fix_is_the_landmark_plus_the_offset_and_dead_reckoning_integrates_the_command() -> None:
    estimator = PositionEstimator()
    estimator.start(0.0)
    estimator.fix(LANDMARK, 3.0, -2.0, _attitude(), frame_age_s=None, now_s=1.0)
    estimate = estimator.estimate
    assert estimate is not None and (estimate.east_m, estimate.north_m) == (
        LANDMARK.center_east_m + 3.0,
        LANDMARK.center_north_m - 2.0,
    )
    estimator.command_sent(VelocityCommand(north_m_s=4.0, east_m_s=-3.0, down_m_s=0.0, yaw_ned_rad=0.0), 1.0)
    estimator.advance(3.0)
    estimate = estimator.estimate
    assert estimate is not None
    assert estimate.east_m == pytest.approx(LANDMARK.center_east_m + 3.0 - 6.0)
    assert estimate.north_m == pytest.approx(LANDMARK.center_north_m - 2.0 + 8.0)
    assert estimator.travel_since_fix_m == pytest.approx(10.0)  # 5 m/s for 2 s
    assert estimate.uncertainty_m == pytest.approx(1.0 + 0.1 * 10.0)


def test_a_tilted_fix_is_corrected_and_an_old_frame_is_aged_by_the_active_command() -> None:
    estimator = PositionEstimator()
    estimator.command_sent(VelocityCommand(north_m_s=2.0, east_m_s=0.0, down_m_s=0.0, yaw_ned_rad=0.0), 0.0)
    pitch = math.radians(-10.0)  # nose down, heading north: the image centre is behind the vehicle
    east, north = estimator.fix(LANDMARK, 0.0, 0.0, _attitude(pitch_rad=pitch), frame_age_s=0.5, now_s=5.0)
    axis_east, axis_north = optical_axis_ground_offset_m(0.0, pitch, 0.0, 60.0)
    assert (east, north) == (-axis_east, -axis_north) and north > 10.0
    estimate = estimator.estimate
    assert estimate is not None and estimate.north_m == pytest.approx(LANDMARK.center_north_m + north + 1.0)
    assert estimator.last_fix_s == 5.0 and estimator.travel_since_fix_m == 0.0


def test_no_fix_from_an_offset_that_is_not_finite() -> None:
    estimator = PositionEstimator()
    estimator.fix(LANDMARK, math.nan, 1.0, _attitude(), frame_age_s=None, now_s=1.0)
    assert estimator.estimate is None and estimator.last_fix_s == -math.inf


def test_arrival_needs_the_mean_of_fixes_inside_the_radius_a_settled_vehicle_and_consecutive_frames() -> None:
    rule = ArrivalRule(radius_m=2.0, frames=2, window=4, max_speed_m_s=1.5)
    rule.start()
    assert not rule.update(8.0, 0.0, speed_m_s=0.5).arrived
    # Close now, but the mean of the window still remembers 8 m.
    assert not rule.update(0.5, 0.0, speed_m_s=0.5).arrived
    assert not rule.update(0.5, 0.0, speed_m_s=0.5).arrived
    judged = [rule.update(0.2, 0.0, speed_m_s=0.5) for _ in range(3)]
    # The mean is 2.3 m (8 m still in the window), then two consecutive fixes inside: arrived.
    assert [j.arrived for j in judged] == [False, False, True]
    rule.start()
    assert not rule.update(0.1, 0.0, speed_m_s=3.0).arrived  # too fast to count
    assert not rule.update(0.1, 0.0, speed_m_s=0.5).arrived
    rule.missed()  # a frame without a fix breaks the run
    assert not rule.update(0.1, 0.0, speed_m_s=0.5).arrived
    assert rule.update(0.1, 0.0, speed_m_s=0.5).arrived


def test_a_timed_out_centring_arrives_within_twice_the_radius() -> None:
    rule = ArrivalRule(radius_m=2.0, frames=2, window=4, max_speed_m_s=1.5)
    rule.start()
    judgement = rule.update(3.5, 0.0, speed_m_s=0.5, timed_out=True)
    assert judgement.arrived and judgement.mean_distance_m == pytest.approx(3.5) and judgement.fixes == 1
    rule.start()
    assert not rule.update(4.5, 0.0, speed_m_s=0.5, timed_out=True).arrived
