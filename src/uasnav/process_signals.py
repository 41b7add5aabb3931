"""Signals across processes: pool workers never inherit the parent's handlers.

A forked child starts with its parent's Python signal handlers. When the parent has installed a
handler that only sets a stop flag (as ``uasnav sim`` does for a clean shutdown), a forked pool
worker ignores SIGTERM the same way, and ``multiprocessing.Pool.terminate()`` then waits
forever for it (issue 11: the first ``uasnav sim --world residential-block`` hung while
building the world). So every process uasnav forks for work starts with
:func:`init_worker`:

* SIGTERM -> default action (``Pool.terminate()`` ends the worker at once);
* SIGINT -> ignored: Ctrl-C reaches the whole process group, and the parent decides (it
  raises, leaves its ``with Pool`` block, which terminates the workers). A worker that died of
  Ctrl-C on its own would lose its task and leave ``Pool.imap`` waiting for it forever;
* the parent's death delivers SIGTERM (Linux ``PR_SET_PDEATHSIG``): no orphan keeps rendering
  after a ``kill -9`` of its parent.

Fork with :func:`signals_blocked` around it, so that no signal can arrive between the fork and
:func:`init_worker` (while the child would still run the parent's handler); the worker unblocks
them once its own handlers are set.

:class:`SignalInterrupt` is what a command raises from its handler while it is still starting
up (building a world, say), so that the start-up unwinds like Ctrl-C; the CLI exits with
``128 + signal number``.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import logging
import os
import signal
import sys
from collections.abc import Iterator

logger = logging.getLogger(__name__)

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_PR_SET_PDEATHSIG = 1


class SignalInterrupt(KeyboardInterrupt):
    """SIGINT or SIGTERM received while a command was starting; unwinds like Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def signals_blocked() -> Iterator[None]:
    """Block SIGINT and SIGTERM in this thread meanwhile (pending ones arrive on exit).

    Threads started meanwhile (e.g. a pool's handler threads) keep them blocked for good, which
    is harmless: Python runs signal handlers on the main thread only.
    """
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def die_with_parent(parent_pid: int, signum: int = signal.SIGTERM) -> None:
    """Have the kernel send ``signum`` to this process when its parent dies (Linux only).

    ``parent_pid`` is the parent's pid as the parent saw it before forking: if it died before
    the request took effect, this process ends now.
    """
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, signum, 0, 0, 0) != 0:
            logger.debug("prctl(PR_SET_PDEATHSIG) failed: errno %d", ctypes.get_errno())
    except OSError as error:  # pragma: no cover - no libc: nothing to ask
        logger.debug("no prctl: %s", error)
        return
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os.kill(os.getpid(), signum)


def init_worker(parent_pid: int) -> None:
    """First thing in a forked worker (a ``Pool`` initializer): see the module docstring."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent_pid)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)


__all__ = ["SignalInterrupt", "die_with_parent", "init_worker", "signals_blocked"]
