"""Landmark recognition on a small synthetic world: decisions, offsets, headings, bad frames, cache."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from vision_synthetic import TILE_GSD_M, SmallWorld, draw_scene

from uasnav.errors import VisionError
from uasnav.image_effects import apply_image_effects
from uasnav.perturbation import CONDITIONS
from uasnav.vision.recognizer import PRESETS, FrameCheckConfig, LandmarkRecognizer, RecognizerConfig
from uasnav.vision.reference_cache import cache_key

CANDIDATES_R1C1 = ["r1c1", "r0c1", "r2c1", "r1c0", "r1c2"]


def _recognizer(
    world: SmallWorld, config: RecognizerConfig = PRESETS["sift"], **kwargs
) -> LandmarkRecognizer:
    config = config.replaced(cell_half_extent_m=(20.0, 15.0))
    ids = [lm.id for lm in world.grid.landmarks]
    return LandmarkRecognizer.from_tiles(
        world.tile, ids, gsd_m=TILE_GSD_M, config=config, centers_enu_m=world.centers, **kwargs
    )


@pytest.fixture(scope="module")
def recognizer(small_world: SmallWorld) -> LandmarkRecognizer:
    return _recognizer(small_world)


def _at(world: SmallWorld, landmark_id: str, d_east_m: float, d_north_m: float, **kwargs) -> np.ndarray:
    lm = world.grid.landmark(landmark_id)
    return world.observe(lm.center_east_m + d_east_m, lm.center_north_m + d_north_m, **kwargs)


def test_offset_sign_convention(small_world: SmallWorld, recognizer: LandmarkRecognizer) -> None:
    """A view 5 m east and 3 m south of r1c1 says exactly that."""
    result = recognizer.recognise(_at(small_world, "r1c1", 5.0, -3.0), CANDIDATES_R1C1)
    assert result is not None and result.landmark_id == "r1c1"
    assert result.best.offset_east_m == pytest.approx(5.0, abs=0.3)
    assert result.best.offset_north_m == pytest.approx(-3.0, abs=0.3)
    assert result.best.offset_ned_m == (result.best.offset_north_m, result.best.offset_east_m)
    assert result.best.scale == pytest.approx(1.0, abs=0.01)
    assert abs(result.best.heading_ned_rad) < 0.01


def test_altitude_is_the_scale(small_world: SmallWorld, recognizer: LandmarkRecognizer) -> None:
    result = recognizer.recognise(_at(small_world, "r1c1", -6.0, 4.0, scale=1.2), CANDIDATES_R1C1)
    assert result is not None and result.landmark_id == "r1c1"
    assert result.best.scale == pytest.approx(1.2, abs=0.015)
    assert result.best.offset_east_m == pytest.approx(-6.0, abs=0.3)
    assert result.best.offset_north_m == pytest.approx(4.0, abs=0.3)


def test_between_landmarks_reports_the_nearest(
    small_world: SmallWorld, recognizer: LandmarkRecognizer
) -> None:
    """14 m east of r1c1 is 26 m west of r1c2: both verify and agree; r1c1 is the answer."""
    evaluation = recognizer.evaluate(_at(small_world, "r1c1", 14.0, 2.0), CANDIDATES_R1C1)
    assert evaluation.recognition is not None and evaluation.recognition.landmark_id == "r1c1"
    east = evaluation.recognition.result_for("r1c2")
    assert east is not None and east.offset_east_m == pytest.approx(-26.0, abs=0.5)


_EFFECTS = {}
for _name, _condition in CONDITIONS.items():
    _EFFECTS.setdefault(_condition.image.model_dump_json(), _name)


@pytest.mark.parametrize("condition_name", sorted(_EFFECTS.values()))
def test_right_landmark_under_each_image_condition(
    small_world: SmallWorld, recognizer: LandmarkRecognizer, condition_name: str
) -> None:
    """Every distinct image-space condition of the presets, on the moved-cars flight mosaic."""
    effects = CONDITIONS[condition_name].image
    rng = np.random.default_rng(11)
    for target, offset in (("r1c1", (7.0, -5.0)), ("r0c1", (-9.0, 6.0)), ("r1c2", (3.0, 9.0))):
        frame = apply_image_effects(_at(small_world, target, *offset), effects, rng, order="bgr")
        neighbours = [target, *(lm.id for lm in small_world.grid.neighbours(target).values())]
        candidates = sorted(set(neighbours) | {"r1c1"})
        result = recognizer.recognise(frame, candidates)
        assert result is not None, f"{condition_name}: {target} not recognised"
        assert result.landmark_id == target
        assert result.best.offset_east_m == pytest.approx(offset[0], abs=0.6)
        assert result.best.offset_north_m == pytest.approx(offset[1], abs=0.6)


def test_unrelated_image_is_rejected(small_world: SmallWorld, recognizer: LandmarkRecognizer) -> None:
    other = draw_scene(99, (640, 480), car_seed=5, lawn_tint=(90, 120, 70))
    assert recognizer.recognise(np.ascontiguousarray(other[..., ::-1]), CANDIDATES_R1C1) is None


def test_place_not_among_candidates_is_rejected(
    small_world: SmallWorld, recognizer: LandmarkRecognizer
) -> None:
    """Over r1c0, asked about r1c2 and its neighbours: r1c1's tile overlaps but is 40 m away."""
    frame = _at(small_world, "r1c0", 2.0, -1.0)
    evaluation = recognizer.evaluate(frame, ["r1c2", "r0c2", "r2c2", "r1c1"])
    assert evaluation.recognition is None
    assert "not over a candidate" in evaluation.reason


