"""Sweeps: product expansion, resumability, crash handling, local processes vs Ray."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from uasnav.missions.sweep import (
    ConditionProduct,
    SweepSpec,
    expand_jobs,
    run_sweep,
    split_condition,
)

HELPER = "sweep_helpers:deterministic_run"


def _spec(**changes: object) -> SweepSpec:
    base = SweepSpec(
        mission="residential-block",
        conditions=ConditionProduct(
            seasons=["spring", "winter-snow"], times_of_day=["morning", "noon"], weather=["clear", "haze"]
        ),
        pairs=[("r9c0", "r0c9"), ("r5c5", "r0c0")],
        seeds=[0, 1],
        run_function=HELPER,
    )
    return base.replaced(**changes) if changes else base


def test_the_product_of_conditions_pairs_and_seeds() -> None:
    jobs = expand_jobs(_spec())
    assert len(jobs) == 2 * 2 * 2 * 2 * 2
    assert len({j.job_id for j in jobs}) == len(jobs)
    job = jobs[0]
    assert job.mission_overrides() == ["condition=spring-morning-clear", "seed=0", "start=r9c0", "goal=r0c9"]
    assert split_condition("winter-snow-evening-haze") == ("winter-snow", "evening", "haze")
    assert split_condition("summer-noon-clouds") == ("summer", "noon", "clouds")
    assert split_condition("reference") == ("", "", "")


def _table_of(out: Path) -> list[dict[str, str]]:
    with (out / "sweep.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row.pop("wall_time_s")
    return rows


def test_two_local_workers_resume_and_summarise(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    summary = run_sweep(_spec(workers=2), out)
    assert summary.ran == 32 and summary.skipped == 0
    pids = {json.loads(p.read_text())["extra"]["pid"] for p in out.glob("runs/*/result.json")}
    assert len(pids) == 2, "the runs were spread over two worker processes"
    assert (out / "heatmap.png").stat().st_size > 1000
    table = {row["condition"]: row for row in summary.table}
    assert set(table) == {
        f"{s}-{t}-{w}"
        for s in ("spring", "winter-snow")
        for t in ("morning", "noon")
        for w in ("clear", "haze")
    }
    assert all(row["runs"] == 4 for row in table.values())
    # Resume: remove two results; only those two run again.
    for path in sorted(out.glob("runs/*/result.json"))[:2]:
        path.unlink()
    before = _table_of(out)
    again = run_sweep(_spec(workers=1), out)
    assert (again.ran, again.skipped) == (2, 30)
    assert _table_of(out) == before


def test_a_crashing_run_is_a_failed_row_not_a_lost_sweep(tmp_path: Path) -> None:
    spec = _spec(
        run_function="sweep_helpers:crashing_run", conditions=["summer-noon-clear"], seeds=[0], pairs=[]
    )
    summary = run_sweep(spec, tmp_path / "crash")
    assert len(summary.rows) == 1
    assert summary.rows[0]["success"] is False and "boom" in summary.rows[0]["reason"]


def test_local_workers_and_ray_give_the_same_table(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    local = run_sweep(_spec(workers=2), tmp_path / "local")
    ray_summary = run_sweep(_spec(backend="ray", workers=2), tmp_path / "ray")
    assert local.table == ray_summary.table
    assert _table_of(tmp_path / "local") == _table_of(tmp_path / "ray")
