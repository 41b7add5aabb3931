"""Thread counts for the recogniser's libraries (torch, OpenCV, BLAS), chosen by measurement.

On 2 cores shared with the simulator, more threads than free cores make every library spin
against the other process: XFeat ran 7x slower with 2 torch threads than with 1 on a loaded
machine (issue 12). ``benchmarks/vision_threads.py`` measures a decision's latency for each
setting with the other core busy and on idle cores; :data:`AGENT_THREADS` is the measured
choice (docs/vision-benchmark.md, "Threads"). The agent process calls
:func:`configure_agent_threads` once at start-up.

BLAS (numpy's OpenBLAS) can be changed at run time only through ``threadpoolctl`` when it is
installed; otherwise its count is fixed by ``OPENBLAS_NUM_THREADS`` / ``OMP_NUM_THREADS`` in the
environment before numpy is imported, which :func:`configure_agent_threads` sets for child
processes and reports.
"""

from __future__ import annotations

import logging
import os
from typing import Any

from pydantic import Field

from uasnav.config import FrozenModel

logger = logging.getLogger(__name__)

_BLAS_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


class ThreadConfig(FrozenModel):
    """Threads per library for the process that runs the recogniser."""

    torch_threads: int = Field(default=1, ge=1, le=256)
    opencv_threads: int = Field(default=1, ge=0, le=256, description="0: OpenCV runs single-threaded")
    blas_threads: int = Field(default=1, ge=1, le=256)


#: Measured on the 2-core machine with the other core busy (the simulator's share) and idle:
#: docs/vision-benchmark.md, "Threads". One thread each: a second thread never paid for itself
#: with the other core busy, and cost little on idle cores.
AGENT_THREADS = ThreadConfig(torch_threads=1, opencv_threads=1, blas_threads=1)


def _blas_threads() -> int | None:
    try:
        from threadpoolctl import threadpool_info
    except ModuleNotFoundError:
        value = next((os.environ[v] for v in _BLAS_VARIABLES if v in os.environ), None)
        return int(value) if value is not None and value.isdigit() else None
    counts = [int(pool["num_threads"]) for pool in threadpool_info() if pool.get("user_api") == "blas"]
    return max(counts) if counts else None


def thread_settings() -> dict[str, Any]:
    """The thread counts in force: torch, OpenCV and BLAS (None where unknown)."""
    import cv2

    settings: dict[str, Any] = {"opencv_threads": cv2.getNumThreads(), "blas_threads": _blas_threads()}
    try:
        import torch

        settings["torch_threads"] = torch.get_num_threads()
    except ModuleNotFoundError:  # pragma: no cover - torch is a core dependency
        settings["torch_threads"] = None
    return settings


def apply_threads(config: ThreadConfig) -> dict[str, Any]:
    """Set each library's threads in this process (BLAS where threadpoolctl allows); what is in force."""
    import cv2

    cv2.setNumThreads(config.opencv_threads)
    try:
        import torch

        torch.set_num_threads(config.torch_threads)
    except ModuleNotFoundError:  # pragma: no cover - torch is a core dependency
        pass
    for variable in _BLAS_VARIABLES:
        os.environ[variable] = str(config.blas_threads)  # children, and numpy imported later
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=config.blas_threads, user_api="blas")
    except ModuleNotFoundError:
        logger.debug("threadpoolctl not installed: BLAS threads set for child processes only")
    return thread_settings()


def set_threads(threads: int) -> dict[str, Any]:
    """The same count for torch, OpenCV and BLAS (the benchmark's ``--threads``)."""
    return apply_threads(ThreadConfig(torch_threads=threads, opencv_threads=threads, blas_threads=threads))


def configure_agent_threads(config: ThreadConfig | None = None) -> dict[str, Any]:
    """Call once when the agent process starts: the measured :data:`AGENT_THREADS` (or ``config``)."""
    settings = apply_threads(config if config is not None else AGENT_THREADS)
    logger.info("recogniser threads: %s", settings)
    return settings


__all__ = [
    "AGENT_THREADS",
    "ThreadConfig",
    "apply_threads",
    "configure_agent_threads",
    "set_threads",
    "thread_settings",
]