def test_bad_frames(small_world: SmallWorld, recognizer: LandmarkRecognizer) -> None:
    good = _at(small_world, "r1c1", 0.0, 0.0)
    assert recognizer.recognise(np.zeros_like(good), CANDIDATES_R1C1) is None
    assert recognizer.recognise(np.full_like(good, 255), CANDIDATES_R1C1) is None
    fog = apply_image_effects(
        good, CONDITIONS["reference"].image.replaced(haze=1.0), np.random.default_rng(0)
    )
    assert recognizer.recognise(fog, CANDIDATES_R1C1) is None
    blurred = cv2.GaussianBlur(good, (0, 0), 12.0)
    evaluation = recognizer.evaluate(blurred, CANDIDATES_R1C1)
    assert evaluation.recognition is None and "blurred" in evaluation.reason
    with pytest.raises(VisionError, match="uint8"):
        recognizer.recognise(good.astype(np.float32), CANDIDATES_R1C1)
    with pytest.raises(VisionError, match="shape"):
        recognizer.recognise(good[..., :2], CANDIDATES_R1C1)
    with pytest.raises(VisionError, match="numpy"):
        recognizer.recognise([[1, 2]], CANDIDATES_R1C1)
    with pytest.raises(VisionError, match="unknown landmark"):
        recognizer.recognise(good, ["r9c9"])
    sized = LandmarkRecognizer(
        recognizer.references, recognizer.config.replaced(frame=FrameCheckConfig(frame_size_px=(640, 480)))
    )
    with pytest.raises(VisionError, match="expects 640x480"):
        sized.recognise(cv2.resize(good, (320, 240)), CANDIDATES_R1C1)


def test_heading_free_recovers_heading(small_world: SmallWorld, recognizer: LandmarkRecognizer) -> None:
    for heading in (2.0, -2.6, math.pi / 2):
        frame = _at(small_world, "r1c1", 4.0, 6.0, heading_ned_rad=heading)
        result = recognizer.recognise(frame, CANDIDATES_R1C1)
        assert result is not None and result.landmark_id == "r1c1"
        assert abs(math.remainder(result.best.heading_ned_rad - heading, 2 * math.pi)) < 0.01
        assert result.best.offset_east_m == pytest.approx(4.0, abs=0.3)
        assert result.best.offset_north_m == pytest.approx(6.0, abs=0.3)


