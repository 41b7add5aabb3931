"""Evidence fused over frames (uasnav.vision.fusion): the filter's algebra and what it buys."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uasnav.errors import VisionError
from uasnav.vision.fusion import (
    Evidence,
    FusionConfig,
    LandmarkFilter,
    decide,
    predict,
    uniform_belief,
    update,
)
from uasnav.world.grid import LandmarkGrid

GRID = LandmarkGrid(rows=6, cols=6)  # 40 m x 30 m spacing
CONFIG = FusionConfig()


def _mean_en(belief) -> tuple[float, float]:
    return decide(belief, GRID, CONFIG).position_en_m


def test_update_concentrates_the_belief_where_the_evidence_places_the_vehicle() -> None:
    lm = GRID.landmark("r2c3")
    belief = update(
        uniform_belief(GRID, CONFIG), GRID, Evidence((lm.center_east_m + 5, lm.center_north_m - 4)), CONFIG
    )
    decision = decide(belief, GRID, CONFIG, 1)
    assert decision.landmark_id == "r2c3"
    # One frame: most of the mass within the cell (hit probability 0.9 plus the uniform part).
    assert 0.85 < decision.probability < 0.95 and decision.accepted == (decision.probability >= 0.9)
    assert decision.position_en_m[0] == pytest.approx(lm.center_east_m + 5, abs=2.0)
    assert update(belief, GRID, Evidence.none(), CONFIG) is belief  # no evidence, no change
    assert belief.probabilities.sum() == pytest.approx(1.0)


def test_predict_moves_the_belief_by_the_displacement_and_blurs_it() -> None:
    lm = GRID.landmark("r3c1")
    belief = update(
        uniform_belief(GRID, CONFIG), GRID, Evidence(lm.center_enu_m), CONFIG.replaced(hit_probability=0.999)
    )
    moved = predict(belief, GRID, (40.0, 30.0), CONFIG)  # one cell east, one north
    before, after = _mean_en(belief), _mean_en(moved)
    assert after[0] - before[0] == pytest.approx(40.0, abs=1.5)
    assert after[1] - before[1] == pytest.approx(30.0, abs=1.5)
    assert decide(moved, GRID, CONFIG).landmark_id == "r2c2"
    assert moved.probabilities.max() < belief.probabilities.max()  # motion noise spreads it
    assert moved.probabilities.sum() == pytest.approx(1.0)


def test_filter_rejects_bad_input() -> None:
    fused = LandmarkFilter(GRID)
    with pytest.raises(VisionError, match="dt_s"):
        fused.step(-1.0, (0.0, 0.0))
    with pytest.raises(VisionError, match="velocity"):
        fused.step(0.1, (math.nan, 0.0))


def _synthetic_trials(seed: int, trials: int, frames: int, p_refuse: float, p_wrong: float):
    """Transits with per-frame recognitions that are refused or wrong at the given rates."""
    rng = np.random.default_rng(seed)
    dt_s, speed = 0.5, 8.0
    for _ in range(trials):
        row, col = int(rng.integers(1, GRID.rows - 1)), int(rng.integers(1, GRID.cols - 1))
        lm = GRID.landmark(row * GRID.cols + col)
        end = np.array(lm.center_enu_m) + rng.uniform(-0.5, 0.5, 2) * [
            GRID.spacing_east_m,
            GRID.spacing_north_m,
        ]
        direction = np.array([1.0, 0.0]) if rng.uniform() < 0.5 else np.array([0.0, -1.0])
        velocity = direction * speed
        measured = velocity + rng.normal(0.0, 0.1 * speed, 2)
        evidence = []
        for k in range(frames):
            position = end - (frames - 1 - k) * velocity * dt_s
            draw = rng.uniform()
            if draw < p_refuse:
                evidence.append(Evidence.none())
            elif draw < p_refuse + p_wrong:
                # A confident wrong answer: another landmark's centre, not the vehicle's.
                other = GRID.landmark(int(rng.integers(GRID.size)))
                evidence.append(Evidence(other.center_enu_m, other.id))
            else:
                evidence.append(Evidence(tuple(position + rng.normal(0.0, 0.5, 2))))
        yield lm.id, end, dt_s, tuple(measured), evidence


def test_fused_decisions_beat_single_frames_with_injected_errors() -> None:
    frames = 5
    single_right = single_wrong = fused_right = fused_wrong = 0
    trials = list(_synthetic_trials(seed=3, trials=150, frames=frames, p_refuse=0.3, p_wrong=0.08))
    for truth, _end, dt_s, velocity, evidence in trials:
        fused = LandmarkFilter(GRID)
        for item in evidence:
            decision = fused.step(dt_s, velocity, evidence=item)
        last = evidence[-1]
        if last.position_en_m is not None:
            answer = GRID.nearest(*last.position_en_m).id
            single_right += answer == truth
            single_wrong += answer != truth
        if decision.accepted:
            fused_right += decision.landmark_id == truth
            fused_wrong += decision.landmark_id != truth
    n = len(trials)
    # Single frames: right about 62 % of the time (30 % refused, 8 % wrong). Fused: right in about
    # 90 %, wrong in 2 %; the rest are refused (a wrong answer among the last frames splits the
    # belief between two places).
    assert fused_right / n > single_right / n + 0.2
    assert single_wrong >= 8 and fused_wrong <= single_wrong / 4
    assert fused_right / n > 0.85


def test_one_outlier_is_outvoted_and_consistent_evidence_overturns_a_wrong_belief() -> None:
    # A hovering vehicle seen 40 times over r2c2; then evidence says r4c4, frame after frame.
    here, there = GRID.landmark("r2c2").center_enu_m, GRID.landmark("r4c4").center_enu_m
    fused = LandmarkFilter(GRID)
    for _ in range(40):
        decision = fused.step(0.2, (0.0, 0.0), evidence=Evidence(here))
    assert decision.accepted and decision.evidence_agrees and decision.landmark_id == "r2c2"
    # One wrong frame does not move the belief: it is outvoted.
    decision = fused.step(0.2, (0.0, 0.0), evidence=Evidence(there))
    assert decision.landmark_id == "r2c2" and decision.evidence_agrees is False
    # Without evidence nothing is said about agreement.
    assert fused.step(0.2, (0.0, 0.0)).evidence_agrees is None
    # Evidence that keeps saying r4c4 wins within three frames (the jump probability's floor);
    # without the floor 40 agreeing frames make the belief elsewhere vanish for good.
    overturned = [fused.step(0.2, (0.0, 0.0), evidence=Evidence(there)) for _ in range(3)]
    assert overturned[-1].landmark_id == "r4c4" and overturned[-1].evidence_agrees
    assert overturned[-1].accepted
    stuck = LandmarkFilter(GRID, CONFIG.replaced(jump_probability=0.0))
    for _ in range(40):
        stuck.step(0.2, (0.0, 0.0), evidence=Evidence(here))
    for _ in range(3):
        assert stuck.step(0.2, (0.0, 0.0), evidence=Evidence(there)).landmark_id == "r2c2"


def test_the_first_recognition_is_accepted_at_once() -> None:
    # Nothing known yet: one frame decides (fusion must not make the navigator slower to start).
    for landmark in ("r0c0", "r3c2", "r5c5"):
        lm = GRID.landmark(landmark)
        decision = LandmarkFilter(GRID).step(
            0.0, (0.0, 0.0), evidence=Evidence((lm.center_east_m + 3.0, lm.center_north_m - 2.0))
        )
        assert decision.accepted and decision.evidence_agrees and decision.landmark_id == landmark


def test_weak_placements_add_up_over_frames_and_chance_changes_nothing() -> None:
    # A frame refused alone weighs by its likelihood ratio: one placement with ratio 20 is not a
    # decision, five that agree along the motion are; a ratio of 1 (chance) leaves the belief as it is.
    lm = GRID.landmark("r2c2")
    velocity = (8.0, 0.0)
    dt_s = 0.5
    fused = LandmarkFilter(GRID)
    start = np.array([lm.center_east_m - 12.0, lm.center_north_m + 3.0])
    decisions = []
    for k in range(5):
        position = start + k * dt_s * np.array(velocity)
        decisions.append(fused.step(dt_s, velocity, evidence=Evidence(tuple(position), "r2c2", 20.0)))
    assert not decisions[0].accepted
    assert decisions[-1].accepted and decisions[-1].landmark_id == "r2c2"
    assert decisions[-1].position_en_m == pytest.approx(tuple(start + 4 * dt_s * np.array(velocity)), abs=0.5)
    belief = fused.belief
    assert update(belief, GRID, Evidence((0.0, 0.0), "r2c2", 1.0), CONFIG) is belief
    # Weak placements scattered at random (no two agree along the motion) never make a decision.
    rng = np.random.default_rng(4)
    scattered = LandmarkFilter(GRID)
    for _ in range(30):
        where = (float(rng.uniform(-100, 100)), float(rng.uniform(-75, 75)))
        decision = scattered.step(dt_s, velocity, evidence=Evidence(where, "", 20.0))
        assert not decision.accepted


def test_an_accepted_recognition_weighs_by_its_posterior_up_to_the_cap() -> None:
    # On the default world's 10 x 10 grid one accepted frame from nothing known reaches exactly the
    # accept level when it counts for a fixed 0.9 (the thresholds rule, which has no posterior): the
    # least blur of the motion or a frame placed a little off takes it under (a transit on builder
    # v4 was refused at 0.887). The calibrated decision's posterior (>= 0.95 for an accept) says how
    # right the frame is, and leaves a margin.
    grid = LandmarkGrid(rows=10, cols=10)
    lm = grid.landmark("r4c6")
    where = (lm.center_east_m + 2.0, lm.center_north_m - 1.0)
    moved_m = (4.0, 0.0)  # 0.1 spacing: one frame of a transit
    fixed = update(uniform_belief(grid, CONFIG), grid, Evidence(where, lm.id), CONFIG)
    assert decide(fixed, grid, CONFIG).probability == pytest.approx(0.9, abs=0.002)
    for posterior in (0.96, 0.999999):
        belief = update(
            uniform_belief(grid, CONFIG), grid, Evidence(where, lm.id, hit_probability=posterior), CONFIG
        )
        decision = decide(predict(belief, grid, moved_m, CONFIG), grid, CONFIG)
        assert decision.accepted and decision.landmark_id == "r4c6"
        assert 0.94 < decision.probability < min(posterior, CONFIG.max_hit_probability)  # capped
    # A sure belief elsewhere still outvotes one wrong frame at the cap, and yields to two that agree.
    here = grid.landmark("r1c1").center_enu_m
    fused = LandmarkFilter(grid)
    for _ in range(20):
        fused.step(0.2, (0.0, 0.0), evidence=Evidence(here, hit_probability=0.99))
    wrong = Evidence(where, lm.id, hit_probability=0.99)
    assert fused.step(0.2, (0.0, 0.0), evidence=wrong).landmark_id == "r1c1"
    assert fused.step(0.2, (0.0, 0.0), evidence=wrong).landmark_id == "r4c6"
