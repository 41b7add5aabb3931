"""The wrong-recognition fault: a seeded fraction of recognitions answered with a neighbouring landmark."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uasnav.missions.instruments import WrongRecognitions
from uasnav.missions.spec import resolve_mission
from uasnav.world.grid import Landmark, LandmarkGrid

GRID = LandmarkGrid(rows=4, cols=4, spacing_east_m=40.0, spacing_north_m=30.0)


@dataclass(frozen=True)
class _Match:
    landmark_id: str
    offset_east_m: float
    offset_north_m: float
    confidence: float = 0.8


@dataclass(frozen=True)
class _Sighting:
    best: _Match
    confidence: float = 0.8

    @property
    def landmark_id(self) -> str:
        return self.best.landmark_id

    @property
    def results(self) -> tuple[_Match, ...]:
        return (self.best,)


class _Truthful:
    def recognise(self, image_bgr: np.ndarray, candidates: Sequence[Landmark]) -> _Sighting | None:
        return _Sighting(_Match("r1c2", 3.0, -2.0))

    def relocalise(self, image_bgr: np.ndarray) -> _Sighting | None:
        return None


IMAGE = np.zeros((4, 4, 3), np.uint8)


def _answers(rate: float, seed: int, n: int = 400) -> list[str]:
    faulty = WrongRecognitions(_Truthful(), GRID, rate=rate, seed=seed)
    answers = []
    for _ in range(n):
        sighting = faulty.recognise(IMAGE, [])
        assert sighting is not None
        assert (sighting.best.offset_east_m, sighting.best.offset_north_m) == (3.0, -2.0)
        answers.append(sighting.landmark_id)
    assert faulty.injected == sum(a != "r1c2" for a in answers)
    assert faulty.relocalise(IMAGE) is None  # nothing recognised stays nothing
    return answers


def test_a_fraction_of_answers_names_a_neighbour_with_the_same_offsets() -> None:
    answers = _answers(0.2, seed=0)
    wrong = [a for a in answers if a != "r1c2"]
    assert 0.14 < len(wrong) / len(answers) < 0.26
    assert set(wrong) == {"r0c2", "r2c2", "r1c1", "r1c3"}  # the 4-neighbours: one spacing off
    assert _answers(0.2, seed=0) == answers  # deterministic for a seed
    assert _answers(0.2, seed=1) != answers
    assert set(_answers(0.0, seed=0)) == {"r1c2"}


def test_the_fault_is_a_mission_key() -> None:
    spec = resolve_mission("residential-block", ["faults.wrong_recognition_rate=0.1"])
    assert spec.faults.wrong_recognition_rate == 0.1
    assert resolve_mission("residential-block").faults.wrong_recognition_rate == 0.0
