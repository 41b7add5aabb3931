"""Sweeps: the cartesian product of conditions x start/goal pairs x seeds, run and summarised.

A sweep file (YAML, :class:`SweepSpec`)::

    mission: residential-block          # catalog name or mission file: the base of every run
    mode: lockstep                      # or sitl
    conditions:                         # a list of condition names, or a product of
      seasons: [spring, summer, autumn, winter-snow]
      times_of_day: [morning, noon, evening]
      weather: [clear, haze]
      epochs: [0, 2, 6]                 # years after the reference imagery (optional; default [0])
    pairs: [[r9c0, r0c9], [r5c5, r0c0]] # start/goal; empty = the mission's own
    seeds: [0]
    scenes: [flat, 3d]                  # what the camera sees (sim.scene); absent = the mission's own
    overrides: ["vision.frame_rate_hz=4"]

Executors (``sweep_exec.py``): local processes (``backend: local``, ``workers: N``) or Ray
(``backend: ray``, with an ``address`` for an existing cluster; without one a local Ray instance is
started). Every run's mission and overrides are checked before the first run starts. Each run
writes ``<out>/runs/<job_id>/result.json``, holding a ``running.json`` marker (pid and start
time) meanwhile; a run whose result already exists is skipped, and one that was interrupted is
run again, so an interrupted sweep resumes where it stopped; a run a live process still holds
is left to it. SIGINT/SIGTERM stop the sweep: no queued run starts, the running ones end
``interrupted``, the summary of what finished is written. At the end: ``<out>/sweep.csv`` (one row per run,
sorted by job id), ``<out>/heatmap.png`` (success rate by season x time of day) and a summary
table (returned, and printed by the CLI).

The function that runs one job is named by ``"module:function"`` so that workers (spawned
processes, Ray workers on other machines) import it themselves; it takes a :class:`SweepJob`
and the run folder and returns nothing (it must write ``result.json`` there).
"""

from __future__ import annotations

import csv
import itertools
import json
import logging
import os
import time
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationInfo, field_validator

from uasnav.config import FrozenModel, load_yaml_model
from uasnav.errors import ConfigError
from uasnav.missions.results import result_status
from uasnav.missions.results_folder import claim_sweep_folder
from uasnav.missions.sweep_exec import (
    LocalPool,
    execute_job,
    read_result,
    resolve_function,
    run_finished,
    run_in_process,
    run_on_ray,
)
from uasnav.missions.sweep_job import SweepJob
from uasnav.perturbation import (
    CONDITIONS,
    MAX_EPOCH_YEARS,
    SEASONS,
    TIMES_OF_DAY,
    WEATHER,
    epoch_name,
    split_epoch,
)
from uasnav.signals import StopEvent, stop_on_signals

_log = logging.getLogger(__name__)

DEFAULT_RUN_FUNCTION = "uasnav.missions.runner:run_sweep_job"
#: the most runs a sweep expands to unless told more (``uasnav sweep --max-runs``): a typo in
#: ``seeds`` (20 000 instead of 20) is refused in a line instead of checked for minutes
DEFAULT_MAX_RUNS = 10_000

CSV_COLUMNS = (
    "job_id",
    "condition",
    "season",
    "time_of_day",
    "weather",
    "scene",
    "epoch_years",
    "start",
    "goal",
    "seed",
    "status",
    "success",
    "reached_goal",
    "final_error_m",
    "path_ratio",
    "steps_ratio",
    "mission_time_s",
    "wall_time_s",
    "failsafe_engaged",
    "reason",
)


