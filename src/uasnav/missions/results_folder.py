"""Where a run's results go (``--out``): checked before anything starts, never mixed with an earlier run,
never replacing a file uasnav did not write.

* :func:`check_out_path`: ``--out`` must name a folder that can be written: not a file, not under
  ``/proc``, ``/sys`` or ``/dev``, with a creatable parent. A :class:`~uasnav.errors.ConfigError`
  (one line, exit 2) otherwise.
* :func:`results_folder` is where a run writes. It holds the folder's lock meanwhile
  (``run_lock.py``, the sweep's run-folder lock): a second run into the same ``--out`` while the
  first one runs is refused, naming the process. A new or empty folder is used as it is.
* **Which folders are the tool's.** A run marks its folder with :data:`RUN_MARKER`
  (``.uasnav-run``, JSON: the schema, the uasnav version, and, once the run has finished, the
  list of the files it wrote). Only a marked folder is an earlier run. ``--force`` replaces an
  earlier run, and only when every file in it is one the run recorded (a run that never
  finished, e.g. a ``kill -9``, recorded none: then only the names a run writes count as its
  own); anything else is refused, and the refusal names the files that are not the run's (a
  user's ``mission.yaml``, notes, sources). The new run is written into a fresh hidden sibling
  folder and swapped in when it is written (two renames), so that its files never sit beside
  the old run's (issue 11), and a run killed before it finished leaves the earlier one as it
  was. The old run's files are then deleted by name; a file that appeared meanwhile is kept.
* **Sweeps** (``uasnav sweep --out``) follow the same rule: :func:`check_sweep_folder` accepts a
  new or empty folder, or one marked as a sweep's (``"kind": "sweep"``: a resume); anything else
  is refused naming the files (a user's folder holding a ``sweep.csv``, a mission run's folder).
  An unmarked sweep of an earlier uasnav (its ``sweep.json``, and beside it only the names a
  sweep and its runs write) is resumed, and marked.
  :func:`claim_sweep_folder` marks it before the sweep writes anything. In a sweep's folder the
  sweep owns the names it writes (``sweep.json``, ``sweep.csv``, ``heatmap.png``,
  ``summary.json``, ``runs/``) and leaves other files alone. Each
  run folder ``runs/<id>`` is a run's, marked like a mission run's; before a run is flown again
  :func:`clear_run_folder` deletes only what runs wrote there.

The choice (refuse, or swap in atomically with ``--force``) is documented in docs/missions.md.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import Any, Literal

from uasnav import __version__
from uasnav.errors import ConfigError
from uasnav.missions.run_lock import MARKER_NAME, folder_locked, holder_alive, read_marker, run_lock

_log = logging.getLogger(__name__)

#: the marker a run writes into its folder: what makes a folder an earlier run that --force may replace
RUN_MARKER = ".uasnav-run"
RUN_MARKER_SCHEMA = 1
#: what a marked folder holds: one mission run, or a sweep (its runs under ``runs/``); a marker
#: without a kind is a mission run's
FolderKind = Literal["mission", "sweep"]
#: the names a run writes at the top of its folder (how an unfinished run's files are known)
RUN_PRODUCTS = frozenset(
    {
        RUN_MARKER,
        RUN_MARKER + ".tmp",
        MARKER_NAME,
        Path(MARKER_NAME).with_suffix(".tmp").name,  # run_lock's own temporary
        "result.json",
        "result.json.tmp",
        "mission.yaml",
        "navigation.json",
        "trajectory.png",
        "camera.mp4",
        "camera.srt",
        "locate.csv",
        "replay.csv",
        "replay.png",
        "summary.md",
        "ground_truth.csv",
        "telemetry.tlog",
        "sim.log",
        "sim_config.json",
        "fly.json",
    }
)
#: folders a run writes whole (the simulator's own logs)
RUN_PRODUCT_FOLDERS = ("sim", "overlays")
#: the names a sweep writes at the top of its folder (its runs go under ``runs/``)
SWEEP_PRODUCTS = frozenset({"sweep.json", "sweep.csv", "heatmap.png", "summary.json"})
#: keys every ``sweep.json`` a sweep wrote holds (``SweepSpec.model_dump``): with only a sweep's
#: names beside it, they make an unmarked folder a sweep of a uasnav that did not mark sweeps yet
_SWEEP_JSON_KEYS = frozenset({"mission", "conditions", "seeds", "run_function"})
#: at most this many foreign files are named in a refusal
_NAMED_AT_MOST = 8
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


def read_run_marker(folder: Path) -> dict[str, Any] | None:
    """The folder's :data:`RUN_MARKER` (a mapping), or None when it has none that uasnav wrote."""
    try:
        data = json.loads((folder / RUN_MARKER).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(data, dict) or data.get("written_by") != "uasnav":
        return None
    files = data.get("files")
    if files is not None and not (isinstance(files, list) and all(isinstance(f, str) for f in files)):
        return None
    if data.get("kind", "mission") not in ("mission", "sweep"):
        return None
    return data


def marker_kind(marker: dict[str, Any]) -> FolderKind:
    """What a marked folder holds (a marker written before sweeps were marked: a mission run)."""
    return "sweep" if marker.get("kind") == "sweep" else "mission"


def holds_run(folder: Path) -> bool:
    """Whether ``folder`` holds an earlier run (a folder uasnav marked as its own)."""
    return read_run_marker(folder) is not None


def _files_under(folder: Path, *, at_most: int | None = None) -> list[str]:
    """Every file (and link) under ``folder``, relative, sorted; the lock marker left out.

    ``at_most``: stop once more than that many are found (enough to name them, or to know the
    folder is not empty, without walking a home folder).
    """
    found = []
    for root, dirs, files in os.walk(folder):
        base = Path(root).relative_to(folder)
        for name in files + [d for d in dirs if (Path(root) / d).is_symlink()]:
            rel = (base / name).as_posix()
            if rel != MARKER_NAME:
                found.append(rel)
        if at_most is not None and len(found) > at_most:
            break
    return sorted(found)


def write_run_marker(
    folder: Path, *, finished: bool, kind: FolderKind = "mission", not_ours: Collection[str] = ()
) -> None:
    """Mark ``folder`` as a run's (atomically); ``finished`` records every file in it as the run's,
    except ``not_ours`` (files that were there before the run and are not a run's)."""
    skipped = {RUN_MARKER, RUN_MARKER + ".tmp", *not_ours}
    data = {
        "schema_version": RUN_MARKER_SCHEMA,
        "written_by": "uasnav",
        "uasnav_version": __version__,
        "kind": kind,
        "files": [f for f in _files_under(folder) if f not in skipped] if finished else None,
    }
    tmp = folder / (RUN_MARKER + ".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    tmp.replace(folder / RUN_MARKER)


def foreign_files(folder: Path) -> list[str]:
    """The files under ``folder`` that no run recorded as its own (all of them in an unmarked folder)."""
    marker = read_run_marker(folder)
    files = _files_under(folder)
    if marker is None:
        return files
    recorded = marker["files"]
    if recorded is not None:
        own = {*recorded, RUN_MARKER}
        return [f for f in files if f not in own]
    # An unfinished run (killed before it could record its files): only the names runs write.
    return [f for f in files if not _run_product(f)]


def _run_product(rel: str) -> bool:
    """Whether ``rel`` (relative to a run folder) is a name a run writes."""
    return rel in RUN_PRODUCTS or rel.split("/", 1)[0] in RUN_PRODUCT_FOLDERS


def _named(files: list[str], *, complete: bool = True) -> str:
    """The first files of a refusal; ``complete``: ``files`` is the whole list (else: "and more")."""
    shown = ", ".join(files[:_NAMED_AT_MOST])
    more = len(files) - _NAMED_AT_MOST
    if more > 0:
        return shown + (f" and {more} more" if complete else " and more")
    return shown


def _refusal(out: Path, shown: str, *, force: bool) -> str | None:
    """Why ``out`` may not take a run (module docstring), or None: empty, or an earlier run ``force`` replaces."""
    first = _files_under(out, at_most=_NAMED_AT_MOST)  # never a walk of a whole home folder
    if not first:
        return None
    marker = read_run_marker(out)
    if marker is None:
        return (
            f"{shown} holds files that are not a uasnav run's ({_named(first, complete=False)}); "
            "give a new or empty folder"
        )
    if marker_kind(marker) == "sweep":
        return (
            f"{shown} holds a sweep (uasnav sweep --out), not a mission run; --force never replaces "
            "it: choose another folder"
        )
    files, foreign = _files_under(out), foreign_files(out)
    if foreign:
        return (
            f"{shown} holds an earlier run and files that are not its own ({_named(foreign)}); "
            "--force never deletes them: move them away, or choose another folder"
        )
    if not force:
        names = [n for n in ("result.json", "mission.yaml") if n in files] or files[:1]
        return (
            f"{shown} holds an earlier run ({', '.join(names)}); choose another folder, "
            "or pass --force to replace it once the new run is written"
        )
    return None


@contextlib.contextmanager
def results_folder(path: str | Path, *, force: bool = False, option: str = "--out") -> Iterator[Path]:
    """The folder a run writes into (module docstring); an earlier run is replaced only once this one is written."""
    out = check_out_path(path, option=option)
    shown = f"{option} {str(path)!r}"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(f"{shown}: cannot create the folder ({error.strerror or error})") from None
    writer = read_marker(out)
    if writer is None or not holder_alive(writer):  # a live writer is named under the lock below
        refusal = _refusal(out, shown, force=force)  # before the lock: nothing written into a refused folder
        if refusal is not None:
            raise ConfigError(refusal)
    with run_lock(out) as holder:
        if holder is not None:
            raise ConfigError(
                f"{shown} is being written by another run (process {holder.pid} on {holder.host}, "
                f"started {holder.started_utc or 'earlier'}); wait for it to finish, or choose another folder"
            )
        refusal = _refusal(out, shown, force=force)  # again under the lock: the folder may have changed
        if refusal is not None:
            raise ConfigError(refusal)
        if not _files_under(out, at_most=1):
            write_run_marker(out, finished=False)
            try:
                yield out
            finally:
                _finish_marker(out)
            return
        yield from _swapped_in(out)


def _finish_marker(folder: Path) -> None:
    try:
        write_run_marker(folder, finished=True)
    except OSError as error:  # a full disk: the run reports its unwritten products itself
        _log.warning("could not record the run's files in %s: %s", folder / RUN_MARKER, error)


def _swapped_in(out: Path) -> Iterator[Path]:
    """Write into a fresh sibling folder; replace ``out`` with it at the end (also after an error)."""
    staging = out.parent / f".{out.name}.new-{os.getpid()}"
    if staging.exists() and read_run_marker(staging) is not None:
        shutil.rmtree(staging, ignore_errors=True)  # this pid's own leftover staging folder
    staging.mkdir()
    write_run_marker(staging, finished=False)
    try:
        yield staging
    finally:
        _finish_marker(staging)
        if (staging / "result.json").exists() or (staging / "mission.yaml").exists():
            old = out.parent / f".{out.name}.old-{os.getpid()}"
            os.rename(out, old)
            os.rename(staging, out)
            _remove_run(old)
            _log.info("replaced the earlier run in %s", out)
        else:  # the new run wrote nothing: the earlier one stays
            _remove_run(staging)


def _delete_run_files(folder: Path) -> list[str]:
    """Delete a run folder's own files by name (then the folders they emptied, never ``folder``);
    the files kept because they are not the run's (all of them in an unmarked folder)."""
    files, foreign = _files_under(folder), foreign_files(folder)
    for rel in sorted(set(files) - set(foreign)):
        with contextlib.suppress(FileNotFoundError, IsADirectoryError):
            (folder / rel).unlink()
    _remove_empty_folders(folder)
    return foreign


def _remove_empty_folders(folder: Path) -> None:
    """Remove the empty folders under ``folder`` (deepest first; never ``folder`` itself)."""
    for root, _dirs, _files in sorted(os.walk(folder, topdown=False), key=lambda t: -len(t[0])):
        if Path(root) != folder:
            with contextlib.suppress(OSError):
                os.rmdir(root)  # only when empty


def _remove_run(folder: Path) -> None:
    """Delete a run folder's own files by name (then its empty folders); anything else is kept."""
    _delete_run_files(folder)
    with contextlib.suppress(FileNotFoundError):
        (folder / MARKER_NAME).unlink()
    with contextlib.suppress(OSError):
        os.rmdir(folder)  # only when empty
    if folder.exists():
        _log.warning("kept %s: it holds files that are not the run's", folder)


def clear_run_folder(folder: Path) -> list[str]:
    """Empty a run folder of what runs wrote there, before a run is flown in it again (a sweep's
    ``runs/<id>``); returns the files kept, which are not a run's. The lock marker stays.

    An unmarked folder (a sweep's run from before runs were marked) counts only the names a run
    writes as its own; one holding anything else is refused (ConfigError naming those files):
    nothing in it is known to be a run's, and the new run would write over it.
    """
    if read_run_marker(folder) is None:
        files = _files_under(folder)
        foreign = [f for f in files if not _run_product(f)]
        if foreign:
            raise ConfigError(
                f"run folder {str(folder)!r} holds files that are not a uasnav run's ({_named(foreign)}); "
                "move them away to run it"
            )
        for rel in files:
            with contextlib.suppress(FileNotFoundError, IsADirectoryError):
                (folder / rel).unlink()
        _remove_empty_folders(folder)
        return []
    kept = _delete_run_files(folder)
    if kept:
        _log.warning("%s: kept %s (not a run's)", folder, _named(kept))
    return kept


def _not_a_sweeps(out: Path) -> tuple[list[str], bool]:
    """The files in an unmarked, non-empty ``out`` that make it no sweep, and whether that list is
    complete. None of them: a sweep of a uasnav that did not mark sweeps yet (a ``sweep.json`` it
    wrote, and beside it only names a sweep writes). Without such a ``sweep.json`` the first few."""
    try:
        spec = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        spec = None
    if not (isinstance(spec, dict) and spec.keys() >= _SWEEP_JSON_KEYS):
        return _files_under(out, at_most=_NAMED_AT_MOST), False  # never a walk of a home folder

    def sweeps(rel: str) -> bool:
        parts = rel.split("/", 2)
        return rel in SWEEP_PRODUCTS or (
            len(parts) == 3 and parts[0] == "runs" and (parts[2] == MARKER_NAME or _run_product(parts[2]))
        )

    return [f for f in _files_under(out) if not sweeps(f)], True


def check_sweep_folder(path: str | Path, *, option: str = "--out") -> Path:
    """``path`` as a sweep's folder (module docstring), checked without writing anything:
    new, empty, or an earlier sweep's (a resume); ConfigError naming what is in it otherwise."""
    out = check_out_path(path, option=option)
    if not out.is_dir():
        return out
    shown = f"{option} {str(path)!r}"
    marker = read_run_marker(out)
    if marker is not None and marker_kind(marker) == "sweep":
        return out
    if marker is not None:
        raise ConfigError(
            f"{shown} holds a mission run (uasnav mission run --out), not a sweep; choose another folder"
        )
    if not _files_under(out, at_most=0):
        return out
    foreign, complete = _not_a_sweeps(out)
    if foreign:
        raise ConfigError(
            f"{shown} holds files that are not a uasnav sweep's ({_named(foreign, complete=complete)}); give a "
            "new or empty folder, or the folder of an earlier sweep to resume it"
        )
    return out


def claim_sweep_folder(path: str | Path, *, option: str = "--out") -> Path:
    """Check ``path`` as a sweep's folder (:func:`check_sweep_folder`), create it and mark it as the
    sweep's before anything is written there (under the folder's flock: two sweeps started
    together both see it empty, or marked)."""
    out = check_sweep_folder(path, option=option)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(
            f"{option} {str(path)!r}: cannot create the folder ({error.strerror or error})"
        ) from None
    with folder_locked(out):
        check_sweep_folder(path, option=option)
        if read_run_marker(out) is None:
            if _files_under(out, at_most=0):
                _log.info("%s: a sweep of an earlier uasnav (unmarked): marked as a sweep's now", out)
            write_run_marker(out, finished=False, kind="sweep")
    return out


__all__ = [
    "RUN_MARKER",
    "RUN_PRODUCTS",
    "SWEEP_PRODUCTS",
    "FolderKind",
    "check_out_path",
    "check_sweep_folder",
    "claim_sweep_folder",
    "clear_run_folder",
    "foreign_files",
    "holds_run",
    "marker_kind",
    "read_run_marker",
    "results_folder",
    "write_run_marker",
]
