"""The calibrated decision's algebra (uasnav.vision.evidence) and the recogniser that uses it."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from vision_synthetic import TILE_GSD_M, SmallWorld

from uasnav.errors import VisionError
from uasnav.vision.evidence import (
    EvidenceCalibration,
    chance_level,
    excess,
    likelihood_ratio,
    placement_posterior,
    placement_weight,
    transformed,
)
from uasnav.vision.recognizer import LandmarkRecognizer, ReferenceTile, preset

CALIBRATION = EvidenceCalibration()


def test_counts_are_read_against_the_frames_chance_level_not_a_fixed_threshold() -> None:
    # The same 12 inliers: strong evidence on a bare frame (chance 2), none on a textured one (12).
    bare = chance_level([2, 3, 2, 1, 2], "inliers")
    textured = chance_level([12, 11, 13, 12, 12], "inliers")
    assert likelihood_ratio(12, bare, "inliers", CALIBRATION) > 100.0
    assert likelihood_ratio(12, textured, "inliers", CALIBRATION) < 1.0
    # Monotone in the evidence, and 1 exactly where the fitted ratio says right and wrong are even.
    values = [likelihood_ratio(k, bare, "inliers", CALIBRATION) for k in range(0, 40)]
    assert all(b >= a for a, b in itertools.pairwise(values))
    model = CALIBRATION.inliers
    spread = model.spread + model.spread_per_level * bare
    even_x = bare + model.offset + model.even_excess * spread  # transformed evidence at LR 1
    even_k = (even_x / 2.0) ** 2 - 0.375
    assert likelihood_ratio(even_k, bare, "inliers", CALIBRATION) == pytest.approx(1.0, rel=1e-9)
    assert excess(even_k, bare, "inliers", CALIBRATION) == pytest.approx(model.even_excess)


def test_peak_ratios_are_read_on_a_log_scale_above_the_mirrored_level() -> None:
    level = chance_level([1.05, 1.08, 1.03, 1.1, 1.06], "peak_ratio")
    assert level == pytest.approx(np.mean(np.log([1.05, 1.08, 1.03, 1.1, 1.06])))
    assert transformed(0.5, "peak_ratio") == 0.0  # a ratio is never below 1
    assert likelihood_ratio(1.06, level, "peak_ratio", CALIBRATION) < 1.0
    assert likelihood_ratio(2.5, level, "peak_ratio", CALIBRATION) > 1e3
    # No chance level measured: no evidence either way.
    assert likelihood_ratio(2.5, math.nan, "peak_ratio", CALIBRATION) == 1.0
    assert math.isnan(chance_level([math.nan], "peak_ratio"))


def test_the_posterior_counts_the_runner_up_and_chance() -> None:
    assert placement_posterior(99.0, [], 1.0) == pytest.approx(0.99)
    # A runner-up as strong as the anchor: neither can be more than even.
    assert placement_posterior(1e6, [1e6], 1.0) < 0.5
    # Weak rivals cost little, a strong one a lot.
    assert placement_posterior(1e3, [0.5, 0.5], 1.0) > placement_posterior(1e3, [50.0], 1.0)
    # Supporters multiply a placement's ratio only where they are evidence (> 1).
    assert placement_weight(10.0, [5.0, 0.2], 1.0) == pytest.approx(50.0)
    assert placement_weight(10.0, [5.0], 0.0) == pytest.approx(10.0)


@pytest.fixture(scope="module")
def calibrated(small_world: SmallWorld) -> LandmarkRecognizer:
    config = preset("sift").replaced(decision="calibrated", cell_half_extent_m=(20.0, 15.0))
    return LandmarkRecognizer.from_tiles(
        small_world.tile,
        [lm.id for lm in small_world.grid.landmarks],
        gsd_m=TILE_GSD_M,
        config=config,
        centers_enu_m=small_world.centers,
    )


def test_candidates_carry_their_chance_level(small_world: SmallWorld, calibrated: LandmarkRecognizer) -> None:
    lm = small_world.grid.landmark("r1c1")
    frame = small_world.observe(lm.center_east_m + 3.0, lm.center_north_m - 2.0)
    evaluation = calibrated.evaluate(frame, ["r1c1", "r0c1", "r1c0", "r1c2", "r2c1"], heading_ned_rad=0.0)
    # The chance level is measured on the first chance_candidates candidates' mirrored tiles.
    limit = calibrated.config.chance_candidates
    assert all(math.isfinite(r.chance) for r in evaluation.results[:limit])
    assert all(math.isnan(r.chance) for r in evaluation.results[limit:])
    recognition = evaluation.recognition
    assert recognition is not None and recognition.landmark_id == "r1c1"
    assert recognition.accepted and recognition.posterior >= CALIBRATION.accept_posterior
    chance = max(r.chance for r in evaluation.results)
    assert recognition.best.num_inliers > 5 * max(chance, 1.0)  # far above what a mirrored tile gives
    assert evaluation.evidence is recognition


def test_a_frame_of_no_candidate_is_refused(small_world: SmallWorld, calibrated: LandmarkRecognizer) -> None:
    rng = np.random.default_rng(3)
    noise = rng.integers(0, 255, size=(480, 640, 3), dtype=np.uint8)
    evaluation = calibrated.evaluate(noise, ["r1c1", "r0c1", "r1c0"], heading_ned_rad=0.0)
    assert evaluation.recognition is None
    # A mirrored landmark tile has the landmark's texture and no alignment with it.
    mirrored = np.ascontiguousarray(small_world.tile("r1c1")[:, ::-1, ::-1])
    assert calibrated.recognise(mirrored, ["r1c1", "r0c1", "r1c0"], heading_ned_rad=0.0) is None


def test_a_calibrated_recogniser_needs_the_mirrored_references(small_world: SmallWorld) -> None:
    plain = LandmarkRecognizer.from_tiles(small_world.tile, ["r0c0", "r0c1"], gsd_m=TILE_GSD_M)
    references = {lid: ReferenceTile(ref.features, ref.gsd_m) for lid, ref in plain.references.items()}
    with pytest.raises(VisionError, match="mirrored"):
        LandmarkRecognizer(references, preset("sift").replaced(decision="calibrated"))