class ConditionProduct(FrozenModel):
    seasons: list[str] = Field(min_length=1)
    times_of_day: list[str] = Field(default_factory=lambda: ["noon"], min_length=1)
    weather: list[str] = Field(default_factory=lambda: ["clear"], min_length=1)
    #: Years after the reference imagery (``<condition>+<N>y``; 0 is the plain condition).
    epochs: list[int] = Field(default_factory=lambda: [0], min_length=1)

    @field_validator("epochs")
    @classmethod
    def _known_epochs(cls, value: list[int]) -> list[int]:
        bad = [n for n in value if not 0 <= n <= MAX_EPOCH_YEARS]
        if bad:
            raise ValueError(f"epochs {bad} must be whole numbers of years from 0 to {MAX_EPOCH_YEARS}")
        return value

    @field_validator("seasons", "times_of_day", "weather")
    @classmethod
    def _known_names(cls, value: list[str], info: ValidationInfo) -> list[str]:
        known = {"seasons": SEASONS, "times_of_day": TIMES_OF_DAY, "weather": WEATHER}[info.field_name or ""]
        bad = [name for name in value if name not in known]
        if bad:
            raise ValueError(f"unknown {info.field_name} {bad}; known: {', '.join(known)}")
        return value

    def names(self) -> list[str]:
        return [
            epoch_name(f"{s}-{t}-{w}", n)
            for s in self.seasons
            for t in self.times_of_day
            for w in self.weather
            for n in self.epochs
        ]


class SweepSpec(FrozenModel):
    mission: str = Field(min_length=1)
    mode: Literal["sitl", "lockstep"] = "lockstep"
    conditions: list[str] | ConditionProduct = Field(default_factory=lambda: ["summer-noon-clear"])
    pairs: list[tuple[str, str]] = Field(default_factory=list)
    seeds: list[int] = Field(default_factory=lambda: [0], min_length=1)
    #: the camera's scene per run (``sim.scene``: flat orthophoto or 3D geometry); None: the mission's own
    scenes: list[Literal["flat", "3d"]] | None = Field(default=None, min_length=1)
    overrides: list[str] = Field(default_factory=list)
    backend: Literal["local", "ray"] = "local"
    workers: int = Field(default=1, ge=1, le=256)
    address: str | None = None
    run_function: str = DEFAULT_RUN_FUNCTION

    @field_validator("conditions")
    @classmethod
    def _known(cls, value: list[str] | ConditionProduct) -> list[str] | ConditionProduct:
        if isinstance(value, list):
            bad = [c for c in value if c not in CONDITIONS]
            if bad:
                raise ValueError(f"unknown conditions {bad}; known: {', '.join(sorted(CONDITIONS))}")
            if not value:
                raise ValueError("give at least one condition")
        return value

    @field_validator("seeds")
    @classmethod
    def _whole_seeds(cls, value: list[int]) -> list[int]:
        bad = [s for s in value if s < 0]
        if bad:
            raise ValueError(f"seeds must be whole numbers >= 0, got {bad[:5]}")
        return value

    def run_count(self) -> int:
        """How many runs the sweep expands to (counted, not expanded)."""
        if isinstance(self.conditions, ConditionProduct):
            c = self.conditions
            conditions = len(c.seasons) * len(c.times_of_day) * len(c.weather) * len(c.epochs)
        else:
            conditions = len(self.conditions)
        scenes = len(self.scenes) if self.scenes is not None else 1
        return conditions * max(1, len(self.pairs)) * len(self.seeds) * scenes

    def condition_names(self) -> list[str]:
        return (
            self.conditions.names()
            if isinstance(self.conditions, ConditionProduct)
            else list(self.conditions)
        )


def check_run_count(spec: SweepSpec, max_runs: int = DEFAULT_MAX_RUNS) -> int:
    """The number of runs, counted before anything is expanded; ConfigError over ``max_runs``."""
    count = spec.run_count()
    if count > max_runs:
        n_conditions = count // (max(1, len(spec.pairs)) * len(spec.seeds) * len(spec.scenes or [None]))
        raise ConfigError(
            f"the sweep has {count} runs ({n_conditions} conditions x {max(1, len(spec.pairs))} pairs x "
            f"{len(spec.seeds)} seeds x {len(spec.scenes or [None])} scenes), more than the cap of {max_runs}; "
            f"use fewer, or pass --max-runs {count} to run them all"
        )
    return count


