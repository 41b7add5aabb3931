"""Running ``uasnav`` commands as a user does, and checking what they leave behind.

* :class:`UasnavProcess`: ``uasnav -v ...`` as a subprocess in its own session, its stderr read
  by a thread into lines, so a test can wait for a point in the run's own log (e.g. the
  navigator's "arrived over" lines) before it sends a signal;
* :func:`descendants` walks ``/proc`` for the process tree under a pid;
  :func:`processes_holding` for processes with a file under a folder open;
* :func:`sigterm_once_locked`: a SIGTERM the moment a command has locked its results folder.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

#: the mission on a 3 x 3 block with four steps: r2c0 -> r0c2 (five landmarks on the way)
CORNER_TO_CORNER = [
    "world_overrides={area_width_m: 120.0, area_height_m: 90.0, grid: {rows: 3, cols: 3}}",
    "start=r2c0",
    "goal=r0c2",
    "policy.kind=oracle",
    "time_limit_s=300",
    "sim.params={MPC_TKO_SPEED: 3.0, MPC_Z_VEL_MAX_DN: 3.0, MPC_LAND_SPEED: 1.5}",
]


def _parent_of(pid: int) -> int | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat.rsplit(")", 1)[1].split()[1])


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def descendants(pid: int) -> list[int]:
    """Every live process whose chain of parents leads to ``pid``."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            parent = _parent_of(int(entry))
            if parent is not None:
                parents[int(entry)] = parent
    found: list[int] = []
    frontier = [pid]
    while frontier:
        current = frontier.pop()
        children = [child for child, parent in parents.items() if parent == current]
        found.extend(children)
        frontier.extend(children)
    return [p for p in found if _alive(p)]


def processes_holding(folder: Path) -> list[int]:
    """Live processes with a file under ``folder`` open (what an orphan writing logs would show)."""
    root = str(folder.resolve())
    holders = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            fds = os.listdir(f"/proc/{entry}/fd")
        except OSError:
            continue
        for fd in fds:
            try:
                target = os.readlink(f"/proc/{entry}/fd/{fd}")
            except OSError:
                continue
            if target.startswith(root + os.sep):
                holders.append(int(entry))
                break
    return [p for p in holders if _alive(p)]


def wait_gone(pids: Sequence[int], timeout_s: float) -> list[int]:
    """Wait until none of ``pids`` runs (bounded); the ones still running."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        left = [p for p in pids if _alive(p)]
        if not left:
            return []
        time.sleep(0.1)
    return [p for p in pids if _alive(p)]


class UasnavProcess:
    """``uasnav -v ARGS`` with its stderr collected line by line (see the module docstring)."""

    def __init__(
        self, args: Sequence[str], *, cwd: Path | None = None, env: dict[str, str] | None = None
    ) -> None:
        self.args = list(args)
        self.lines: list[str] = []
        self.process = subprocess.Popen(
            [sys.executable, "-m", "uasnav.cli", "-v", *self.args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=cwd,
            env={**os.environ, **(env or {})},
            start_new_session=True,  # the test's signals are the only ones it gets
        )
        self.stdout_lines: list[str] = []
        self._readers = [
            threading.Thread(target=self._read, args=(self.process.stderr, self.lines), daemon=True),
            threading.Thread(target=self._read, args=(self.process.stdout, self.stdout_lines), daemon=True),
        ]
        for reader in self._readers:
            reader.start()

    @staticmethod
    def _read(stream: Any, into: list[str]) -> None:
        for line in stream:
            into.append(line.rstrip("\n"))

    @property
    def pid(self) -> int:
        return self.process.pid

    def wait_for(self, predicate: Callable[[list[str]], bool], timeout_s: float, what: str) -> None:
        """Until ``predicate(lines)``; AssertionError with the log's tail after ``timeout_s`` or an exit."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate(self.lines):
                return
            if self.process.poll() is not None:
                break
            time.sleep(0.05)
        tail = "\n".join(self.lines[-30:])
        raise AssertionError(
            f"{what}: not seen within {timeout_s:.0f} s (exit {self.process.poll()}):\n{tail}"
        )

    def count(self, text: str) -> int:
        return sum(text in line for line in self.lines)

    def send(self, signum: int) -> None:
        os.kill(self.pid, signum)

    def finish(self, timeout_s: float) -> int:
        """Its exit code (it is killed, and the test fails, after ``timeout_s``)."""
        try:
            self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(self.pid, signal.SIGKILL)
            self.process.wait(10)
            raise AssertionError(
                f"uasnav {' '.join(self.args[:3])} still ran {timeout_s:.0f} s after the signal:\n"
                + "\n".join(self.lines[-30:])
            ) from None
        for reader in self._readers:
            reader.join(10.0)
        return self.process.returncode

    def kill_tree(self) -> None:
        """Clean-up of a failed test: SIGKILL everything left under it."""
        for pid in [*descendants(self.pid), self.pid]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        if self.process.poll() is None:
            self.process.wait(10)


def sigterm_once_locked(args: list[str], out: Path, *, start_timeout_s: float = 240.0) -> None:
    """Run ``uasnav args``, SIGTERM it the moment ``out`` is locked (its ``running.json``); it must
    end 143 with the lock released. Its record is the test's to check."""
    run = UasnavProcess(args)
    try:
        deadline = time.monotonic() + start_timeout_s
        while (
            not (out / "running.json").exists() and run.process.poll() is None and time.monotonic() < deadline
        ):
            time.sleep(0.002)
        assert (out / "running.json").exists(), "\n".join(run.lines)
        run.send(signal.SIGTERM)
        assert run.finish(120.0) == 128 + signal.SIGTERM, "\n".join(run.lines)
    finally:
        run.kill_tree()
    assert not (out / "running.json").exists(), "the lock is released"