def test_given_heading_derotates_and_rejects_contradictions(
    small_world: SmallWorld, recognizer: LandmarkRecognizer
) -> None:
    frame = _at(small_world, "r1c1", -3.0, 2.0, heading_ned_rad=1.2)
    told = recognizer.recognise(frame, CANDIDATES_R1C1, heading_ned_rad=1.2)
    assert told is not None and abs(told.best.heading_ned_rad - 1.2) < 0.01
    assert told.best.offset_east_m == pytest.approx(-3.0, abs=0.3)
    # A compass that is 90 degrees off: the fit contradicts it, so no recognition.
    assert recognizer.recognise(frame, CANDIDATES_R1C1, heading_ned_rad=1.2 + math.pi / 2) is None


def test_cached_features_equal_fresh(
    small_world: SmallWorld, tmp_path, recognizer: LandmarkRecognizer
) -> None:
    cached = _recognizer(small_world, cache_dir=tmp_path, source_key="small-world-7")
    directory = tmp_path / cache_key("small-world-7", cached.config.features, TILE_GSD_M)
    assert len(list(directory.glob("*.npz"))) == 9
    reloaded = _recognizer(small_world, cache_dir=tmp_path, source_key="small-world-7")
    for lid, ref in recognizer.references.items():
        other = reloaded.references[lid].features
        assert np.array_equal(ref.features.keypoints_xy, other.keypoints_xy)
        assert np.array_equal(ref.features.descriptors, other.descriptors)
    frame = _at(small_world, "r1c1", 3.0, -2.0)
    a = recognizer.recognise(frame, CANDIDATES_R1C1)
    b = reloaded.recognise(frame, CANDIDATES_R1C1)
    assert a is not None and b is not None
    assert a.landmark_id == b.landmark_id and a.best.num_inliers == b.best.num_inliers
    assert np.array_equal(a.best.tile_from_live, b.best.tile_from_live)
    # Other parameters -> another key, never the stale entries.
    assert cache_key("small-world-7", cached.config.features.replaced(max_keypoints=500)) != directory.name


def test_cache_recomputes_a_changed_tile(small_world: SmallWorld, tmp_path) -> None:
    _recognizer(small_world, cache_dir=tmp_path, source_key="k")

    def shifted(landmark_id: str) -> np.ndarray:
        return np.roll(small_world.tile(landmark_id), 40, axis=1)

    ids = [lm.id for lm in small_world.grid.landmarks]
    fresh = LandmarkRecognizer.from_tiles(shifted, ids, gsd_m=TILE_GSD_M, config=PRESETS["sift"])
    changed = LandmarkRecognizer.from_tiles(
        shifted, ids, gsd_m=TILE_GSD_M, config=PRESETS["sift"], cache_dir=tmp_path, source_key="k"
    )
    assert np.array_equal(
        fresh.references["r0c0"].features.keypoints_xy, changed.references["r0c0"].features.keypoints_xy
    )


def test_orb_backend_recognises(small_world: SmallWorld) -> None:
    orb = _recognizer(small_world, PRESETS["orb"])
    result = orb.recognise(_at(small_world, "r1c1", -4.0, 3.0, heading_ned_rad=0.8), CANDIDATES_R1C1)
    assert result is not None and result.landmark_id == "r1c1"
    assert result.best.offset_east_m == pytest.approx(-4.0, abs=0.4)
    assert abs(result.best.heading_ned_rad - 0.8) < 0.02


def test_cascade_falls_through_to_the_next_stage(
    small_world: SmallWorld, recognizer: LandmarkRecognizer
) -> None:
    from uasnav.vision.recognizer import CascadeRecognizer

    strict = LandmarkRecognizer(recognizer.references, recognizer.config.replaced(min_inliers=100000))
    frame = _at(small_world, "r1c1", 5.0, -3.0)
    cascade = CascadeRecognizer([strict, recognizer])
    evaluation = cascade.evaluate(frame, CANDIDATES_R1C1)
    assert evaluation.recognition is not None and evaluation.recognition.landmark_id == "r1c1"
    alone = recognizer.evaluate(frame, CANDIDATES_R1C1)
    assert evaluation.timing.extract_s > alone.timing.extract_s * 0.5  # paid for both stages
    assert CascadeRecognizer([strict]).recognise(frame, CANDIDATES_R1C1) is None


