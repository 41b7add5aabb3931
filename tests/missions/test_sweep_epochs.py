"""Sweeps over epochs: the axis, the names it makes, the CSV column, the shipped lockstep spec."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from uasnav.config import load_yaml_model, validate_mapping
from uasnav.errors import ConfigError
from uasnav.missions.spec import MissionSpec
from uasnav.missions.sweep import ConditionProduct, SweepSpec, expand_jobs, run_sweep, split_condition
from uasnav.perturbation import CONDITIONS

DOCS = Path(__file__).parents[2] / "docs" / "sweeps"


def test_the_epochs_axis_multiplies_the_conditions() -> None:
    product = ConditionProduct(
        seasons=["summer"], times_of_day=["noon"], weather=["clear", "haze"], epochs=[0, 2, 6]
    )
    assert product.names() == [
        "summer-noon-clear",
        "summer-noon-clear+2y",
        "summer-noon-clear+6y",
        "summer-noon-haze",
        "summer-noon-haze+2y",
        "summer-noon-haze+6y",
    ]
    assert all(name in CONDITIONS for name in product.names())
    assert split_condition("winter-snow-evening-haze+6y") == ("winter-snow", "evening", "haze")
    assert ConditionProduct(seasons=["spring"]).names() == ["spring-noon-clear"]  # epochs default [0]
    with pytest.raises(ConfigError, match=r"epochs \[16\] must be whole numbers of years from 0 to 15"):
        validate_mapping(SweepSpec, {"mission": "m", "conditions": {"seasons": ["spring"], "epochs": [16]}})
    # A mission accepts an epoch condition like any other.
    mission = {"name": "m", "world": "residential-block", "start": "r0c0", "goal": "r1c1"}
    spec = validate_mapping(MissionSpec, {**mission, "condition": "summer-noon-clear+6y"}, source="m")
    assert spec.flight_condition.ground.epoch_years == 6


def test_the_lockstep_conditions_sweep_spans_epochs_0_2_and_6() -> None:
    spec = load_yaml_model(SweepSpec, DOCS / "conditions-lockstep.yaml")
    jobs = expand_jobs(spec)
    assert len(jobs) == 4 * 3 * 2 * 3 == 72
    epochs = {CONDITIONS[j.condition].ground.epoch_years for j in jobs}
    assert epochs == {0, 2, 6}


def test_the_sweep_table_has_an_epoch_column(tmp_path: Path) -> None:
    spec = SweepSpec(
        mission="residential-block",
        conditions=ConditionProduct(seasons=["autumn"], weather=["clear"], epochs=[0, 4]),
        run_function="sweep_helpers:deterministic_run",
    )
    summary = run_sweep(spec, tmp_path / "sweep")
    assert summary.ran == 2
    with (tmp_path / "sweep" / "sweep.csv").open() as handle:
        rows = {row["condition"]: row for row in csv.DictReader(handle)}
    assert rows["autumn-noon-clear"]["epoch_years"] == "0"
    assert rows["autumn-noon-clear+4y"]["epoch_years"] == "4"
    assert rows["autumn-noon-clear+4y"]["weather"] == "clear"
