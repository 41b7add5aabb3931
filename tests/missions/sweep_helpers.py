"""A cheap, deterministic run function for sweep tests (imported by worker processes).

It writes a real result.json whose outcome is a pure function of the job (seed and condition), so
that two executors must produce the same table; it also records the worker's process id, which
lets the tests check that the runs really were spread over processes.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from uasnav.missions.results import MissionResult, write_result_json
from uasnav.missions.sweep import SweepJob


def deterministic_run(job: SweepJob, run_dir: Path) -> None:
    digest = int(hashlib.sha256(job.job_id.encode()).hexdigest(), 16)
    error_m = (digest % 500) / 100.0  # 0 .. 5 m
    result = MissionResult(
        mission=job.mission,
        mode=job.mode,
        condition=job.condition,
        seed=job.seed,
        success=error_m < 3.0,
        reached_goal=True,
        final_error_m=error_m,
        path_ratio=1.0 + (digest % 7) / 100.0,
        reason="synthetic",
        extra={"pid": os.getpid()},
    )
    write_result_json(run_dir, result)


def crashing_run(job: SweepJob, run_dir: Path) -> None:
    raise RuntimeError(f"boom in {job.job_id}")


def slow_run(job: SweepJob, run_dir: Path) -> None:
    """A run that takes ``SWEEP_RUN_S`` seconds (default 30) unless a stop signal ends it first.

    Like a mission run: SIGINT/SIGTERM end it ``interrupted`` with its folder written. Each start
    is appended to ``<sweep>/executions.log`` (job id and pid), and ``started`` marks its folder,
    so that tests can count executions and wait for runs to be under way.
    """
    import time

    from uasnav.signals import stop_on_signals

    with (run_dir.parent.parent / "executions.log").open("a", encoding="utf-8") as log:
        log.write(f"{job.job_id} {os.getpid()}\n")
    (run_dir / "started").write_text(str(os.getpid()), encoding="utf-8")
    with stop_on_signals() as stop:
        deadline = time.monotonic() + float(os.environ.get("SWEEP_RUN_S", "30"))
        while not stop.is_set() and time.monotonic() < deadline:
            time.sleep(0.05)
    interrupted = stop.signal_name is not None
    write_result_json(
        run_dir,
        MissionResult(
            mission=job.mission,
            mode=job.mode,
            condition=job.condition,
            seed=job.seed,
            success=not interrupted,
            status="interrupted" if interrupted else "success",
            signal=stop.signal_name,
            reason=f"interrupted by {stop.signal_name}" if interrupted else "synthetic",
            extra={"pid": os.getpid()},
        ),
    )


def run_with_scratch(job: SweepJob, run_dir: Path) -> None:
    """:func:`deterministic_run`, leaving a uniquely named file in ``scratch/`` as well: a run
    flown again must find the earlier attempt's scratch gone (and nothing else)."""
    import uuid

    (run_dir / "scratch").mkdir(exist_ok=True)
    (run_dir / "scratch" / f"{uuid.uuid4().hex}.bin").write_bytes(b"scratch")
    deterministic_run(job, run_dir)