def test_hazy_low_contrast_frame_is_recognised_not_refused_as_blank(
    small_world: SmallWorld, recognizer: LandmarkRecognizer
) -> None:
    """Thick haze (grey std ~5, like the default world's hazy evenings) is a frame, not a blank."""
    frame = _at(small_world, "r1c1", 3.0, -2.0)
    effects = CONDITIONS["reference"].image.replaced(haze=0.7)
    hazy = apply_image_effects(frame, effects, np.random.default_rng(0))
    std = float(cv2.cvtColor(hazy, cv2.COLOR_BGR2GRAY).std())
    assert 3.0 < std < 10.0, std
    result = recognizer.recognise(hazy, CANDIDATES_R1C1)
    assert result is not None and result.landmark_id == "r1c1"
    assert result.best.offset_east_m == pytest.approx(3.0, abs=0.5)
    assert result.best.offset_north_m == pytest.approx(-2.0, abs=0.5)


def test_a_known_ground_sample_distance_refuses_fits_of_the_wrong_scale(
    small_world: SmallWorld, recognizer: LandmarkRecognizer
) -> None:
    frame = _at(small_world, "r1c1", 3.0, 2.0, scale=1.2)  # 20 % higher than the tiles' altitude
    true_gsd_m = TILE_GSD_M * 1.2
    right = recognizer.recognise(frame, CANDIDATES_R1C1, heading_ned_rad=0.0, gsd_m=true_gsd_m)
    assert right is not None and right.landmark_id == "r1c1"
    # An altimeter that disagrees by 40 % makes the (true) fit implausible: nothing is accepted.
    assert recognizer.recognise(frame, CANDIDATES_R1C1, gsd_m=true_gsd_m / 1.4) is None
    evaluation = recognizer.evaluate(frame, CANDIDATES_R1C1, gsd_m=true_gsd_m / 1.4)
    assert evaluation.reason == "no candidate verified"


def test_fewer_inliers_suffice_when_heading_and_scale_are_both_known(
    small_world: SmallWorld, recognizer: LandmarkRecognizer
) -> None:
    frame = _at(small_world, "r1c1", 2.0, -1.0)
    evaluation = recognizer.evaluate(frame, CANDIDATES_R1C1, heading_ned_rad=0.0, gsd_m=TILE_GSD_M)
    results = evaluation.results
    # The fixed-threshold rule (decision "thresholds"; the calibrated rule has no inlier count).
    strict = recognizer.config.replaced(
        decision="thresholds", min_inliers=10_000, min_inliers_with_priors=None
    )
    relaxed = strict.replaced(min_inliers_with_priors=4)
    strict_recognizer = LandmarkRecognizer(recognizer.references, strict, backend=recognizer.backend)
    relaxed_recognizer = LandmarkRecognizer(recognizer.references, relaxed, backend=recognizer.backend)
    assert strict_recognizer.decide(results, heading_ned_rad=0.0, gsd_m=TILE_GSD_M)[0] is None
    decided, _ = relaxed_recognizer.decide(results, heading_ned_rad=0.0, gsd_m=TILE_GSD_M)
    assert decided is not None and decided.landmark_id == "r1c1"
    # Without both priors the relaxed threshold does not apply.
    assert relaxed_recognizer.decide(results, heading_ned_rad=0.0)[0] is None


def _dense_result(
    landmark_id: str, offset_east_m: float, offset_north_m: float, score: float, chance: float = math.nan
):  # type: ignore[no-untyped-def]
    from uasnav.vision.records import MatchResult

    return MatchResult(
        landmark_id=landmark_id,
        num_matches=0,
        num_inliers=0,
        inlier_ratio=0.0,
        tile_from_live=np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
        live_center_in_tile_px=(0.0, 0.0),
        offset_east_m=offset_east_m,
        offset_north_m=offset_north_m,
        heading_ned_rad=0.0,
        scale=1.0,
        confidence=0.5,
        score=score,
        chance=chance,
    )


