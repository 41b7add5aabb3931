"""A frame of the wrong place is never accepted: the calibrated decision (issue 21) across
conditions, epochs and both scenes, on a bounded, seeded sample.

Each trial puts the vehicle well inside a landmark's cell (at least a fifth of a spacing from
every edge, so no metre of misregistration can move it across one) and asks the recogniser about
that landmark's eight neighbours without it: their tiles overlap the frame (a tile is 2.4
spacings wide), so the frame *does* match them, and the rule must notice that the vehicle is in
none of their cells. Any accepted answer is a wrong place. The default suite draws a small
sample; ``-m slow`` draws 600 trials, enough for zero failures to show a rate below 0.5 % at 95 %
confidence (the rule of three: 3 / 600).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from uasnav.config import validate_mapping
from uasnav.image_effects import apply_image_effects
from uasnav.vision.recognizer import LandmarkRecognizer, preset
from uasnav.world import build_world, load_world
from uasnav.world.grid import ALL_DIRECTIONS
from uasnav.world.spec import WorldSpec

#: Conditions of the flight against the summer reference map: seasons, sun, haze and the years.
CONDITIONS = (
    "reference",
    "autumn-noon-clear+2y",
    "winter-snow-noon-clear+4y",
    "summer-evening-haze+6y",
    "winter-bare-morning-clear+2y",
    "spring-noon-clear+10y",
)
INSIDE_FRACTION = 0.2  # the vehicle is at least this far (x the spacing) inside its cell


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """A 5 x 5 procedural block, 20 m x 15 m apart, 320 x 240 px tiles over 48 m x 36 m (0.15 m/px)."""
    spec = validate_mapping(
        WorldSpec,
        {
            "name": "decision-rule",
            "seed": 5,
            "area_width_m": 100.0,
            "area_height_m": 75.0,
            "margin_m": 30.0,
            "gsd_m": 0.1,
            "grid": {"rows": 5, "cols": 5, "spacing_east_m": 20.0, "spacing_north_m": 15.0},
            "tiles": {
                "raw_size_px": [640, 360],
                "raw_footprint_m": [64.0, 36.0],
                "match_size_px": [320, 240],
                "match_footprint_m": [48.0, 36.0],
            },
            "conditions": ["reference"],
        },
        source="decision-rule test world",
    )
    return load_world(build_world(spec, tmp_path_factory.mktemp("decision-rule") / "world", workers=1))


@pytest.fixture(scope="module")
def recognizers(world: Any) -> dict[str, LandmarkRecognizer]:
    # The default preset (dense with its SIFT fallback) and SIFT alone, both calibrated.
    return {
        name: LandmarkRecognizer.from_world(world, preset(name).replaced(decision="calibrated"))
        for name in ("dense", "sift")
    }


@dataclass(frozen=True)
class Trial:
    condition: str
    landmark_id: str
    east_m: float
    north_m: float
    heading_ned_rad: float
    scale: float
    candidates: tuple[str, ...]


def draw_trials(world: Any, count: int, seed: int) -> list[Trial]:
    """``count`` seeded trials, conditions in turn, interior landmarks (eight neighbours each)."""
    grid = world.grid
    rng = np.random.default_rng(seed)
    interior = [lm for lm in grid.landmarks if 0 < lm.row < grid.rows - 1 and 0 < lm.col < grid.cols - 1]
    reach = 0.5 - INSIDE_FRACTION
    trials = []
    for index in range(count):
        lm = interior[int(rng.integers(len(interior)))]
        neighbours = tuple(n.id for n in grid.neighbours(lm, ALL_DIRECTIONS).values())
        trials.append(
            Trial(
                condition=CONDITIONS[index % len(CONDITIONS)],
                landmark_id=lm.id,
                east_m=lm.center_east_m + float(rng.uniform(-reach, reach)) * grid.spacing_east_m,
                north_m=lm.center_north_m + float(rng.uniform(-reach, reach)) * grid.spacing_north_m,
                heading_ned_rad=float(rng.uniform(-1.0, 1.0)) * math.radians(5.0),
                scale=float(rng.uniform(0.9, 1.1)),
                candidates=neighbours,
            )
        )
    return trials


def flat_frames(world: Any, trials: list[Trial], seed: int) -> list[np.ndarray]:
    """The exact nadir view of each trial's condition mosaic, with the condition's image effects."""
    footprint = world.tile_spec.match_footprint_m
    size = world.tile_spec.match_size_px
    rng = np.random.default_rng(seed)
    frames = []
    for trial in trials:
        mosaic = world.mosaic(trial.condition)
        rgb = mosaic.view(
            trial.east_m,
            trial.north_m,
            heading_ned_rad=trial.heading_ned_rad,
            footprint_m=(footprint[0] * trial.scale, footprint[1] * trial.scale),
            size_px=size,
        )
        bgr = np.ascontiguousarray(rgb[..., ::-1])
        frames.append(apply_image_effects(bgr, world.condition(trial.condition).image, rng, order="bgr"))
    return frames


def wrong_places(
    recognizer: LandmarkRecognizer, trials: list[Trial], frames: list[np.ndarray], gsd_m: list[float]
) -> list[str]:
    """The trials whose frame was accepted as one of the wrong candidates (every answer is wrong)."""
    accepted = []
    for trial, frame, gsd in zip(trials, frames, gsd_m, strict=True):
        recognition = recognizer.recognise(
            frame, trial.candidates, heading_ned_rad=trial.heading_ned_rad, gsd_m=gsd
        )
        if recognition is not None:
            accepted.append(f"{trial} -> {recognition.landmark_id} (posterior {recognition.posterior:.3f})")
    return accepted


def _flat_gsd(world: Any, trials: list[Trial]) -> list[float]:
    tile_gsd = world.tile_spec.match_footprint_m[0] / world.tile_spec.match_size_px[0]
    return [tile_gsd * t.scale for t in trials]


def _check_flat(world: Any, recognizers: dict[str, LandmarkRecognizer], count: int, seed: int) -> None:
    trials = draw_trials(world, count, seed)
    frames = flat_frames(world, trials, seed)
    for name, recognizer in recognizers.items():
        accepted = wrong_places(recognizer, trials, frames, _flat_gsd(world, trials))
        assert accepted == [], (
            f"{name}: {len(accepted)} of {count} wrong-place frames accepted: {accepted[:3]}"
        )


def _check_3d(world: Any, recognizers: dict[str, LandmarkRecognizer], count: int, seed: int) -> None:
    pytest.importorskip("pybullet")
    from uasnav.sim.camera import CameraConfig
    from uasnav.sim.world_scene import SceneRenderer

    # A camera with the tiles' pixel count, so that a frame at the tiles' footprint has their scale.
    camera = CameraConfig(
        width_px=world.tile_spec.match_size_px[0], height_px=world.tile_spec.match_size_px[1]
    )
    # The altitude at which the camera sees the tile's footprint, x the trial's altitude ratio.
    base_altitude_m = world.tile_spec.match_footprint_m[0] / (
        2.0 * math.tan(camera.intrinsics.hfov_rad / 2.0)
    )
    trials = draw_trials(world, count, seed)
    for condition in sorted({t.condition for t in trials}):
        chosen = [t for t in trials if t.condition == condition]
        with SceneRenderer(world, condition, scene="3d", renderer="auto", seed=seed, camera=camera) as views:
            frames = [
                views.view(
                    t.east_m,
                    t.north_m,
                    altitude_m=base_altitude_m * t.scale,
                    heading_ned_rad=t.heading_ned_rad,
                )
                for t in chosen
            ]
        gsd = [camera.intrinsics.gsd_m(base_altitude_m * t.scale) for t in chosen]
        for name, recognizer in recognizers.items():
            accepted = wrong_places(recognizer, chosen, frames, gsd)
            assert accepted == [], (
                f"{name}, 3D {condition}: {len(accepted)} of {len(chosen)} accepted: {accepted[:3]}"
            )


def test_wrong_place_frames_are_refused_flat(world: Any, recognizers: dict[str, LandmarkRecognizer]) -> None:
    _check_flat(world, recognizers, count=30, seed=1)


def test_wrong_place_frames_are_refused_3d(world: Any, recognizers: dict[str, LandmarkRecognizer]) -> None:
    _check_3d(world, recognizers, count=6, seed=2)


@pytest.mark.slow
@pytest.mark.timeout(7200)
def test_wrong_place_frames_are_refused_600_trials(
    world: Any, recognizers: dict[str, LandmarkRecognizer]
) -> None:
    # 480 flat and 120 3D trials, each asked of both recognisers: zero accepted shows a rate below
    # 0.5 % at 95 % confidence per recogniser.
    _check_flat(world, recognizers, count=480, seed=11)
    _check_3d(world, recognizers, count=120, seed=12)
