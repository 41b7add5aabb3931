"""``ground_truth.csv``: the true state at ``ground_truth_rate_hz`` (50 Hz) of simulated time.

Rows are sampled at the physics ticks (240 Hz), not at the control cycles (60 Hz): a row per
control cycle that reached its due time gave every other cycle, 30 Hz, where the docs say 50.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from uasnav.sim.simulator import SimConfig, Simulator


def _truth_times(log_dir: Path, **config: object) -> np.ndarray:
    sim = Simulator(SimConfig(mavlink=None, camera=False, log_dir=str(log_dir), **config))
    with sim:
        c = sim.commander
        assert c.arm().accepted and c.takeoff().accepted
        sim.advance(10.0)
    with (log_dir / "ground_truth.csv").open(newline="") as handle:
        return np.array([float(row["time_s"]) for row in csv.DictReader(handle)])


@pytest.mark.parametrize("rate_hz", [50.0, 100.0])
def test_ground_truth_rows_come_at_the_configured_rate_of_simulated_time(
    tmp_path: Path, rate_hz: float
) -> None:
    times = _truth_times(tmp_path, ground_truth_rate_hz=rate_hz)
    physics_dt_s = 1.0 / 240.0
    # Every second of simulated time holds rate_hz rows (the grid k / rate, first tick at or after).
    for start_s in (1.0, 4.0, 8.0):
        in_second = np.count_nonzero((times >= start_s) & (times < start_s + 1.0))
        assert in_second == pytest.approx(rate_hz, abs=1)
    gaps = np.diff(times)
    assert gaps.max() <= 1.0 / rate_hz + physics_dt_s + 1e-6
    assert gaps.min() >= 1.0 / rate_hz - physics_dt_s - 1e-6
    # Each row is the state of one physics tick (its own time), not an interpolation.
    ticks = times / physics_dt_s
    assert np.abs(ticks - np.round(ticks)).max() < 1e-3


def test_ground_truth_rate_above_the_physics_rate_gives_every_tick(tmp_path: Path) -> None:
    times = _truth_times(tmp_path, ground_truth_rate_hz=1000.0)
    assert np.diff(times) == pytest.approx(1.0 / 240.0, abs=1e-5)