def test_answer_from_support_names_the_cell_the_strong_fixes_place_the_vehicle_in(
    small_world: SmallWorld,
) -> None:
    """Over r1c1 (0.5 m E, 0.2 m N), only the neighbours' tiles clear the peak ratio (the 3D snow
    case: the landmark's own roofs lean out of its tile); r1c1's own fix agrees but is weak."""
    results = [
        _dense_result("r1c2", 0.5 - 40.0, 0.2, 1.7),  # strong, 39.5 m from its own centre
        _dense_result("r1c0", 0.5 + 40.0, 0.2, 1.6),
        _dense_result("r1c1", 0.6, 0.1, 1.3),  # agrees within the consistency tolerance
        _dense_result("r0c1", 0.5, 0.2 - 30.0, 1.1),
    ]
    config = PRESETS["dense"].replaced(dense_fallback=False, decision="thresholds")
    assert config.answer_from_support, "on in the default preset"
    plain = _recognizer(small_world, config.replaced(answer_from_support=False))
    recognition, reason = plain.decide(results)
    assert recognition is None and "not over a candidate" in reason
    answering = _recognizer(small_world, config.replaced(answer_from_support=True))
    recognition, reason = answering.decide(results)
    assert recognition is not None, reason
    assert recognition.landmark_id == "r1c1"
    assert (recognition.best.offset_east_m, recognition.best.offset_north_m) == (0.6, 0.1)
    # The cell's own fix disagreeing (8 m off) is a rival, not support: nothing is answered.
    disagreeing = [*results[:2], _dense_result("r1c1", 8.6, 0.1, 1.3), results[3]]
    recognition, reason = answering.decide(disagreeing)
    assert recognition is None and "not over a candidate" in reason
    # ... nor when the vehicle's cell is not among the candidates (the strong fixes still agree).
    recognition, reason = answering.decide([results[0], results[1], results[3]])
    assert recognition is None and "not over a candidate" in reason


def test_the_calibrated_rule_answers_the_supporter_whose_cell_holds_the_vehicle(
    small_world: SmallWorld,
) -> None:
    """The same frame under the calibrated decision: the neighbours' strong, agreeing fixes and
    r1c1's weaker one are one placement, answered by r1c1 (whose cell holds it); a disagreeing own
    fix, or no candidate whose cell holds the vehicle, is refused."""
    chance = 1.04  # what the mirrored tiles give: every fix here stands far above it
    results = [
        _dense_result("r1c2", 0.5 - 40.0, 0.2, 1.7, chance),
        _dense_result("r1c0", 0.5 + 40.0, 0.2, 1.6, chance),
        _dense_result("r1c1", 0.6, 0.1, 1.3, chance),
        _dense_result("r0c1", 0.5, 0.2 - 30.0, 1.05, chance),
    ]
    calibrated = _recognizer(small_world, PRESETS["dense"].replaced(dense_fallback=False))
    assert calibrated.config.decision == "calibrated"
    recognition, reason = calibrated.decide(results)
    assert recognition is not None, reason
    assert (
        recognition.landmark_id == "r1c1"
        and recognition.posterior >= calibrated.config.calibration.accept_posterior
    )
    assert (recognition.best.offset_east_m, recognition.best.offset_north_m) == (0.6, 0.1)
    disagreeing = [*results[:2], _dense_result("r1c1", 8.6, 0.1, 1.3, chance), results[3]]
    assert calibrated.decide(disagreeing)[0] is None
    recognition, reason = calibrated.decide([results[0], results[1], results[3]])
    assert recognition is None and "not over a candidate" in reason
    # Evidence at the chance level decides nothing, however it ranks.
    at_chance = [
        _dense_result(r.landmark_id, r.offset_east_m, r.offset_north_m, 1.05, chance) for r in results
    ]
    assert calibrated.decide(at_chance)[0] is None
