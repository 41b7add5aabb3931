"""The navigator state machine against small fakes (no simulator): behaviour and invariants."""

from __future__ import annotations

import math

import pytest
from nav_fakes import GRID
from nav_fakes import setup_navigator as _setup

from uasnav.agent.navigation_log import NavState
from uasnav.agent.navigator import centring_velocity, is_blank
from uasnav.world.grid import Direction


def test_reaches_the_goal_along_the_optimal_path_and_lands_centred() -> None:
    navigator, vehicle = _setup()
    outcome = navigator.run()
    assert outcome.reached_goal, outcome.reason
    assert outcome.final_state is NavState.DONE
    assert outcome.log.visited == ["r2c0", "r1c0", "r0c0", "r0c1", "r0c2"]
    assert outcome.log.actions == ["NORTH", "NORTH", "EAST", "EAST"]
    goal = GRID.landmark("r0c2")
    # Landed within the arrival radius (+ the fake's matching noise) of the goal.
    assert math.hypot(vehicle.east_m - goal.center_east_m, vehicle.north_m - goal.center_north_m) < 3.0
    assert not vehicle.armed and vehicle.up_m == 0.0
    assert vehicle.calls[:3] == ["takeoff", "arm", "offboard"] and vehicle.calls[-1] == "land"
    # Altitude was held while flying (the setpoints hold 30 m; the fake tracks them).
    flying = [up for (t, _, _, up) in vehicle.trace if outcome.start_time_s < t < outcome.end_time_s - 40]
    assert max(abs(up - 30.0) for up in flying[: len(flying) // 2]) < 0.5
    # Never faster than cruise, always north heading.
    assert max(c.horizontal_speed_m_s for _, c in vehicle.sent) <= 5.0 + 1e-9
    assert all(c.yaw_ned_rad == 0.0 for _, c in vehicle.sent)


def test_every_motion_command_comes_from_a_recognised_frame() -> None:
    navigator, _ = _setup()
    outcome = navigator.run()
    motion = [c for c in outcome.log.commands if c.is_motion]
    assert motion, "the mission flew, so there were motion commands"
    recognised_frames = {r.frame_sequence for r in outcome.log.recognitions if r.landmark_id is not None}
    assert all(c.frame_recognised and c.frame_sequence in recognised_frames for c in motion)


def test_every_transition_is_logged(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level("INFO", logger="uasnav.agent.navigator")
    navigator, _ = _setup()
    outcome = navigator.run()
    states = [t.target for t in outcome.log.transitions]
    assert states[:3] == ["taking_off", "confirming_start", "centering"]
    assert states[-2:] == ["landing", "done"]
    logged = [r.getMessage() for r in caplog.records if "->" in r.getMessage()]
    assert len(logged) == len(outcome.log.transitions)


def test_deterministic_for_the_same_inputs() -> None:
    first = _setup()[0].run()
    second = _setup()[0].run()
    assert first.log.commands == second.log.commands
    assert first.log.transitions == second.log.transitions


def test_blank_camera_mid_mission_holds_then_engages_the_failsafe() -> None:
    navigator, vehicle = _setup(blank_after_s=25.0, failsafe="land")
    outcome = navigator.run()
    assert not outcome.reached_goal
    assert outcome.failsafe_engaged == "land"
    states = [t.target for t in outcome.log.transitions]
    assert "holding_blind" in states and "failsafe" in states
    assert states.index("holding_blind") < states.index("failsafe")
    blank_start = 25.0
    late_motion = [c for c in outcome.log.commands if c.time_s > blank_start + 0.5 and c.is_motion]
    assert late_motion == [], "no motion may be commanded from blank frames"
    assert vehicle.calls[-2:] == ["hold", "land"]
    assert not vehicle.armed


def test_missing_frames_hold_then_failsafe_return() -> None:
    navigator, vehicle = _setup(missing_after_s=25.0)
    outcome = navigator.run()
    assert outcome.failsafe_engaged == "return"
    assert "return" in vehicle.calls
    assert all(not c.is_motion for c in outcome.log.commands if c.time_s > 26.0)


def test_lost_then_relocalised_resumes_and_reaches_the_goal() -> None:
    # The candidate matcher goes blind for 12 s mid-transit; global relocalisation still works.
    navigator, vehicle = _setup(blind_after_s=12.0, blind_until_s=24.0, relocalise_works=True)
    outcome = navigator.run()
    states = [t.target for t in outcome.log.transitions]
    assert states.index("lost") < states.index("relocalising") < len(states) - 3
    assert outcome.log.relocalisations >= 1
    lost_at = next(t.time_s for t in outcome.log.transitions if t.target == "lost")
    # Lost means 1.5 x the 30 m step flown without a fix, and then a stop.
    after = [c for c in outcome.log.commands if c.time_s >= lost_at]
    assert not after[0].is_motion
    assert outcome.reached_goal, outcome.reason
    assert all(c.frame_recognised for c in outcome.log.commands if c.is_motion)
    goal = GRID.landmark("r0c2")
    assert math.hypot(vehicle.east_m - goal.center_east_m, vehicle.north_m - goal.center_north_m) < 3.0


def test_repeated_relocalisation_failures_end_in_the_failsafe() -> None:
    navigator, vehicle = _setup(blind_after_s=12.0, relocalise_works=False, max_relocalisations=2)
    outcome = navigator.run()
    assert outcome.failsafe_engaged == "return"
    assert outcome.log.relocalisations == 2
    assert "lost 3 times" in outcome.reason
    assert not vehicle.armed


def test_link_loss_aborts_and_leaves_the_vehicle_to_its_failsafe() -> None:
    navigator, vehicle = _setup(link_lost_at_s=30.0)
    outcome = navigator.run()
    assert outcome.final_state is NavState.ABORTED
    assert "link" in outcome.reason
    assert outcome.failsafe_engaged is None  # the agent did not (could not) command one
    assert vehicle.mode.value == "return"
    grace_s = navigator.config.link_loss_grace_s
    assert all(c.time_s <= 30.0 + grace_s + 0.5 for c in outcome.log.commands)


def test_policy_leaving_the_grid_triggers_the_failsafe() -> None:
    navigator, _ = _setup(force=Direction.WEST)
    outcome = navigator.run()
    assert outcome.failsafe_engaged == "return"
    assert "leaves the grid" in outcome.reason


def test_time_limit_triggers_the_failsafe() -> None:
    navigator, _ = _setup(time_limit_s=20.0)
    outcome = navigator.run()
    assert outcome.failsafe_engaged == "return"
    assert "time limit" in outcome.reason


def test_centring_velocity_points_back_and_is_capped() -> None:
    east, north = centring_velocity(10.0, -4.0, gain_per_s=0.5, max_speed_m_s=100.0)
    assert (east, north) == (-5.0, 2.0)
    east, north = centring_velocity(100.0, 0.0, gain_per_s=0.5, max_speed_m_s=5.0)
    assert math.isclose(math.hypot(north, east), 5.0) and east < 0.0


def test_is_blank() -> None:
    import numpy as np

    assert is_blank(np.zeros((48, 64, 3), np.uint8), 3.0)
    assert is_blank(np.full((48, 64, 3), 200, np.uint8), 3.0)
    assert not is_blank(np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8), 3.0)


def test_tilt_correction_of_a_body_fixed_nadir_camera() -> None:
    from uasnav.agent.estimator import optical_axis_ground_offset_m

    # Nose down 10 deg heading north (accelerating north): the camera looks back, 60 m x tan 10.
    east, north = optical_axis_ground_offset_m(0.0, math.radians(-10.0), 0.0, 60.0)
    assert math.isclose(north, -60.0 * math.tan(math.radians(10.0)), rel_tol=1e-9) and abs(east) < 1e-9
    # Right side down (positive FRD roll): the camera looks left, i.e. west when heading north.
    east, north = optical_axis_ground_offset_m(math.radians(5.0), 0.0, 0.0, 60.0)
    assert abs(north) < 1e-9 and math.isclose(east, -60.0 * math.tan(math.radians(5.0)), rel_tol=1e-9)
    # Heading east, nose down: looks west. Unknown attitude: no correction.
    east, north = optical_axis_ground_offset_m(0.0, math.radians(-10.0), math.pi / 2, 60.0)
    assert abs(north) < 1e-9 and east < -10.0
    assert optical_axis_ground_offset_m(math.nan, 0.0, 0.0, 60.0) == (0.0, 0.0)


def test_motion_commands_are_slew_limited() -> None:
    import itertools

    navigator, _ = _setup()
    outcome = navigator.run()
    limit = navigator.config.max_accel_m_s2
    checked = 0
    for previous, current in itertools.pairwise(outcome.log.commands):
        if not (current.frame_recognised and current.is_motion):
            continue
        dt = current.time_s - previous.time_s
        change = math.hypot(current.north_m_s - previous.north_m_s, current.east_m_s - previous.east_m_s)
        assert change <= limit * max(dt, 1e-3) + 1e-6
        checked += 1
    assert checked > 50


def test_path_candidates_match_only_current_and_target() -> None:
    navigator, _ = _setup(candidates="path")
    outcome = navigator.run()
    assert outcome.reached_goal, outcome.reason
    counts = navigator.recognizer.candidate_counts  # type: ignore[attr-defined]
    assert max(counts[1:]) <= 2  # after the start confirmation: the current landmark and the target
    paper, _ = _setup()
    paper.run()
    assert max(paper.recognizer.candidate_counts) >= 4  # type: ignore[attr-defined]


def test_relocalisation_verifies_the_landmarks_around_the_estimate_when_retrieval_fails() -> None:
    # Candidate matching is blind for a while, global retrieval never works: the vehicle gets
    # lost, stops, and recovers from the landmarks around its dead-reckoned estimate.
    navigator, _ = _setup(blind_after_s=12.0, blind_until_s=24.0, relocalise_works=False)
    outcome = navigator.run()
    assert outcome.log.relocalisations >= 1
    reasons = [t.reason for t in outcome.log.transitions]
    assert any(r.startswith("relocalised over") for r in reasons), reasons
    assert outcome.reached_goal, outcome.reason


def test_arrival_is_judged_on_the_mean_of_scattered_fixes() -> None:
    # Weak matches place the vehicle with metres of scatter: no single fix is reliably within
    # the 2 m radius, their mean is.
    navigator, vehicle = _setup(noise_m=2.0)
    outcome = navigator.run()
    assert outcome.reached_goal, outcome.reason
    arrivals = [t.reason for t in outcome.log.transitions if t.reason.startswith("arrived over")]
    assert len(arrivals) == 5 and all("mean of" in r for r in arrivals)
    goal = GRID.landmark("r0c2")
    assert math.hypot(vehicle.east_m - goal.center_east_m, vehicle.north_m - goal.center_north_m) < 3.0


class _TiltedVehicle:
    """The fake vehicle reporting a constant nose-down pitch (as in an acceleration)."""

    def __init__(self, vehicle, pitch_rad: float) -> None:  # type: ignore[no-untyped-def]
        self._vehicle, self.pitch_rad = vehicle, pitch_rad

    def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
        return getattr(self._vehicle, name)

    def telemetry(self):  # type: ignore[no-untyped-def]
        import dataclasses

        return dataclasses.replace(self._vehicle.telemetry(), pitch_rad=self.pitch_rad)

    def telemetry_at(self, time_s: float, *, on_vehicle_clock: bool = False):  # type: ignore[no-untyped-def]
        return self.telemetry()


class _RectifyingRecognizer:
    """A recognizer that rectifies by attitude: its sightings already place the camera."""

    rectifies = True

    def __init__(self, inner) -> None:  # type: ignore[no-untyped-def]
        self.inner = inner
        self.attitudes: list = []  # type: ignore[type-arg]
        self.plain_calls = 0

    def recognise(self, image_bgr, candidates):  # type: ignore[no-untyped-def]
        self.plain_calls += 1
        return self.inner.recognise(image_bgr, candidates)

    def relocalise(self, image_bgr):  # type: ignore[no-untyped-def]
        self.plain_calls += 1
        return self.inner.relocalise(image_bgr)

    def recognise_at(self, image_bgr, candidates, attitude):  # type: ignore[no-untyped-def]
        self.attitudes.append(attitude)
        return self.inner.recognise(image_bgr, candidates)

    def relocalise_at(self, image_bgr, attitude):  # type: ignore[no-untyped-def]
        self.attitudes.append(attitude)
        return self.inner.relocalise(image_bgr)


def test_a_rectifying_recognizer_gets_each_frames_attitude_and_its_fixes_are_not_tilt_corrected() -> None:
    from uasnav.agent.navigator import Navigator

    pitch = math.radians(-10.0)
    for rectifying in (True, False):
        plain, vehicle = _setup(noise_m=0.0)
        tilted = _TiltedVehicle(vehicle, pitch)
        recognizer = _RectifyingRecognizer(plain.recognizer) if rectifying else plain.recognizer
        navigator = Navigator(
            plain.config,
            vehicle=tilted,  # type: ignore[arg-type]
            frames=plain.frames,
            recognizer=recognizer,
            policy=plain.policy,
            grid=plain.grid,
            safety=plain.safety,
        )
        navigator.run()
        record = next(r for r in navigator.log.recognitions if r.landmark_id is not None)
        landmark = plain.grid.landmark(record.landmark_id)
        implied = (
            record.position_east_m - landmark.center_east_m,
            record.position_north_m - landmark.center_north_m,
        )
        if rectifying:
            # The sighting's offset is the camera's: taken as it is, with the frame's attitude passed on.
            assert implied == pytest.approx((record.offset_east_m, record.offset_north_m))
            assert recognizer.attitudes and all(a.pitch_rad == pitch for a in recognizer.attitudes)
            assert recognizer.plain_calls == 0
        else:
            # The image centre's offset, corrected for the 10 deg tilt at 30 m: 5.3 m.
            shift = record.offset_north_m - implied[1]
            assert shift == pytest.approx(-30.0 * math.tan(math.radians(10.0)), rel=0.05)


@pytest.mark.parametrize("climb", [True, False])
def test_a_landmark_that_cannot_be_recognised_is_relocalised_from_higher_up(climb: bool) -> None:
    # r0c1, on the route, cannot be recognised at the mission altitude (30 m): centring over it
    # finds nothing, so the vehicle is lost and relocalises. The first try, at 30 m, fails; from the
    # second on it climbs to 1.6 x (48 m), where the frame sees round the patch, relocalises, centres,
    # and comes back down to 30 m for the rest of the route. Never climbing (factor 1) it is lost 4 times.
    from nav_fakes import FakeUnrecognisablePatchRecognizer

    changes = {} if climb else {"relocalise_climb_factor": 1.0}
    navigator, vehicle = _setup(
        recognizer_type=FakeUnrecognisablePatchRecognizer,
        **changes,  # type: ignore[arg-type]
    )
    outcome = navigator.run()
    recognizer = navigator.recognizer
    assert isinstance(recognizer, FakeUnrecognisablePatchRecognizer)
    reasons = [t.reason for t in outcome.log.transitions]
    assert any(r.startswith("r0c1 not recognised") for r in reasons), reasons
    # No horizontal motion from an unrecognised frame, climbing or not.
    assert all(c.frame_recognised for c in outcome.log.commands if c.is_motion)
    peak_m = max(up for _, _, _, up in vehicle.trace)
    if not climb:
        assert not outcome.reached_goal and "lost 4 times" in outcome.reason
        assert peak_m < 31.0
        return
    assert outcome.reached_goal, outcome.reason
    assert outcome.log.relocalisations == 2
    assert any("climbing to 48 m" in r for r in reasons)
    assert 46.0 <= peak_m <= 50.0  # 1.6 x 30 m, within the vertical servo's overshoot
    # Relocalised over the patch from above; the rest of the route at the mission altitude again.
    assert any(r.startswith("relocalised over r0c1") for r in reasons)
    goal = GRID.landmark("r0c2")
    assert math.hypot(vehicle.east_m - goal.center_east_m, vehicle.north_m - goal.center_north_m) < 3.0
    # From the arrival over r0c1 on, the vertical command only descends, back toward 30 m.
    arrived = next(t.time_s for t in outcome.log.transitions if t.reason.startswith("arrived over r0c1"))
    assert all(c.down_m_s >= 0.0 for c in outcome.log.commands if c.time_s > arrived)
    landing = next(t.time_s for t in outcome.log.transitions if t.target == NavState.LANDING.value)
    assert min(up for t, _, _, up in vehicle.trace if arrived <= t <= landing) < 36.0
