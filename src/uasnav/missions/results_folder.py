"""Where a run's results go (``--out``): checked before anything starts, never mixed with an earlier run.

* :func:`check_out_path`: ``--out`` must name a folder that can be written: not a file, not under
  ``/proc``, ``/sys`` or ``/dev``, with a creatable parent. A :class:`~uasnav.errors.ConfigError`
  (one line, exit 2) otherwise.
* :func:`results_folder` is where a run writes. A new or empty folder is used as it is. A folder
  holding an earlier run (its ``result.json`` or ``mission.yaml``) is refused, unless ``force``:
  then the new run is written into a fresh hidden sibling folder and swapped in when it is
  written (two renames), so that its files never sit beside the old run's (issue 11: a failed
  run's ``result.json`` next to the old ``camera.mp4`` and ``ground_truth.csv``), and a run
  killed before it finished leaves the earlier one as it was. A folder holding anything else
  is refused even with ``force``: replacing it would delete files that are not a run's.

The choice (refuse, or swap in atomically with ``--force``) is documented in docs/missions.md.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from uasnav.errors import ConfigError

_log = logging.getLogger(__name__)

#: files whose presence marks a folder as holding a run's results
RUN_MARKERS = ("result.json", "mission.yaml")
#: pseudo file systems no result belongs in
SYSTEM_ROOTS = (Path("/proc"), Path("/sys"), Path("/dev"))


def check_out_path(path: str | Path, *, option: str = "--out") -> Path:
    """``path`` as a results folder (see the module docstring); ConfigError naming ``option`` otherwise."""
    out = Path(path).expanduser()
    resolved = out.resolve()
    for root in SYSTEM_ROOTS:
        if resolved == root or root in resolved.parents:
            raise ConfigError(
                f"{option} {str(path)!r} is under {root}, a system file system; give a folder of your own"
            )
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{option} {str(path)!r} is a file, not a folder; give a folder for the results")
    parent = next((p for p in resolved.parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise ConfigError(f"{option} {str(path)!r}: {parent} is a file, so no folder can be made there")
    if parent is not None and not os.access(parent if not out.exists() else out, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {str(path)!r}: no permission to write there")
    return out


def holds_run(folder: Path) -> bool:
    """Whether ``folder`` holds the results of an earlier run."""
    return any((folder / name).exists() for name in RUN_MARKERS)


@contextlib.contextmanager
def results_folder(path: str | Path, *, force: bool = False, option: str = "--out") -> Iterator[Path]:
    """The folder a run writes into (module docstring); an earlier run is replaced only once this one is written."""
    out = check_out_path(path, option=option)
    if out.is_dir() and any(out.iterdir()):
        if not holds_run(out):
            raise ConfigError(
                f"{option} {str(path)!r} is a folder that holds other files, not a run's results; "
                "give a new or empty folder"
            )
        if not force:
            raise ConfigError(
                f"{option} {str(path)!r} holds an earlier run ({', '.join(n for n in RUN_MARKERS if (out / n).exists())}); "
                "choose another folder, or pass --force to replace it once the new run is written"
            )
        yield from _swapped_in(out)
        return
    yield out  # new or empty: the run creates it


def _swapped_in(out: Path) -> Iterator[Path]:
    """Write into a fresh sibling folder; replace ``out`` with it at the end (also after an error)."""
    staging = out.parent / f".{out.name}.new-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        yield staging
    finally:
        if holds_run(staging):
            old = out.parent / f".{out.name}.old-{os.getpid()}"
            shutil.rmtree(old, ignore_errors=True)
            os.rename(out, old)
            os.rename(staging, out)
            shutil.rmtree(old, ignore_errors=True)
            _log.info("replaced the earlier run in %s", out)
        else:  # the new run wrote nothing: the earlier one stays
            shutil.rmtree(staging, ignore_errors=True)


__all__ = ["RUN_MARKERS", "check_out_path", "holds_run", "results_folder"]