def expand_jobs(spec: SweepSpec, *, max_runs: int = DEFAULT_MAX_RUNS) -> list[SweepJob]:
    """The cartesian product, in a stable order (conditions, then pairs, then seeds, then scenes).

    The runs are counted first: more than ``max_runs`` is a ConfigError (nothing is expanded).
    """
    check_run_count(spec, max_runs)
    pairs: list[tuple[str | None, str | None]] = list(spec.pairs) or [(None, None)]
    scenes: list[str | None] = list(spec.scenes) if spec.scenes is not None else [None]
    jobs = [
        SweepJob(spec.mission, spec.mode, condition, start, goal, seed, tuple(spec.overrides), scene)
        for condition, (start, goal), seed, scene in itertools.product(
            spec.condition_names(), pairs, spec.seeds, scenes
        )
    ]
    ids = [j.job_id for j in jobs]
    if len(set(ids)) != len(ids):
        raise ConfigError(
            "the sweep has duplicate runs (repeated conditions, pairs or seeds); remove the repeats"
        )
    return jobs


def split_condition(name: str) -> tuple[str, str, str]:
    """(season, time of day, weather) of a ``season-time-weather[+Ny]`` name ('' where not of that form)."""
    name, _ = split_epoch(name)
    for season in sorted(SEASONS, key=len, reverse=True):
        prefix = season + "-"
        if name.startswith(prefix):
            rest = name[len(prefix) :]
            time_of_day, _, weather = rest.partition("-")
            if time_of_day in TIMES_OF_DAY:
                return season, time_of_day, weather
    return "", "", ""


def validate_jobs(jobs: Sequence[SweepJob], *, progress: Callable[[int, int], None] | None = None) -> None:
    """Every run's mission, with its overrides, refused before the first run starts (exit 2).

    The same checks as ``uasnav mission run`` (``missions.plan.check_mission_inputs``): a bad
    mission name, override, world or landmark fails the sweep at once instead of crashing every run.
    Runs that differ only in their seed are one check (a seed >= 0 is valid in any mission: the
    sweep spec checks that). ``progress(checked, total)`` is told of each distinct check.
    """
    from uasnav.missions.plan import check_mission_inputs
    from uasnav.missions.spec import resolve_mission

    distinct: dict[tuple[str, tuple[str, ...]], SweepJob] = {}
    for job in jobs:
        key = (job.mission, tuple(o for o in job.mission_overrides() if o != f"seed={job.seed}"))
        distinct.setdefault(key, job)
    for checked, job in enumerate(distinct.values(), start=1):
        try:
            check_mission_inputs(resolve_mission(job.mission, job.mission_overrides()))
        except ConfigError as error:
            raise ConfigError(f"sweep run {job.job_id}: {error}") from None
        if progress is not None:
            progress(checked, len(distinct))


