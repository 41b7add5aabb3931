"""Signals are part of the interface: SIGINT, SIGTERM and SIGHUP end a run the same way, and no
child process outlives or ignores them.

SIGHUP (the terminal was closed, or an ssh session dropped) is a stop like SIGTERM: its default
action would kill a mission at once, without its ``result.json``, with an unfinalised
``camera.mp4`` and no ``ground_truth.csv``. This module is the one place that says which signals
stop a command (:data:`STOP_SIGNALS`).

* :func:`stop_on_signals`: each of them sets one stop event that a long-running command polls (the
  simulator loop, the navigator's operator stop), so that results are written and children ended
  by the code that owns them, not by an exception at an arbitrary line. While the command is
  still starting up (building a world on first use, say) it may ask for the signal to unwind at
  once instead: :class:`SignalInterrupt` (a ``KeyboardInterrupt``; the CLI exits with
  ``128 + signal number``) until it calls ``stop.started()``. Outside the main thread (where
  Python cannot install handlers) the event is returned unarmed.
* Stop scopes nest: a signal sets the innermost scope's event and every enclosing one (a sweep
  running a mission in its own process stops starting runs when the mission is interrupted).
  Only the first signal unwinds a command that is starting; later ones only set the events, so
  the bounded teardown the first one started is not cut short.
* Process pools never inherit the parent's handlers. A forked child starts with its parent's
  Python signal handlers; when that handler only sets a stop flag, a forked pool worker ignores
  SIGTERM the same way and ``multiprocessing.Pool.terminate()`` waits forever for it (issue 11:
  the first ``uasnav sim --world residential-block`` hung while building the world). So every
  process uasnav forks for work starts with :func:`init_worker`: SIGTERM -> default action
  (``Pool.terminate()`` ends the worker at once); SIGINT -> ignored (Ctrl-C reaches the whole
  process group and the parent decides: it raises, leaves its ``with Pool`` block, which
  terminates the workers; a worker that died of Ctrl-C on its own would lose its task and leave
  ``Pool.imap`` waiting forever); the parent's death delivers SIGTERM (Linux
  ``PR_SET_PDEATHSIG``): no orphan keeps working after a ``kill -9`` of its parent. Fork inside
  :func:`signals_blocked`, so that no signal can arrive between the fork and
  :func:`init_worker`; the worker unblocks them once its own handlers are set.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import faulthandler
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

logger = logging.getLogger(__name__)

#: the signals that stop a long-running command (the first one received is the one reported)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class SignalInterrupt(KeyboardInterrupt):
    """A stop signal (SIGINT, SIGTERM, SIGHUP) received while a command was starting; unwinds like Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class StopEvent(threading.Event):
    """Set by a stop signal; see :func:`stop_on_signals`. ``signum``: the first signal received."""

    def __init__(self, *, interrupt_while_starting: bool, outer: StopEvent | None = None) -> None:
        super().__init__()
        # The handler sets the event in the main thread, which may already be inside set() (a
        # signal during the handler of another): with Event's plain Lock the nested set() waits
        # for itself forever (a simulator whose agent died stayed alive so). Reentrant, it cannot.
        self._cond = threading.Condition(threading.RLock())
        self._interrupting = interrupt_while_starting
        self._outer = outer
        self.signum: int | None = None

    @property
    def signal_name(self) -> str | None:
        """``"SIGTERM"``, ``"SIGINT"`` ... (None before any signal)."""
        return None if self.signum is None else signal.Signals(self.signum).name

    def started(self) -> None:
        """Start-up is over: from now on a signal only sets the event."""
        self._interrupting = False

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Meanwhile a signal only sets the event; one that would have unwound the start-up
        unwinds when the block ends. (Masking the signals cannot do this: the kernel gives a
        process's signal to any thread that does not mask it, and Python runs the handler.)"""
        interrupting, before = self._interrupting, self.signum
        self._interrupting = False
        try:
            yield
        finally:
            self._interrupting = interrupting
        if interrupting and before is None and self.signum is not None:
            self._interrupting = False
            raise SignalInterrupt(self.signum)

    def reinstall(self) -> None:
        """Make this event the handler of the stop signals again (after a library replaced it,
        e.g. ``ray.init``); the scope still restores the handlers it found on exit."""
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                signal.signal(sig, self._on_signal)

    def stop(self, signum: int) -> None:
        """What a signal does, minus the unwinding: set this event and every enclosing one."""
        if self.signum is None:
            self.signum = signum
        self.set()
        if self._outer is not None:
            self._outer.stop(signum)

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.stop(signum)
        if self._interrupting:
            self._interrupting = False  # only the first signal unwinds (see the module docstring)
            raise SignalInterrupt(signum)


@contextlib.contextmanager
def stop_on_signals(
    signals: tuple[signal.Signals, ...] = STOP_SIGNALS, *, interrupt_while_starting: bool = False
) -> Iterator[StopEvent]:
    """An event set by any of ``signals`` while the block runs; the previous handlers come back after.

    With ``interrupt_while_starting``, a signal before ``stop.started()`` also raises
    :class:`SignalInterrupt`, so a start-up that takes long unwinds at once.
    """
    if threading.current_thread() is not threading.main_thread():
        yield StopEvent(interrupt_while_starting=False)
        return
    enclosing = getattr(signal.getsignal(signals[0]), "__self__", None)
    stop = StopEvent(
        interrupt_while_starting=interrupt_while_starting,
        outer=enclosing if isinstance(enclosing, StopEvent) else None,
    )
    previous = {sig: signal.signal(sig, stop._on_signal) for sig in signals}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


_PR_SET_PDEATHSIG = 1


@contextlib.contextmanager
def signals_blocked() -> Iterator[None]:
    """Block the stop signals in this thread meanwhile (pending ones arrive on exit).

    Threads started meanwhile (e.g. a pool's handler threads) keep them blocked for good, which
    is harmless: Python runs signal handlers on the main thread only.
    """
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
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


def watch_parent(parent_pid: int, stop: StopEvent, *, interval_s: float = 0.5) -> threading.Thread:
    """Stop (as SIGTERM would) once ``parent_pid`` is no longer this process's parent.

    The portable half of :func:`die_with_parent`: it also covers platforms without
    ``PR_SET_PDEATHSIG``. A daemon thread polls ``os.getppid()`` every ``interval_s``.
    """

    def watch() -> None:
        while not stop.wait(interval_s):
            if os.getppid() != parent_pid:
                logger.warning("parent process %d is gone: stopping", parent_pid)
                stop.stop(signal.SIGTERM)
                return

    thread = threading.Thread(target=watch, name="parent-watch", daemon=True)
    thread.start()
    return thread


def end_within_deadline_once_stopped(
    stop: threading.Event, deadline_s: float, *, parent_pid: int | None = None, poll_s: float = 0.25
) -> threading.Thread:
    """Once ``stop`` is set (or ``parent_pid`` is no longer this process's parent), end this
    process ``deadline_s`` later if it is still running.

    A last resort against a teardown that hangs: faulthandler's watchdog is a C thread, so it
    writes every Python thread's stack to stderr and exits (code 1) even when the main thread
    never returns from a C call. The watch polls ``is_set()`` and the parent pid, taking no lock
    a stuck thread could hold.
    """

    def watch() -> None:
        while not (stop.is_set() or (parent_pid is not None and os.getppid() != parent_pid)):
            time.sleep(poll_s)
        faulthandler.dump_traceback_later(deadline_s, exit=True)

    thread = threading.Thread(target=watch, name="stop-deadline", daemon=True)
    thread.start()
    return thread


def init_worker(parent_pid: int) -> None:
    """First thing in a forked worker (a ``Pool`` initializer): see the module docstring."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    # A hang-up, like Ctrl-C, reaches the whole process group: the parent decides.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    die_with_parent(parent_pid)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


def signal_exit_code(signal_name: str | None) -> int | None:
    """128 + the signal's number for a run the named signal ended (as the shell reports it), else None."""
    if signal_name is not None and signal_name in signal.Signals.__members__:
        return 128 + int(signal.Signals[signal_name])
    return None


__all__ = [
    "STOP_SIGNALS",
    "SignalInterrupt",
    "StopEvent",
    "die_with_parent",
    "end_within_deadline_once_stopped",
    "init_worker",
    "signal_exit_code",
    "signals_blocked",
    "stop_on_signals",
    "watch_parent",
]
