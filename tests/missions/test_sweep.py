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


# --- whose files a sweep's folder holds (issue 18: sweeps were not marked) ---------------------------


def _one_condition(**changes: object) -> SweepSpec:
    return _spec(**{"conditions": ["summer-noon-clear"], "pairs": [], "seeds": [0, 1], **changes})


def test_a_sweep_refuses_a_folder_that_is_not_a_sweeps_and_leaves_it_untouched(tmp_path: Path) -> None:
    from data_safety_helpers import checksums
    from uasnav.errors import ConfigError
    from uasnav.missions.results_folder import results_folder, write_run_marker

    users = tmp_path / "mine"
    users.mkdir()
    for name in ("sweep.csv", "heatmap.png", "summary.json", "notes.txt"):
        (users / name).write_text(f"the user's {name}\n")
    before = checksums(users)
    with pytest.raises(
        ConfigError, match=r"not a uasnav sweep's \(heatmap\.png, notes\.txt, summary\.json, sweep\.csv\)"
    ):
        run_sweep(_one_condition(), users)
    assert checksums(users) == before
    # A mission run's folder is no sweep, and a sweep's folder is no mission run (not even with --force).
    run = tmp_path / "run"
    run.mkdir()
    (run / "result.json").write_text("{}")
    write_run_marker(run, finished=True)
    with pytest.raises(ConfigError, match="holds a mission run"):
        run_sweep(_one_condition(), run)
    sweep = tmp_path / "sweep"
    run_sweep(_one_condition(), sweep)
    with pytest.raises(ConfigError, match="holds a sweep"), results_folder(sweep, force=True):
        pass
    assert sorted(p.name for p in (sweep / "runs").iterdir()) == sorted(
        j.job_id for j in expand_jobs(_one_condition())
    )


def test_a_run_flown_again_deletes_only_what_runs_wrote_in_its_folder(tmp_path: Path) -> None:
    from data_safety_helpers import checksums
    from uasnav.missions.results_folder import foreign_files

    spec, out = _one_condition(run_function="sweep_helpers:run_with_scratch"), tmp_path / "sweep"
    first = run_sweep(spec, out)
    assert first.ran == 2
    again = out / "runs" / expand_jobs(spec)[0].job_id
    (scratch,) = (again / "scratch").iterdir()
    # That run is to be flown again (interrupted); the user added notes to it and to the sweep.
    result = json.loads((again / "result.json").read_text())
    (again / "result.json").write_text(json.dumps({**result, "status": "interrupted"}))
    (again / "notes.txt").write_text("my notes\n")
    (again / "mine").mkdir()
    (again / "mine" / "data.txt").write_text("mine\n")
    (out / "notes.md").write_text("about this sweep\n")
    users = {**checksums(again / "mine"), "notes": (again / "notes.txt").read_bytes()}
    second = run_sweep(spec, out)
    assert (second.ran, second.skipped) == (1, 1)
    assert not scratch.exists() and len(list((again / "scratch").iterdir())) == 1, "the old attempt's scratch"
    assert {**checksums(again / "mine"), "notes": (again / "notes.txt").read_bytes()} == users
    assert (out / "notes.md").read_text() == "about this sweep\n"
    assert foreign_files(again) == ["mine/data.txt", "notes.txt"], (
        "the user's files are not recorded as the run's"
    )


def test_a_run_folder_holding_files_but_no_marker_is_skipped_untouched(tmp_path: Path) -> None:
    spec, out = _one_condition(seeds=[0]), tmp_path / "sweep"
    run_sweep(spec, out)
    wider = _one_condition(seeds=[0, 1])
    (new_job,) = [j for j in expand_jobs(wider) if j.seed == 1]
    photo = out / "runs" / new_job.job_id / "photo.jpg"
    photo.parent.mkdir(parents=True)
    photo.write_bytes(b"\xff\xd8 a photo")
    summary = run_sweep(wider, out)
    assert summary.pending == (new_job.job_id,) and summary.ran == 0
    assert sorted(p.name for p in photo.parent.iterdir()) == ["photo.jpg"]
    assert photo.read_bytes() == b"\xff\xd8 a photo"


def test_a_sweep_of_an_earlier_uasnav_without_markers_is_resumed(tmp_path: Path) -> None:
    """A sweep folder written before sweeps were marked: its sweep.json, and only a sweep's names."""
    from uasnav.errors import ConfigError
    from uasnav.missions.results_folder import RUN_MARKER, read_run_marker

    spec, out = _one_condition(), tmp_path / "sweep"
    run_sweep(spec, out)
    for marker in out.rglob(RUN_MARKER):
        marker.unlink()  # as the earlier uasnav left it
    again = out / "runs" / expand_jobs(spec)[0].job_id
    result = json.loads((again / "result.json").read_text())
    (again / "result.json").write_text(json.dumps({**result, "status": "interrupted"}))
    summary = run_sweep(spec, out)
    assert (summary.ran, summary.skipped) == (1, 1)
    marker = read_run_marker(out)
    assert marker is not None and marker["kind"] == "sweep", "marked as a sweep's from now on"
    # The same names without a sweep's sweep.json are not taken for a sweep.
    lookalike = tmp_path / "lookalike"
    (lookalike / "runs" / "a").mkdir(parents=True)
    (lookalike / "runs" / "a" / "result.json").write_text("{}")
    (lookalike / "sweep.json").write_text('{"mine": true}')
    with pytest.raises(ConfigError, match=r"not a uasnav sweep's \(runs/a/result\.json, sweep\.json\)"):
        run_sweep(spec, lookalike)
