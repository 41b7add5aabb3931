"""How a sweep's runs are executed: run-folder locks, the worker pool, Ray, and signals.

**Locks** (``run_lock.py``, shared with ``uasnav mission run --out``). A run folder being
written holds an in-progress marker, ``running.json``; a run whose marker names a live process
is skipped (a resume started while an earlier sweep still runs never runs it a second time,
never interleaves two simulators in one ``ground_truth.csv``); a marker of a dead process is
stale and taken over. A run folder is marked as a run's (``.uasnav-run``, ``results_folder.py``:
at the end it records the files the run wrote). A run that starts again clears its folder of
what runs wrote there (no leftovers of an interrupted attempt) and of nothing else; a folder
holding files but no marker is not a run's, and its run is skipped (a warning names the files).
A crash record is written only where the run left no result, so a good ``result.json`` is never
overwritten.

**Local pool.** ``workers == 1`` runs in this process. Otherwise each worker is a spawned
process (no fork of a process holding PyBullet, EGL or MAVSDK threads) that starts with
:func:`uasnav.signals.init_worker` (SIGTERM default, SIGINT ignored, death with its parent) and
runs one job at a time, handed over only when it is idle: there is never a queue of runs inside
a worker to keep flying after a stop.

**Signals** (SIGINT and SIGTERM alike). The sweep stops handing out runs, sends SIGTERM to each
worker that is running one (the mission ends ``interrupted`` and writes its folder; the SITL
simulator gets its bounded teardown), stops the idle ones, waits :data:`STOP_GRACE_S` at most,
then kills what is left; the summary of what finished is written. On Ray, outstanding tasks are
cancelled (a running one gets a ``KeyboardInterrupt``: the mission ends ``interrupted``), then
force-cancelled after the same grace.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import logging
import multiprocessing
import multiprocessing.connection
import os
import signal
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from uasnav.errors import ConfigError
from uasnav.missions.results import RESULT_SCHEMA_VERSION, MissionResult, result_status, write_result_json
from uasnav.missions.results_folder import clear_run_folder, write_run_marker
from uasnav.missions.run_lock import MARKER_NAME, Holder, holder_alive, read_marker, run_lock, this_process
from uasnav.missions.sweep_job import SweepJob
from uasnav.signals import StopEvent, init_worker, signals_blocked

_log = logging.getLogger(__name__)

#: how long a stopping sweep waits for its running missions to write their folders
STOP_GRACE_S = 60.0
#: how often the pool looks at its workers and the stop event (seconds)
POLL_S = 0.25

#: what became of a job handed to :func:`execute_job`
JobOutcome = Literal["ran", "interrupted", "busy", "finished", "refused"]
ProgressFn = Callable[[str], None]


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


# --- results of a run folder ------------------------------------------------------------------------


def read_result(run_dir: Path) -> dict[str, Any] | None:
    """The run's result.json of this schema, or None (absent, unreadable, another schema)."""
    try:
        data = json.loads((run_dir / "result.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if not isinstance(data, dict) or data.get("schema_version") != RESULT_SCHEMA_VERSION:
        return None
    return data


def run_finished(run_dir: Path) -> bool:
    """Whether the run has its result: any status but ``interrupted`` (a resume flies that again)."""
    data = read_result(run_dir)
    return data is not None and result_status(data) != "interrupted"


# --- one job ------------------------------------------------------------------------------------------


def write_record(
    run_dir: Path, job: SweepJob, status: str, reason: str, signal_name: str | None = None
) -> None:
    """A result.json for a run that could not write its own (crashed, interrupted, died)."""
    write_result_json(
        run_dir,
        MissionResult(
            mission=job.mission,
            mode=job.mode,
            condition=job.condition,
            seed=job.seed,
            status=status,  # type: ignore[arg-type]
            signal=signal_name,
            reason=reason,
            extra={"start": job.start, "goal": job.goal},
        ),
    )


def execute_job(run_function: str, job: SweepJob, out_dir: str) -> tuple[str, JobOutcome]:
    """Run one job in this process (what each worker calls); returns (job id, what became of it).

    ``busy``: a live process holds the run folder; ``finished``: its result appeared meanwhile;
    ``refused``: the folder holds files that are not a run's (module docstring).
    A signal while the run starts propagates (``KeyboardInterrupt``) once its folder is written.
    """
    function = resolve_function(run_function)
    run_dir = Path(out_dir) / "runs" / job.job_id
    with run_lock(run_dir) as holder:
        if holder is not None:
            _log.warning(
                "run %s is being run by process %d on %s: skipped", job.job_id, holder.pid, holder.host
            )
            return job.job_id, "busy"
        if run_finished(run_dir):
            return job.job_id, "finished"
        try:
            kept = clear_run_folder(run_dir)
        except ConfigError as refusal:
            _log.warning("run %s skipped: %s", job.job_id, refusal)
            return job.job_id, "refused"
        write_run_marker(run_dir, finished=False)
        try:
            return job.job_id, _run_job(function, job, run_dir)
        finally:
            try:
                write_run_marker(run_dir, finished=True, not_ours=kept)
            except OSError as error:  # a full disk: the run's files count by their names then
                _log.warning("could not record the files of run %s: %s", job.job_id, error)


def _run_job(function: Callable[[SweepJob, Path], None], job: SweepJob, run_dir: Path) -> JobOutcome:
    try:
        function(job, run_dir)
    except Exception as error:  # a crashed run is a failed run with a reason, not a lost sweep
        _log.exception("run %s crashed", job.job_id)
        if read_result(run_dir) is None:
            write_record(run_dir, job, "crashed", f"crashed: {type(error).__name__}: {error}")
    except KeyboardInterrupt as interrupt:
        name = signal.Signals(getattr(interrupt, "signum", signal.SIGINT)).name
        if read_result(run_dir) is None:
            write_record(run_dir, job, "interrupted", f"interrupted by {name}", name)
        raise
    data = read_result(run_dir)
    if data is None:
        write_record(run_dir, job, "crashed", "crashed: the run function wrote no result.json")
        return "ran"
    return "interrupted" if result_status(data) == "interrupted" else "ran"


# --- in this process ----------------------------------------------------------------------------------


def run_in_process(
    run_function: str, jobs: Sequence[SweepJob], out_dir: Path, progress: ProgressFn, stop: StopEvent
) -> None:
    """One job after another; a stop ends the loop (the current run writes its folder first)."""
    for job in jobs:
        if stop.is_set():
            return
        try:
            job_id, outcome = execute_job(run_function, job, str(out_dir))
        except KeyboardInterrupt:  # a signal while the run started: its folder says interrupted
            return
        if outcome in ("ran", "interrupted"):
            progress(job_id)


# --- the local worker pool ----------------------------------------------------------------------------


def _worker_main(
    conn: multiprocessing.connection.Connection, parent_pid: int, run_function: str, out_dir: str
) -> None:
    """A pool worker: one job at a time from ``conn``, until None, EOF or a stop."""
    init_worker(parent_pid)
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            try:
                outcome = execute_job(run_function, job, out_dir)
            except KeyboardInterrupt:
                conn.send((job.job_id, "interrupted"))
                return
            conn.send(outcome)
        except OSError:  # the sweep is gone (its folder has the run's result): nobody to tell
            return


@dataclass
class _Worker:
    process: multiprocessing.process.BaseProcess
    conn: multiprocessing.connection.Connection
    job: SweepJob | None = None


class LocalPool:
    """``workers`` spawned processes, each handed one job at a time (module docstring)."""

    def __init__(self, workers: int, run_function: str, out_dir: Path) -> None:
        self._context = multiprocessing.get_context("spawn")
        self._size = workers
        self._run_function = run_function
        self._out_dir = out_dir
        self._workers: list[_Worker] = []

    def _spawn(self) -> _Worker:
        parent, child = self._context.Pipe()
        process = self._context.Process(
            target=_worker_main,
            args=(child, os.getpid(), self._run_function, str(self._out_dir)),
            name="uasnav-sweep-worker",
            daemon=False,
        )
        with signals_blocked():  # the child inherits the mask until init_worker set its handlers
            process.start()
        child.close()
        worker = _Worker(process, parent)
        self._workers.append(worker)
        return worker

    def run(self, jobs: Sequence[SweepJob], progress: ProgressFn, stop: StopEvent) -> None:
        queue = deque(jobs)
        try:
            for _ in range(min(self._size, len(queue))):
                self._spawn()
            while (queue or any(w.job is not None for w in self._workers)) and not stop.is_set():
                for worker in self._workers:
                    if worker.job is None and queue and worker.process.is_alive():
                        worker.job = queue.popleft()
                        worker.conn.send(worker.job)
                self._collect(progress, timeout_s=POLL_S, replace=bool(queue))
        finally:
            self._shutdown(progress, stopping=stop.is_set())

    def _collect(
        self, progress: ProgressFn, *, timeout_s: float, replace: bool, stopped: bool = False
    ) -> None:
        busy = [w for w in self._workers if w.job is not None]
        handles: list[Any] = [w.conn for w in busy] + [w.process.sentinel for w in busy]
        if not handles:
            return
        ready = multiprocessing.connection.wait(handles, timeout=timeout_s)
        for worker in busy:
            if worker.conn in ready:
                try:
                    job_id, outcome = worker.conn.recv()
                except (EOFError, OSError):
                    pass  # it died: the sentinel says so below
                else:
                    worker.job = None
                    if outcome in ("ran", "interrupted"):
                        progress(job_id)
                    continue
            if worker.process.sentinel in ready or not worker.process.is_alive():
                worker.process.join(1.0)
                self._died(worker, progress, stopped=stopped)
                if replace:
                    self._spawn()

    def _died(self, worker: _Worker, progress: ProgressFn, *, stopped: bool = False) -> None:
        """A worker died while running a job: its folder gets a record unless it has a result."""
        job, worker.job = worker.job, None
        if worker in self._workers:
            self._workers.remove(worker)
        if job is None:
            return
        code = worker.process.exitcode
        run_dir = self._out_dir / "runs" / job.job_id
        if read_result(run_dir) is None:
            if stopped and code == -signal.SIGTERM:  # our stop ended a run that had no handler of its own
                write_record(
                    run_dir, job, "interrupted", "interrupted by SIGTERM (its worker stopped)", "SIGTERM"
                )
            else:
                _log.error("the worker running %s died (exit code %s)", job.job_id, code)
                write_record(run_dir, job, "crashed", f"crashed: its worker process died (exit code {code})")
        (run_dir / MARKER_NAME).unlink(missing_ok=True)  # its holder is dead
        progress(job.job_id)

    def _shutdown(self, progress: ProgressFn, *, stopping: bool) -> None:
        """Stop every worker: SIGTERM to the busy ones (when stopping), then None to all; kill after the grace."""
        for worker in self._workers:
            if worker.job is not None and stopping:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(worker.process.pid or 0, signal.SIGTERM)
        deadline = time.monotonic() + STOP_GRACE_S
        while any(w.job is not None for w in self._workers) and time.monotonic() < deadline:
            self._collect(progress, timeout_s=POLL_S, replace=False, stopped=stopping)
        for worker in self._workers:
            with contextlib.suppress(OSError, ValueError):
                worker.conn.send(None)
        for worker in list(self._workers):
            worker.process.join(max(1.0, min(5.0, deadline - time.monotonic())))
            if worker.process.is_alive():
                _log.warning("sweep worker %s did not stop: killing it", worker.process.pid)
                worker.process.kill()
                worker.process.join(5.0)
            if worker.job is not None:
                self._died(worker, progress, stopped=stopping)
            worker.conn.close()
        self._workers.clear()


# --- Ray ----------------------------------------------------------------------------------------------


def run_on_ray(
    run_function: str,
    jobs: Sequence[SweepJob],
    out_dir: Path,
    progress: ProgressFn,
    stop: StopEvent,
    *,
    workers: int,
    address: str | None,
) -> None:
    """Each job a Ray task; a stop cancels the outstanding ones (see the module docstring)."""
    try:
        import ray
    except ImportError:
        raise ConfigError("backend 'ray' needs the ray extra: pip install 'uasnav[ray]'") from None
    import sys

    started_here = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            # A local instance: workers import the same modules as this process.
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                log_to_driver=False,
                runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}},
            )
        started_here = True
    stop.reinstall()  # ray.init installs its own SIGTERM handler in the driver
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(execute_job)
        pending = [remote.remote(run_function, job, str(out_dir.resolve())) for job in jobs]
        while pending and not stop.is_set():
            done, pending = ray.wait(pending, num_returns=1, timeout=POLL_S)
            for ref in done:
                _ray_outcome(ray, ref, progress)
        if pending:
            _log.warning("stopping: cancelling %d outstanding Ray tasks", len(pending))
            for ref in pending:
                ray.cancel(ref, force=False)  # a running task gets KeyboardInterrupt: it writes its folder
            deadline = time.monotonic() + STOP_GRACE_S
            while pending and time.monotonic() < deadline:
                done, pending = ray.wait(pending, num_returns=len(pending), timeout=POLL_S)
                for ref in done:
                    _ray_outcome(ray, ref, progress)
            for ref in pending:
                ray.cancel(ref, force=True)
    finally:
        if started_here:
            ray.shutdown()


def _ray_outcome(ray: Any, ref: Any, progress: ProgressFn) -> None:
    try:
        job_id, outcome = ray.get(ref)
    except Exception as error:  # cancelled, or its worker died: the folder says what it could
        _log.warning("a Ray task ended without an outcome: %s", type(error).__name__)
        return
    if outcome in ("ran", "interrupted"):
        progress(job_id)


__all__ = [
    "MARKER_NAME",
    "STOP_GRACE_S",
    "Holder",
    "JobOutcome",
    "LocalPool",
    "execute_job",
    "holder_alive",
    "read_marker",
    "read_result",
    "resolve_function",
    "run_finished",
    "run_in_process",
    "run_lock",
    "run_on_ray",
    "this_process",
    "write_record",
]
