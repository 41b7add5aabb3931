"""Run-folder locks: one process writes a run folder at a time (sweep runs and ``mission run --out``).

A folder being written holds an in-progress marker, ``running.json``: the pid of the process
writing it, that process's start time (``/proc/<pid>/stat`` field 22, in clock ticks since boot)
and the boot id, so that a reused pid is never taken for the writer's; and the host. A marker
that names a live process refuses the folder to everyone else (a sweep skips the run; ``uasnav
mission run`` exits 2 naming the process); a marker of a dead process (a ``kill -9``, a crash)
is stale and taken over. Markers are read and written under an ``flock`` of the folder, so two
processes started together cannot both take it. A marker from another host is taken as live
(its process cannot be checked from here): delete it once that run is known to be dead.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import os
import socket
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

_log = logging.getLogger(__name__)

#: the in-progress marker inside a folder being written
MARKER_NAME = "running.json"


@dataclass(frozen=True)
class Holder:
    """Who runs a run folder (the content of its marker)."""

    pid: int
    start_ticks: int
    boot_id: str
    host: str
    started_utc: str = ""


def _boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:  # pragma: no cover - not Linux
        return ""


def _start_ticks(pid: int) -> int | None:
    """When process ``pid`` started (clock ticks since boot); None if it is gone or a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()  # after "pid (comm)": state is field 3
    if fields[0] in ("Z", "X"):
        return None
    return int(fields[19])  # field 22 of stat(5)


def this_process() -> Holder:
    import datetime as dt

    pid = os.getpid()
    return Holder(
        pid=pid,
        start_ticks=_start_ticks(pid) or 0,
        boot_id=_boot_id(),
        host=socket.gethostname(),
        started_utc=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    )


def holder_alive(holder: Holder) -> bool:
    """Whether the marker's process still runs (another host's: assumed so)."""
    if holder.host != socket.gethostname():
        return True
    if holder.boot_id != _boot_id():
        return False
    return _start_ticks(holder.pid) == holder.start_ticks


def _read_holder(marker: Path) -> Holder | None:
    try:
        data = json.loads(marker.read_text(encoding="utf-8"))
        return Holder(**data)
    except FileNotFoundError:
        return None
    except (OSError, ValueError, TypeError):  # garbage: nobody can hold it
        return Holder(pid=0, start_ticks=0, boot_id="", host=socket.gethostname())


@contextlib.contextmanager
def folder_locked(run_dir: Path) -> Iterator[None]:
    """An exclusive ``flock`` of the folder meanwhile (what makes a check-then-mark of it atomic)."""
    fd = os.open(run_dir, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the flock


def read_marker(run_dir: Path) -> Holder | None:
    return _read_holder(run_dir / MARKER_NAME)


@contextlib.contextmanager
def run_lock(run_dir: Path) -> Iterator[Holder | None]:
    """Hold ``run_dir`` for this process meanwhile: yields the live holder that refused it, or None.

    See the module docstring. The marker is removed on the way out (only if still ours).
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    marker = run_dir / MARKER_NAME
    me = this_process()
    with folder_locked(run_dir):
        holder = _read_holder(marker)
        if holder is not None and holder.pid != me.pid and holder_alive(holder):
            yield holder
            return
        if holder is not None and holder.pid != me.pid:
            _log.warning("%s: taking over the marker of process %d, which is gone", run_dir, holder.pid)
        tmp = marker.with_suffix(".tmp")
        tmp.write_text(json.dumps(asdict(me)) + "\n", encoding="utf-8")
        tmp.replace(marker)
    try:
        yield None
    finally:
        with folder_locked(run_dir):
            if _read_holder(marker) == me:
                marker.unlink(missing_ok=True)


__all__ = [
    "MARKER_NAME",
    "Holder",
    "folder_locked",
    "holder_alive",
    "read_marker",
    "run_lock",
    "this_process",
]
