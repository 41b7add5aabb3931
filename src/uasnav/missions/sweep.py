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

Executors: local processes (``backend: local``, ``workers: N``) or Ray (``backend: ray``, with an
``address`` for an existing cluster; without one a local Ray instance is started). Each run
writes ``<out>/runs/<job_id>/result.json``; a run whose result already exists is skipped, so an
interrupted sweep resumes where it stopped. At the end: ``<out>/sweep.csv`` (one row per run,
sorted by job id), ``<out>/heatmap.png`` (success rate by season x time of day) and a summary
table (returned, and printed by the CLI).

The function that runs one job is named by ``"module:function"`` so that workers (spawned
processes, Ray workers on other machines) import it themselves; it takes a :class:`SweepJob`
and the run folder and returns nothing (it must write ``result.json`` there).
"""

from __future__ import annotations

import csv
import importlib
import itertools
import json
import logging
import os
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationInfo, field_validator

from uasnav.config import FrozenModel, load_yaml_model
from uasnav.errors import ConfigError, MissionError
from uasnav.missions.results import RESULT_SCHEMA_VERSION
from uasnav.perturbation import (
    CONDITIONS,
    MAX_EPOCH_YEARS,
    SEASONS,
    TIMES_OF_DAY,
    WEATHER,
    epoch_name,
    split_epoch,
)

_log = logging.getLogger(__name__)

DEFAULT_RUN_FUNCTION = "uasnav.missions.runner:run_sweep_job"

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

    def condition_names(self) -> list[str]:
        return (
            self.conditions.names()
            if isinstance(self.conditions, ConditionProduct)
            else list(self.conditions)
        )


@dataclass(frozen=True)
class SweepJob:
    """One run of a sweep; ``job_id`` names its folder and its CSV row."""

    mission: str
    mode: str
    condition: str
    start: str | None
    goal: str | None
    seed: int
    overrides: tuple[str, ...]
    #: ``sim.scene`` of this run; None: the mission's own (and no part of the job id)
    scene: str | None = None

    @property
    def job_id(self) -> str:
        pair = "mission-pair" if self.start is None else f"{self.start}-{self.goal}"
        scene = "" if self.scene is None else f"__{self.scene}"
        return f"{self.condition}__{pair}__s{self.seed}{scene}"

    def mission_overrides(self) -> list[str]:
        """The ``--set`` overrides that turn the base mission into this job."""
        result = [*self.overrides, f"condition={self.condition}", f"seed={self.seed}"]
        if self.start is not None:
            result += [f"start={self.start}", f"goal={self.goal}"]
        if self.scene is not None:
            result.append(f"sim.scene={self.scene}")
        return result


def expand_jobs(spec: SweepSpec) -> list[SweepJob]:
    """The cartesian product, in a stable order (conditions, then pairs, then seeds, then scenes)."""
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


def resolve_function(text: str) -> Callable[[SweepJob, Path], None]:
    module_name, _, attribute = text.partition(":")
    if not module_name or not attribute:
        raise ConfigError(f"run_function {text!r} must look like 'package.module:function'")
    try:
        module = importlib.import_module(module_name)
        function = getattr(module, attribute)
    except (ImportError, AttributeError) as error:
        raise ConfigError(f"run_function {text!r} cannot be imported: {error}") from None
    return function  # type: ignore[no-any-return]


def _result_path(out_dir: Path, job: SweepJob) -> Path:
    return out_dir / "runs" / job.job_id / "result.json"


def _finished(out_dir: Path, job: SweepJob) -> bool:
    path = _result_path(out_dir, job)
    if not path.is_file():
        return False
    try:
        return json.loads(path.read_text(encoding="utf-8")).get("schema_version") == RESULT_SCHEMA_VERSION
    except (OSError, json.JSONDecodeError):
        return False


def execute_job(run_function: str, job: SweepJob, out_dir: str) -> str:
    """Run one job in this process (what each worker calls); returns the job id."""
    function = resolve_function(run_function)
    run_dir = Path(out_dir) / "runs" / job.job_id
    run_dir.mkdir(parents=True, exist_ok=True)
    try:
        function(job, run_dir)
    except Exception as error:  # a crashed run is a failed run with a reason, not a lost sweep
        _log.exception("run %s crashed", job.job_id)
        _write_crash(run_dir, job, f"{type(error).__name__}: {error}")
    if not (run_dir / "result.json").is_file():
        _write_crash(run_dir, job, "the run function wrote no result.json")
    return job.job_id


def _write_crash(run_dir: Path, job: SweepJob, reason: str) -> None:
    from uasnav.missions.results import MissionResult, write_result_json

    write_result_json(
        run_dir,
        MissionResult(
            mission=job.mission, mode=job.mode, condition=job.condition, seed=job.seed, reason=reason
        ),
    )


def _run_local(
    spec: SweepSpec, jobs: Sequence[SweepJob], out_dir: Path, progress: Callable[[str], None]
) -> None:
    if spec.workers == 1:
        for job in jobs:
            progress(execute_job(spec.run_function, job, str(out_dir)))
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
        _run_pool(spec, jobs, out_dir, progress)
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _run_pool(
    spec: SweepSpec, jobs: Sequence[SweepJob], out_dir: Path, progress: Callable[[str], None]
) -> None:
    # spawn: no fork of a process holding PyBullet/MAVSDK threads.
    with ProcessPoolExecutor(max_workers=spec.workers, mp_context=get_context("spawn")) as pool:
        pending: set[Future[str]] = {
            pool.submit(execute_job, spec.run_function, job, str(out_dir)) for job in jobs
        }
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                progress(future.result())


def _run_ray(
    spec: SweepSpec, jobs: Sequence[SweepJob], out_dir: Path, progress: Callable[[str], None]
) -> None:
    try:
        import ray
    except ImportError:
        raise ConfigError("backend 'ray' needs the ray extra: pip install 'uasnav[ray]'") from None
    started_here = False
    if not ray.is_initialized():
        if spec.address:
            ray.init(address=spec.address, log_to_driver=False)
        else:
            # A local instance: workers import the same modules as this process.
            ray.init(
                num_cpus=spec.workers,
                include_dashboard=False,
                log_to_driver=False,
                runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}},
            )
        started_here = True
    try:
        remote = ray.remote(num_cpus=1)(execute_job)
        refs = [remote.remote(spec.run_function, job, str(out_dir.resolve())) for job in jobs]
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                progress(ray.get(ref))
    finally:
        if started_here:
            ray.shutdown()


@dataclass(frozen=True)
class SweepSummary:
    rows: list[dict[str, Any]]
    csv_path: Path
    heatmap_path: Path | None
    table: list[dict[str, Any]]
    skipped: int
    ran: int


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
) -> SweepSummary:
    """Run every unfinished job of ``spec`` and summarise all of them (see the module docstring)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    resolve_function(spec.run_function)  # fail before starting workers
    jobs = expand_jobs(spec)
    todo = [job for job in jobs if not _finished(out, job)]
    skipped = len(jobs) - len(todo)
    if skipped:
        _log.info("resuming: %d of %d runs already finished", skipped, len(jobs))
    (out / "sweep.json").write_text(
        json.dumps(spec.model_dump(mode="json"), indent=2) + "\n", encoding="utf-8"
    )
    report = progress or (lambda job_id: None)
    started = time.monotonic()
    if todo:
        if spec.backend == "ray":
            _run_ray(spec, todo, out, report)
        else:
            _run_local(spec, todo, out, report)
    _log.info("%d runs in %.1f s", len(todo), time.monotonic() - started)
    rows = []
    for job in jobs:
        path = _result_path(out, job)
        if not path.is_file():
            raise MissionError(f"run {job.job_id} left no result at {path}")
        rows.append(_row(job, json.loads(path.read_text(encoding="utf-8"))))
    rows.sort(key=lambda r: r["job_id"])
    csv_path = write_csv(out / "sweep.csv", rows)
    heatmap_path = plot_heatmap(out / "heatmap.png", rows)
    table = summary_table(rows)
    (out / "summary.json").write_text(json.dumps(table, indent=2) + "\n", encoding="utf-8")
    return SweepSummary(rows, csv_path, heatmap_path, table, skipped, len(todo))


def load_sweep(path: str | Path, **changes: Any) -> SweepSpec:
    spec = load_yaml_model(SweepSpec, path)
    clean = {k: v for k, v in changes.items() if v is not None}
    return spec.replaced(**clean) if clean else spec


def job_as_dict(job: SweepJob) -> dict[str, Any]:
    return asdict(job)


__all__ = [
    "CSV_COLUMNS",
    "DEFAULT_RUN_FUNCTION",
    "ConditionProduct",
    "SweepJob",
    "SweepSpec",
    "SweepSummary",
    "execute_job",
    "expand_jobs",
    "load_sweep",
    "plot_heatmap",
    "run_sweep",
    "split_condition",
    "summary_table",
    "write_csv",
]
