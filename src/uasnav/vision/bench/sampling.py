"""Seeded test poses: single observations around a landmark, and transits between landmarks.

Single frames (:func:`draw_samples`): a landmark ``L``, a vehicle position uniform within half
the grid spacing of it (``L`` is by construction the nearest landmark), altitude ±20 %
(footprint scale 0.8..1.2), heading ±5° (north-up) or ±180° (heading-free). The vehicle came
from a neighbour ``P`` of ``L``: the paper's candidates are ``P`` and its four neighbours.

Transits (:func:`draw_transits`): the last ``frames`` frames of a straight flight from ``P``
towards a point in ``L``'s cell, spaced ``step_fraction`` of the grid spacing apart, with the
velocity between frames (what the navigator commanded or measured) and a measurement of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uasnav.errors import ConfigError
from uasnav.world.grid import LandmarkGrid


@dataclass(frozen=True)
class Sample:
    """One observation: the true landmark, the vehicle pose and the candidate sets."""

    condition: str
    index: int
    landmark_id: str
    east_m: float
    north_m: float
    true_offset_east_m: float
    true_offset_north_m: float
    heading_ned_rad: float
    scale: float
    previous_id: str
    candidates: tuple[str, ...]
    false_candidates: tuple[str, ...]


def _heading(rng: np.random.Generator, heading_free: bool) -> float:
    return (
        float(rng.uniform(-math.pi, math.pi)) if heading_free else float(rng.uniform(-1, 1) * math.radians(5))
    )


def draw_samples(
    grid: LandmarkGrid,
    condition: str,
    count: int,
    rng: np.random.Generator,
    *,
    heading_free: bool,
    jitter: float = 1.0,
    scale_range: tuple[float, float] = (0.8, 1.2),
) -> list[Sample]:
    """``count`` seeded samples; landmarks with at least one neighbour only."""
    samples = []
    landmarks = grid.landmarks
    for index in range(count):
        lm = landmarks[int(rng.integers(len(landmarks)))]
        neighbours = list(grid.neighbours(lm).values())
        if not neighbours:
            raise ConfigError(f"grid {grid.rows}x{grid.cols} has landmarks without neighbours")
        d_east = float(rng.uniform(-0.5, 0.5) * grid.spacing_east_m * jitter)
        d_north = float(rng.uniform(-0.5, 0.5) * grid.spacing_north_m * jitter)
        heading = _heading(rng, heading_free)
        scale = float(rng.uniform(*scale_range))
        previous = neighbours[int(rng.integers(len(neighbours)))]
        candidates = (previous.id, *(n.id for n in grid.neighbours(previous).values()))
        samples.append(
            Sample(
                condition=condition,
                index=index,
                landmark_id=lm.id,
                east_m=lm.center_east_m + d_east,
                north_m=lm.center_north_m + d_north,
                true_offset_east_m=d_east,
                true_offset_north_m=d_north,
                heading_ned_rad=heading,
                scale=scale,
                previous_id=previous.id,
                candidates=candidates,
                false_candidates=tuple(n.id for n in neighbours),
            )
        )
    return samples


@dataclass(frozen=True)
class Transit:
    """The last frames of a flight from ``previous_id`` into ``landmark_id``'s cell.

    ``frames[k]`` is a :class:`Sample` whose ``landmark_id`` is the landmark nearest to that
    frame (early frames may still be over the previous cell); the last frame is over
    ``landmark_id``. ``velocity_en_m_s`` is the true ground velocity (east, north) between
    frames ``dt_s`` apart; ``measured_velocity_en_m_s`` the velocity the navigator knows
    (commanded or estimated), with its error.
    """

    condition: str
    index: int
    landmark_id: str
    previous_id: str
    frames: tuple[Sample, ...]
    velocity_en_m_s: tuple[float, float]
    measured_velocity_en_m_s: tuple[float, float]
    dt_s: float


def draw_transits(
    grid: LandmarkGrid,
    condition: str,
    count: int,
    frames: int,
    rng: np.random.Generator,
    *,
    step_fraction: float = 0.1,
    dt_s: float = 0.5,
    velocity_error_fraction: float = 0.1,
    heading_free: bool = False,
    scale_range: tuple[float, float] = (0.8, 1.2),
) -> list[Transit]:
    """``count`` seeded transits of ``frames`` frames each (see the module docstring).

    ``velocity_error_fraction``: the measured velocity's error, a fraction of its magnitude
    (Gaussian per axis), standing for wind and an imperfect velocity estimate.
    """
    if frames < 1:
        raise ConfigError(f"a transit needs at least one frame, got {frames}")
    landmarks = grid.landmarks
    out = []
    for index in range(count):
        lm = landmarks[int(rng.integers(len(landmarks)))]
        neighbours = list(grid.neighbours(lm).values())
        previous = neighbours[int(rng.integers(len(neighbours)))]
        end_east = lm.center_east_m + float(rng.uniform(-0.5, 0.5) * grid.spacing_east_m)
        end_north = lm.center_north_m + float(rng.uniform(-0.5, 0.5) * grid.spacing_north_m)
        direction = np.array(
            [lm.center_east_m - previous.center_east_m, lm.center_north_m - previous.center_north_m]
        )
        direction /= np.linalg.norm(direction)
        step_m = step_fraction * math.hypot(
            grid.spacing_east_m * direction[0], grid.spacing_north_m * direction[1]
        )
        velocity = direction * step_m / dt_s
        measured = velocity + rng.normal(0.0, velocity_error_fraction * float(np.linalg.norm(velocity)), 2)
        scale = float(rng.uniform(*scale_range))
        candidates = (previous.id, *(n.id for n in grid.neighbours(previous).values()))
        samples = []
        for k in range(frames):
            back = (frames - 1 - k) * step_m
            east = end_east - back * float(direction[0])
            north = end_north - back * float(direction[1])
            nearest = grid.nearest(east, north)
            samples.append(
                Sample(
                    condition=condition,
                    index=index * frames + k,
                    landmark_id=nearest.id,
                    east_m=east,
                    north_m=north,
                    true_offset_east_m=east - nearest.center_east_m,
                    true_offset_north_m=north - nearest.center_north_m,
                    heading_ned_rad=_heading(rng, heading_free),
                    scale=scale * float(rng.uniform(0.98, 1.02)),
                    previous_id=previous.id,
                    candidates=candidates,
                    false_candidates=tuple(n.id for n in grid.neighbours(nearest).values()),
                )
            )
        out.append(
            Transit(
                condition=condition,
                index=index,
                landmark_id=lm.id,
                previous_id=previous.id,
                frames=tuple(samples),
                velocity_en_m_s=(float(velocity[0]), float(velocity[1])),
                measured_velocity_en_m_s=(float(measured[0]), float(measured[1])),
                dt_s=dt_s,
            )
        )
    return out


__all__ = ["Sample", "Transit", "draw_samples", "draw_transits"]
