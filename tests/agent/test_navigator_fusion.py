"""The navigator deciding on evidence fused over frames, against per-frame decisions (fakes only).

A fake recognizer answers truly except where a test injects one confident wrong answer; the
same flight is flown with the evidence filter (``fused=True``) and without it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import pytest
from nav_fakes import GRID, FakeMatch, FakeRecognition, WrongAnswer
from nav_fakes import setup_navigator as _setup

from uasnav.agent.navigation_log import NavState, RecognitionRecord
from uasnav.agent.navigator import Navigator
from uasnav.world.grid import Landmark


def _wrong_in_state(
    holder: list[Navigator], state: NavState, nth: int, answer: FakeMatch, *, relocalise: bool = False
) -> WrongAnswer:
    """Answer ``answer`` to the ``nth`` query made in ``state`` (a relocalisation query if asked)."""
    seen = [0]

    def wrong(call: int, candidates: Sequence[Landmark] | None) -> FakeRecognition | None:
        if not holder or holder[0].state is not state or (candidates is None) != relocalise:
            return None
        seen[0] += 1
        return FakeRecognition(answer, 0.9) if seen[0] == nth else None

    return wrong


def _injected(records: list[RecognitionRecord], answer: FakeMatch) -> RecognitionRecord:
    hits = [
        r
        for r in records
        if r.landmark_id == answer.landmark_id
        and r.offset_east_m == answer.offset_east_m
        and r.offset_north_m == answer.offset_north_m
    ]
    assert len(hits) == 1, "the wrong answer was injected exactly once"
    return hits[0]


def test_when_every_frame_agrees_fused_decisions_are_the_per_frame_ones() -> None:
    # Not slower to react: the fused flight takes every fix the per-frame flight takes, at the
    # same frame, so the two flights are the same command for command.
    per_frame = _setup()[0].run()
    fused = _setup(fused=True)[0].run()
    assert fused.reached_goal and per_frame.reached_goal
    assert fused.log.fusion_rejections == 0
    assert fused.log.transitions == per_frame.log.transitions
    assert fused.log.commands == per_frame.log.commands
    assert all(r.used for r in fused.log.recognitions if r.landmark_id is not None)
    assert all(0.9 <= r.fused_probability <= 1.0 for r in fused.log.recognitions if r.used)


@pytest.mark.parametrize("fused", [True, False])
def test_a_wrong_recognition_mid_transit_moves_only_the_per_frame_navigator(fused: bool) -> None:
    # The 6th frame of the first leg (r2c0 -> r1c0, north) is answered "over r2c1's centre":
    # 40 m east of the truth, among the candidates.
    answer = FakeMatch("r2c1", 0.0, 0.0)
    holder: list[Navigator] = []
    navigator, vehicle = _setup(fused=fused, wrong=_wrong_in_state(holder, NavState.TRANSIT, 6, answer))
    holder.append(navigator)
    outcome = navigator.run()
    assert outcome.reached_goal, outcome.reason
    record = _injected(outcome.log.recognitions, answer)
    from_it = [c for c in outcome.log.commands if c.frame_sequence == record.frame_sequence and c.is_motion]
    r2c1 = GRID.landmark("r2c1")
    if fused:
        # Outvoted by the frames before it: no fix, no command, the estimate stays with the truth.
        assert not record.used and math.isnan(record.estimate_east_m)
        assert record.fused_landmark_id in ("r2c0", "r1c0")
        assert from_it == []
        assert outcome.log.fusion_rejections == 1
    else:
        # Acted on: the estimate jumps to r2c1 and the vehicle is sent back west, toward r1c0.
        assert record.used
        assert record.estimate_east_m == pytest.approx(r2c1.center_east_m, abs=1.0)
        assert len(from_it) == 1 and from_it[0].east_m_s < 0.0
        assert outcome.log.fusion_rejections == 0
    assert outcome.log.visited == ["r2c0", "r1c0", "r0c0", "r0c1", "r0c2"]
    truth_east = [east for (_, east, _, up) in vehicle.trace if up > 25.0]
    start_east = GRID.landmark("r2c0").center_east_m
    # The per-frame navigator's one wrong command is slewed and short-lived; it never drives the
    # vehicle far: neither flight strays more than a few metres west of the first column.
    assert min(truth_east) > start_east - 5.0


@pytest.mark.parametrize("fused", [True, False])
def test_a_wrong_relocalisation_answer_is_outvoted_only_when_fused(fused: bool) -> None:
    # Candidate matching goes blind mid-flight, so the vehicle gets lost; the first global
    # retrieval answers the far corner r0c2 (wrong: retrieval's top-1 is the weak part of
    # relocalisation), the following ones answer truly.
    answer = FakeMatch("r0c2", 0.5, -0.5)
    holder: list[Navigator] = []
    navigator, _ = _setup(
        fused=fused,
        blind_after_s=12.0,
        blind_until_s=24.0,
        wrong=_wrong_in_state(holder, NavState.RELOCALISING, 1, answer, relocalise=True),
    )
    holder.append(navigator)
    outcome = navigator.run()
    record = _injected(outcome.log.recognitions, answer)
    assert record.kind == "global"
    relocalised = [t.reason for t in outcome.log.transitions if t.reason.startswith("relocalised over")]
    assert relocalised, "the vehicle was lost and relocalised"
    if fused:
        assert not record.used
        assert "r0c2" not in relocalised[0]
    else:
        assert record.used
        assert relocalised[0].startswith("relocalised over r0c2")
    assert outcome.reached_goal, outcome.reason


def test_a_wrong_first_recognition_is_overturned_within_a_few_frames() -> None:
    # The very first frame says "over r2c1": with nothing before it the belief takes it; the true
    # frames that follow agree with each other and overturn it within three frames.
    answer = FakeMatch("r2c1", 0.0, 0.0)
    holder: list[Navigator] = []
    navigator, vehicle = _setup(
        fused=True, wrong=_wrong_in_state(holder, NavState.CONFIRMING_START, 1, answer)
    )
    holder.append(navigator)
    outcome = navigator.run()
    assert outcome.reached_goal, outcome.reason
    assert _injected(outcome.log.recognitions, answer).used
    assert 1 <= outcome.log.fusion_rejections <= 2
    goal = GRID.landmark("r0c2")
    assert math.hypot(vehicle.east_m - goal.center_east_m, vehicle.north_m - goal.center_north_m) < 3.0


def test_fused_flights_are_deterministic() -> None:
    first = _setup(fused=True, noise_m=1.0)[0].run()
    second = _setup(fused=True, noise_m=1.0)[0].run()
    assert first.log.commands == second.log.commands
    # Every field but the wall-clock latency and the CPU time.
    strip = [dataclasses.replace(r, latency_s=0.0, cpu_s=0.0) for r in first.log.recognitions]
    assert strip == [dataclasses.replace(r, latency_s=0.0, cpu_s=0.0) for r in second.log.recognitions]
    # The CPU time is the recognition's own, never more than the wall clock it took.
    assert all(0.0 <= r.cpu_s <= r.latency_s + 1e-3 for r in first.log.recognitions)


def test_over_changed_ground_refused_frames_keep_the_fused_position_fixed() -> None:
    # Only one frame in 20 is accepted alone; the others place the vehicle truly with a likelihood
    # ratio of 30, and one in four of those is a chance placement at a random candidate (ratio 1.5).
    # Weighed into the fused belief and linked by the motion, the true placements add up; the
    # per-frame navigator only has the rare accepted frames.
    navigator, _ = _setup(fused=True, changed_ground=True)
    fused = navigator.run()
    per_frame = _setup(changed_ground=True)[0].run()
    assert fused.reached_goal, fused.reason
    weak_fixes = [r for r in fused.log.recognitions if r.used and r.weak_landmark_id is not None]
    accepted_fixes = [r for r in fused.log.recognitions if r.used and r.weak_landmark_id is None]
    assert len(weak_fixes) > 5 * len(accepted_fixes)
    assert all(r.landmark_id is None for r in weak_fixes)
    # The chance placements (ratio 1.5, a random candidate and offset) became a fix only where one
    # fell inside the window of a belief that was sure (weak_fix_sure_probability): never far off.
    chance = [r for r in fused.log.recognitions if r.weak_likelihood_ratio == 1.5]
    used = [r for r in chance if r.used]
    assert chance and len(used) <= 0.1 * len(chance)
    positions = navigator.recognizer.camera.positions  # type: ignore[attr-defined]
    for r in used:
        truth = positions[r.frame_sequence]
        assert r.fused_probability >= navigator.config.weak_fix_sure_probability
        assert abs(r.position_east_m - truth[0]) < 0.1 * GRID.spacing_east_m + 1.0
        assert abs(r.position_north_m - truth[1]) < 0.1 * GRID.spacing_north_m + 1.0
    # With the rare accepted frames alone the centring never converges: lost, then the failsafe.
    assert not per_frame.reached_goal and per_frame.log.relocalisations >= 3


def test_without_fusion_a_refused_frame_never_moves_the_vehicle() -> None:
    navigator, _ = _setup(changed_ground=True)
    outcome = navigator.run()
    assert all(r.weak_landmark_id is None for r in outcome.log.recognitions)
    assert all(c.frame_recognised for c in outcome.log.commands if c.is_motion)


@pytest.mark.parametrize("gather", [True, False])
def test_relocalisation_over_changed_ground_gathers_refused_frames_on_every_frame(gather: bool) -> None:
    # Mid-transit the frames stop placing the vehicle: it is lost and relocalises, with one try
    # left. From then on every frame is refused alone: half place it truly (likelihood ratio 4),
    # half are chance placements (ratio 1.5), and global retrieval finds nothing. Alternating
    # retrieval with the local candidates, 8 frames hold 4 local ones (about 2 true placements):
    # too few to add up. Matching the local candidates on every frame while their refused frames
    # keep placing the vehicle, the belief adds up and gives the fix; gather=False is the old rule.
    from nav_fakes import FakeLapsingGroundRecognizer

    changes = {} if gather else {"relocalise_gather_frames": 0}
    navigator, vehicle = _setup(
        fused=True,
        recognizer_type=FakeLapsingGroundRecognizer,
        max_relocalisations=1,
        **changes,  # type: ignore[arg-type]
    )
    recognizer = navigator.recognizer
    assert isinstance(recognizer, FakeLapsingGroundRecognizer)
    recognizer.weak_ratio = 4.0
    recognizer.relocalising = lambda: navigator.state is NavState.RELOCALISING
    outcome = navigator.run()
    relocalising = [r for r in outcome.log.recognitions if r.state == NavState.RELOCALISING.value]
    assert relocalising, "the vehicle was lost"
    if not gather:
        assert not outcome.reached_goal and "relocalisation failed" in outcome.reason
        assert {r.kind for r in relocalising} == {"global", "candidates"}
        return
    assert outcome.reached_goal, outcome.reason
    assert outcome.log.relocalisations == 1
    # The first frame of the try is local; from its refused placement on every frame is local.
    assert all(r.kind == "candidates" for r in relocalising)
    fix = relocalising[-1]
    assert fix.used and fix.weak_landmark_id is not None and fix.weak_likelihood_ratio == 4.0
    truth = recognizer.camera.positions[fix.frame_sequence]
    assert math.hypot(fix.estimate_east_m - truth[0], fix.estimate_north_m - truth[1]) < 2.0
    goal = GRID.landmark("r0c2")
    assert math.hypot(vehicle.east_m - goal.center_east_m, vehicle.north_m - goal.center_north_m) < 3.0


def test_a_start_seen_only_in_refused_frames_is_relocalised_around_the_start() -> None:
    # Over changed ground from take-off on: the start is never accepted alone, so confirming it
    # fails before any fix, and global retrieval finds nothing. The vehicle has not been moved
    # (no motion without a recognised frame): relocalisation matches the landmarks around the
    # start, whose refused frames add up in the fused belief (the old rule had no estimate, so
    # no local candidates: retrieval alone, lost 4 times).
    from nav_fakes import FakeLapsingGroundRecognizer

    navigator, vehicle = _setup(fused=True, recognizer_type=FakeLapsingGroundRecognizer)
    recognizer = navigator.recognizer
    assert isinstance(recognizer, FakeLapsingGroundRecognizer)
    recognizer.lapse_after_s = 0.0
    recognizer.weak_ratio = 4.0
    recognizer.relocalising = lambda: navigator.state is NavState.RELOCALISING
    outcome = navigator.run()
    assert outcome.reached_goal, outcome.reason
    reasons = [t.reason for t in outcome.log.transitions]
    assert any(r.startswith("start landmark r2c0 not recognised") for r in reasons)
    first_fix = next(r for r in outcome.log.recognitions if r.used)
    assert first_fix.state == NavState.RELOCALISING.value and first_fix.kind == "candidates"
    assert first_fix.weak_landmark_id is not None
    truth = recognizer.camera.positions[first_fix.frame_sequence]
    assert math.hypot(first_fix.estimate_east_m - truth[0], first_fix.estimate_north_m - truth[1]) < 2.0
    # Nothing moved the vehicle before that fix.
    assert all(not c.is_motion for c in outcome.log.commands if c.time_s < first_fix.time_s)
    goal = GRID.landmark("r0c2")
    assert math.hypot(vehicle.east_m - goal.center_east_m, vehicle.north_m - goal.center_north_m) < 3.0


@pytest.mark.parametrize("sure", [True, False])
def test_refused_frames_under_the_ratio_rule_fix_where_the_belief_is_sure(sure: bool) -> None:
    # From 13 s on every frame is refused alone and places the vehicle truly at a likelihood ratio
    # of 2, under min_weak_likelihood_ratio (3). The belief the accepted frames built stays sure as
    # these frames agree with it: they give fixes, and the flight goes on. With the ratio rule alone
    # (weak_fix_sure_probability above 1) no frame fixes from then on: lost, then the failsafe.
    from nav_fakes import FakeLapsingGroundRecognizer

    changes = {} if sure else {"weak_fix_sure_probability": 1.01}
    navigator, vehicle = _setup(fused=True, recognizer_type=FakeLapsingGroundRecognizer, **changes)  # type: ignore[arg-type]
    recognizer = navigator.recognizer
    assert isinstance(recognizer, FakeLapsingGroundRecognizer)
    recognizer.weak_ratio, recognizer.chance_fraction = 2.0, 0.0
    recognizer.relocalising = lambda: True  # refused placements from the lapse on, not blindness
    outcome = navigator.run()
    weak_fixes = [r for r in outcome.log.recognitions if r.used and r.weak_landmark_id is not None]
    if not sure:
        assert not outcome.reached_goal and not weak_fixes
        return
    assert outcome.reached_goal, outcome.reason
    assert len(weak_fixes) > 20
    assert all(r.weak_likelihood_ratio == 2.0 and r.fused_probability >= 0.98 for r in weak_fixes)
    for r in weak_fixes:
        truth = recognizer.camera.positions[r.frame_sequence]
        assert math.hypot(r.estimate_east_m - truth[0], r.estimate_north_m - truth[1]) < 2.0
    goal = GRID.landmark("r0c2")
    assert math.hypot(vehicle.east_m - goal.center_east_m, vehicle.north_m - goal.center_north_m) < 3.0