def _run_local(
    spec: SweepSpec, jobs: Sequence[SweepJob], out_dir: Path, progress: Callable[[str], None], stop: StopEvent
) -> None:
    if spec.workers == 1:
        run_in_process(spec.run_function, jobs, out_dir, progress, stop)
        return
    # Each worker gets its share of the cores: N workers each running 2 BLAS and 2 OpenCV
    # threads on 2 cores would fight for them. Spawned workers read these variables at start
    # (OPENCV_FOR_THREADS_NUM: OpenCV's parallel_for pool).
    threads = max(1, (os.cpu_count() or 1) // spec.workers)
    blas_vars = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")
    saved = {name: os.environ.get(name) for name in blas_vars}
    for name in blas_vars:
        os.environ.setdefault(name, str(threads))
    try:
        LocalPool(spec.workers, spec.run_function, out_dir).run(jobs, progress, stop)
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


@dataclass(frozen=True)
class SweepSummary:
    rows: list[dict[str, Any]]
    csv_path: Path
    heatmap_path: Path | None
    table: list[dict[str, Any]]
    skipped: int
    ran: int
    #: the signal that stopped the sweep early (``SIGINT``, ``SIGTERM``), None when none did
    interrupted_by: str | None = None
    #: runs without a result: not started (a stop), or held by a live run elsewhere
    pending: tuple[str, ...] = ()

    @property
    def crashed(self) -> list[str]:
        """Runs that crashed or stopped on an error (the CLI then exits non-zero)."""
        return [row["job_id"] for row in self.rows if row["status"] in ("crashed", "error")]


def _row(job: SweepJob, data: dict[str, Any]) -> dict[str, Any]:
    season, time_of_day, weather = split_condition(job.condition)
    return {
        "job_id": job.job_id,
        "condition": job.condition,
        "season": season,
        "time_of_day": time_of_day,
        "weather": weather,
        # the scene flown (a world without 3D objects flies flat whatever was asked)
        "scene": data.get("extra", {}).get("scene") or job.scene or "",
        "epoch_years": split_epoch(job.condition)[1],
        "start": job.start or data.get("extra", {}).get("start", ""),
        "goal": job.goal or data.get("extra", {}).get("goal", ""),
        "seed": job.seed,
        "status": result_status(data),
        "success": bool(data.get("success")),
        "reached_goal": bool(data.get("reached_goal")),
        "final_error_m": data.get("final_error_m"),
        "path_ratio": data.get("path_ratio"),
        "steps_ratio": data.get("steps_ratio"),
        "mission_time_s": data.get("mission_time_s"),
        "wall_time_s": data.get("wall_time_s"),
        "failsafe_engaged": data.get("failsafe_engaged") or "",
        "reason": data.get("reason", ""),
    }


def summary_table(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per condition and scene: runs, successes, success rate, median final error and path ratio."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[(row["condition"], row.get("scene", ""))].append(row)

    def median(values: list[float]) -> float | None:
        clean = sorted(v for v in values if v is not None)
        return (
            None
            if not clean
            else clean[len(clean) // 2]
            if len(clean) % 2
            else (clean[len(clean) // 2 - 1] + clean[len(clean) // 2]) / 2
        )

    table = []
    for condition, scene in sorted(groups):
        group = groups[(condition, scene)]
        successes = sum(1 for r in group if r["success"])
        table.append(
            {
                "condition": condition,
                "scene": scene,
                "runs": len(group),
                "successes": successes,
                "success_rate": successes / len(group),
                "median_final_error_m": median([r["final_error_m"] for r in group]),
                "median_path_ratio": median([r["path_ratio"] for r in group]),
            }
        )
    return table


def plot_heatmap(path: Path, rows: Sequence[dict[str, Any]]) -> Path | None:
    """Success rate by season (rows) x time of day (columns), one panel per scene; None when no row has both."""
    cells: dict[tuple[str, str, str], list[bool]] = defaultdict(list)
    for row in rows:
        if row["season"] and row["time_of_day"]:
            cells[(row.get("scene", ""), row["season"], row["time_of_day"])].append(bool(row["success"]))
    if not cells:
        return None
    import matplotlib

    matplotlib.use("Agg", force=False)
    import numpy as np
    from matplotlib.figure import Figure

    scenes = sorted({k[0] for k in cells})
    seasons = [s for s in SEASONS if any(k[1] == s for k in cells)]
    times = [t for t in TIMES_OF_DAY if any(k[2] == t for k in cells)]
    figure = Figure(figsize=(len(scenes) * (1.6 + 1.4 * len(times)), 1.2 + 0.8 * len(seasons)), dpi=110)
    for panel, scene in enumerate(scenes):
        rate = np.full((len(seasons), len(times)), np.nan)
        for (cell_scene, season, time_of_day), outcomes in cells.items():
            if cell_scene == scene:
                rate[seasons.index(season), times.index(time_of_day)] = sum(outcomes) / len(outcomes)
        axes = figure.add_subplot(1, len(scenes), panel + 1)
        image = axes.imshow(rate, vmin=0.0, vmax=1.0, cmap="RdYlGn")
        axes.set_xticks(range(len(times)), times)
        axes.set_yticks(range(len(seasons)), seasons)
        for i in range(len(seasons)):
            for j in range(len(times)):
                n = len(cells.get((scene, seasons[i], times[j]), []))
                label = "—" if n == 0 else f"{100 * rate[i, j]:.0f}%\n(n={n})"
                axes.text(j, i, label, ha="center", va="center", fontsize=8)
        axes.set_title("mission success rate" + (f" ({scene} scene)" if scene else ""))
        figure.colorbar(image, ax=axes, fraction=0.046)
    figure.tight_layout()
    figure.savefig(path)
    return path


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(CSV_COLUMNS))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if row[k] is None else row[k] for k in CSV_COLUMNS})
    return path


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    *,
    progress: Callable[[str], None] | None = None,
    max_runs: int = DEFAULT_MAX_RUNS,
    checked: bool = False,
) -> SweepSummary:
    """Run every unfinished job of ``spec`` and summarise all of them (see the module docstring).

    SIGINT or SIGTERM stops it (``sweep_exec``): no queued run starts, running ones end
    ``interrupted``, and what finished is summarised (``SweepSummary.interrupted_by``).
    More than ``max_runs`` runs is refused before anything is expanded; ``checked``: the caller
    has already validated the runs (``validate_jobs``).
    """
    out = Path(out_dir)
    resolve_function(spec.run_function)  # fail before starting workers
    jobs = expand_jobs(spec, max_runs=max_runs)
    if not checked:
        validate_jobs(jobs)
    claim_sweep_folder(out)  # new, empty or an earlier sweep's; marked as the sweep's before any write
    todo = [job for job in jobs if not run_finished(out / "runs" / job.job_id)]
    skipped = len(jobs) - len(todo)
    if skipped:
        _log.info("resuming: %d of %d runs already finished", skipped, len(jobs))
    (out / "sweep.json").write_text(
        json.dumps(spec.model_dump(mode="json"), indent=2) + "\n", encoding="utf-8"
    )
    report = progress or (lambda job_id: None)
    started = time.monotonic()
    with stop_on_signals() as stop:
        if todo:
            if spec.backend == "ray":
                run_on_ray(
                    spec.run_function, todo, out, report, stop, workers=spec.workers, address=spec.address
                )
            else:
                _run_local(spec, todo, out, report, stop)
    if stop.is_set():
        _log.warning("sweep stopped by %s after %.1f s", stop.signal_name, time.monotonic() - started)
    else:
        _log.info("%d runs in %.1f s", len(todo), time.monotonic() - started)
    rows, pending = [], []
    for job in jobs:
        data = read_result(out / "runs" / job.job_id)
        if data is None:
            pending.append(job.job_id)
        else:
            rows.append(_row(job, data))
    rows.sort(key=lambda r: r["job_id"])
    csv_path = write_csv(out / "sweep.csv", rows)
    heatmap_path = plot_heatmap(out / "heatmap.png", rows)
    table = summary_table(rows)
    (out / "summary.json").write_text(json.dumps(table, indent=2) + "\n", encoding="utf-8")
    ran = len(todo) - len([j for j in todo if j.job_id in pending])
    return SweepSummary(rows, csv_path, heatmap_path, table, skipped, ran, stop.signal_name, tuple(pending))


def load_sweep(path: str | Path, **changes: Any) -> SweepSpec:
    spec = load_yaml_model(SweepSpec, path)
    clean = {k: v for k, v in changes.items() if v is not None}
    return spec.replaced(**clean) if clean else spec


def job_as_dict(job: SweepJob) -> dict[str, Any]:
    return asdict(job)


__all__ = [
    "CSV_COLUMNS",
    "DEFAULT_MAX_RUNS",
    "DEFAULT_RUN_FUNCTION",
    "ConditionProduct",
    "SweepJob",
    "SweepSpec",
    "SweepSummary",
    "check_run_count",
    "execute_job",
    "expand_jobs",
    "load_sweep",
    "plot_heatmap",
    "resolve_function",
    "run_sweep",
    "split_condition",
    "summary_table",
    "validate_jobs",
    "write_csv",
]
