"""Where a command's results go (every ``--out``): checked before anything starts, never mixed with
an earlier output, never replacing a file uasnav did not write.

The rule is the same for every command that writes a folder (``mission run``, ``sweep``, ``fly``,
``locate``, ``replay``, ``bench photos|vision|realism``, ``train``, ``eval``, ``sim --log-dir``);
``missions/results_folder.py`` adds the mission run's and the sweep's own names on top of it.

* :func:`check_out_path`: ``--out`` must name a folder that can be written: not a file, not under
  ``/proc``, ``/sys`` or ``/dev``, with a creatable parent. A :class:`~uasnav.errors.ConfigError`
  (one line, exit 2) otherwise.
* :func:`results_folder` is where a command writes. It holds the folder's lock meanwhile
  (``run_lock.py``): a second command into the same ``--out`` while the first one runs is
  refused, naming the process. A new or empty folder is used as it is.
* **Which folders are the tool's.** A command marks its folder with :data:`RUN_MARKER`
  (``.uasnav-run``, JSON: the schema, the uasnav version, the kind of output — ``mission``,
  ``train`` ... — and, once the command has finished, the list of the files it wrote). Only a
  folder marked with the same kind is an earlier output. ``--force`` replaces it, and only when
  every file in it is one the command recorded (a command that never finished, e.g. a ``kill
  -9``, recorded none: then only the names that kind writes, :class:`OutputKind`, count as its
  own); anything else is refused, and the refusal names the files that are not the tool's (a
  user's notes, sources). A folder of another kind is never replaced. The new output is written
  into a fresh hidden sibling folder and swapped in when it is written (two renames), so that its
  files never sit beside the old one's, and a command killed before it wrote anything leaves the
  earlier output as it was. The old output's files are then deleted by name; a file that appeared
  meanwhile is kept. A kind whose files must be readable where they are while it runs (the
  simulator's logs) is written in place instead: ``--force`` then deletes the earlier output's
  own files by name first. A finished marker records only the names its kind writes, so that a
  file a user puts into the folder while the command runs is never taken for the command's.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uasnav import __version__
from uasnav.errors import ConfigError
from uasnav.run_lock import MARKER_NAME, holder_alive, read_marker, run_lock

_log = logging.getLogger(__name__)

#: the marker a command writes into its folder: what makes a folder an earlier output --force may replace
RUN_MARKER = ".uasnav-run"
RUN_MARKER_SCHEMA = 1
#: the names every marked folder may hold besides its products (the markers and their temporaries)
MARKER_FILES = frozenset(
    {RUN_MARKER, RUN_MARKER + ".tmp", MARKER_NAME, Path(MARKER_NAME).with_suffix(".tmp").name}
)
#: at most this many foreign files are named in a refusal
NAMED_AT_MOST = 8
#: pseudo file systems no result belongs in
SYSTEM_ROOTS = (Path("/proc"), Path("/sys"), Path("/dev"))


@dataclass(frozen=True)
class OutputKind:
    """What a command writes into its ``--out``: how its marker and its refusals name it.

    ``products`` and ``product_folders``: the names it writes at the top of its folder (what its
    finished marker records as its own, and what counts as its own in a folder it never
    finished); ``records_everything``: its marker records every file found at the end instead
    (a mission run, whose run function may write any name); ``key_files``: the files a refusal
    names to show what the earlier output is; ``in_place``: written where it is (no swap), see
    the module docstring.
    """

    name: str
    noun: str
    command: str
    products: frozenset[str] = frozenset()
    product_folders: tuple[str, ...] = ()
    key_files: tuple[str, ...] = ("result.json",)
    in_place: bool = False
    records_everything: bool = False
    #: whether a new output was written into a staging folder (then it replaces the earlier one)
    written: Callable[[Path], bool] | None = field(default=None, compare=False)

    def described(self) -> str:
        return f"{self.noun} ({self.command})"

    def owns(self, rel: str) -> bool:
        """Whether ``rel`` (relative to the folder) is a name this kind writes."""
        return rel in MARKER_FILES or rel in self.products or rel.split("/", 1)[0] in self.product_folders


#: every kind of marked folder, by the name its marker records (registered by :func:`register_kind`)
KINDS: dict[str, OutputKind] = {}


def register_kind(kind: OutputKind) -> OutputKind:
    """Make ``kind`` known to every command (so that another command's refusal can name it)."""
    KINDS[kind.name] = kind
    return kind


def _kind_named(name: str) -> OutputKind:
    return KINDS.get(name) or OutputKind(name=name, noun=f"the output of uasnav ({name})", command="uasnav")


# The kinds of the base layer's commands; ``missions`` registers the mission run's and the sweep's.
TRAIN = register_kind(
    OutputKind(
        "train",
        "a training run",
        "uasnav train --out",
        products=frozenset({"result.json", "training_curve.png", "policy.png"}),
        product_folders=("checkpoint", "tensorboard"),
        key_files=("result.json", "checkpoint"),
    )
)
EVALUATION = register_kind(
    OutputKind(
        "eval",
        "an evaluation",
        "uasnav eval --out",
        products=frozenset({"evaluation.json", "policy.png"}),
        key_files=("evaluation.json",),
    )
)
BENCH_VISION = register_kind(
    OutputKind(
        "bench-vision",
        "a vision benchmark",
        "uasnav bench vision --out",
        products=frozenset(
            {
                "samples.csv",
                "summary.csv",
                "summary.md",
                "result.json",
                "top1_by_condition.png",
                "centre_error_cdf.png",
                "latency.png",
                "top1_vs_gap.png",
                "sequences.csv",
                "sequence_summary.md",
                "sequence_result.json",
            }
        ),
    )
)
BENCH_REALISM = register_kind(
    OutputKind(
        "bench-realism",
        "a realism benchmark",
        "uasnav bench realism --out",
        products=frozenset({"result.json", "rows.csv", "table.md", "ratio_vs_gap.png"}),
    )
)
SIM_LOGS = register_kind(
    OutputKind(
        "sim-logs",
        "a simulator's logs",
        "uasnav sim --log-dir",
        products=frozenset({"flight.tlog", "ground_truth.csv", "flight.ulg"}),
        key_files=("flight.tlog", "flight.ulg"),
        in_place=True,
    )
)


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


def check_out_file(path: str | Path, *, option: str) -> Path:
    """``path`` as a file to write (``--preview PATH``): not under a system file system, not a
    folder, in a folder that exists or can be made and written; ConfigError naming ``option``
    otherwise. Whether an existing file may be replaced is the caller's rule."""
    out = Path(path).expanduser()
    resolved = out.resolve()
    for root in SYSTEM_ROOTS:
        if resolved == root or root in resolved.parents:
            raise ConfigError(
                f"{option} {str(path)!r} is under {root}, a system file system; give a file of your own"
            )
    if out.is_dir():
        raise ConfigError(f"{option} {str(path)!r} is a folder; give a file name")
    parent = next((p for p in resolved.parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise ConfigError(f"{option} {str(path)!r}: {parent} is a file, so no folder can be made there")
    if parent is not None and not os.access(parent, os.W_OK | os.X_OK):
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
    if not isinstance(data.get("kind", "mission"), str):
        return None
    return data


def marker_kind(marker: dict[str, Any]) -> str:
    """The kind a marker records (a marker written before kinds were recorded: a mission run's)."""
    return str(marker.get("kind", "mission"))


def files_under(folder: Path, *, at_most: int | None = None) -> list[str]:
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
    folder: Path, *, finished: bool, kind: str = "mission", not_ours: Collection[str] = ()
) -> None:
    """Mark ``folder`` as a ``kind`` output (atomically); ``finished`` records every file in it as
    the command's, except ``not_ours`` (files that were there before and are not the command's)."""
    skipped = {RUN_MARKER, RUN_MARKER + ".tmp", *not_ours}
    data = {
        "schema_version": RUN_MARKER_SCHEMA,
        "written_by": "uasnav",
        "uasnav_version": __version__,
        "kind": kind,
        "files": [f for f in files_under(folder) if f not in skipped] if finished else None,
    }
    tmp = folder / (RUN_MARKER + ".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    tmp.replace(folder / RUN_MARKER)


def foreign_files(folder: Path) -> list[str]:
    """The files under ``folder`` that no command recorded as its own (all of them in an unmarked folder)."""
    marker = read_run_marker(folder)
    files = files_under(folder)
    if marker is None:
        return files
    recorded = marker["files"]
    if recorded is not None:
        own = {*recorded, RUN_MARKER}
        return [f for f in files if f not in own]
    # An unfinished output (killed before it could record its files): only the names its kind writes.
    kind = _kind_named(marker_kind(marker))
    return [f for f in files if not kind.owns(f)]


def named(files: list[str], *, complete: bool = True) -> str:
    """The first files of a refusal; ``complete``: ``files`` is the whole list (else: "and more")."""
    shown = ", ".join(files[:NAMED_AT_MOST])
    more = len(files) - NAMED_AT_MOST
    if more > 0:
        return shown + (f" and {more} more" if complete else " and more")
    return shown


def _refusal(out: Path, shown: str, kind: OutputKind, *, force: bool) -> str | None:
    """Why ``out`` may not take ``kind``'s output (module docstring), or None: empty, or an earlier
    output of that kind that ``force`` replaces."""
    first = files_under(out, at_most=NAMED_AT_MOST)  # never a walk of a whole home folder
    if not first:
        return None
    marker = read_run_marker(out)
    if marker is None:
        return (
            f"{shown} holds files that are not a uasnav run's ({named(first, complete=False)}); "
            "give a new or empty folder"
        )
    if marker_kind(marker) != kind.name:
        return (
            f"{shown} holds {_kind_named(marker_kind(marker)).described()}, not {kind.noun}; --force never "
            "replaces it: choose another folder"
        )
    files, foreign = files_under(out), foreign_files(out)
    if foreign:
        return (
            f"{shown} holds an earlier run and files that are not its own ({named(foreign)}); "
            "--force never deletes them: move them away, or choose another folder"
        )
    if not force:
        names = [n for n in kind.key_files if n in files or any(f.startswith(n + "/") for f in files)]
        shown_files = [f for f in files if f not in MARKER_FILES] or files
        return (
            f"{shown} holds an earlier run ({', '.join(names or shown_files[:1])}); choose another folder, "
            "or pass --force to replace it once the new run is written"
        )
    return None


def refuse_unless_free(
    path: str | Path, kind: OutputKind, *, force: bool = False, option: str = "--out"
) -> Path:
    """Check ``path`` for ``kind``'s output without writing anything (ConfigError otherwise): what
    a command calls before its long set-up, so that a refused folder fails at once."""
    out = check_out_path(path, option=option)
    if out.is_dir():
        writer = read_marker(out)
        if writer is None or not holder_alive(writer):
            refusal = _refusal(out, f"{option} {str(path)!r}", kind, force=force)
            if refusal is not None:
                raise ConfigError(refusal)
    return out


@contextlib.contextmanager
def results_folder(
    path: str | Path,
    kind: OutputKind,
    *,
    force: bool = False,
    option: str = "--out",
    lock: Callable[[Path], contextlib.AbstractContextManager[Any]] | None = None,
) -> Iterator[Path]:
    """The folder ``kind``'s output is written into (module docstring); an earlier output is
    replaced only once this one is written. ``lock``: the folder lock (default :func:`run_lock`)."""
    out = check_out_path(path, option=option)
    shown = f"{option} {str(path)!r}"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(f"{shown}: cannot create the folder ({error.strerror or error})") from None
    writer = read_marker(out)
    if writer is None or not holder_alive(writer):  # a live writer is named under the lock below
        refusal = _refusal(
            out, shown, kind, force=force
        )  # before the lock: nothing written into a refused folder
        if refusal is not None:
            raise ConfigError(refusal)
    with (lock or run_lock)(out) as holder:
        if holder is not None:
            raise ConfigError(
                f"{shown} is being written by another run (process {holder.pid} on {holder.host}, "
                f"started {holder.started_utc or 'earlier'}); wait for it to finish, or choose another folder"
            )
        refusal = _refusal(out, shown, kind, force=force)  # again under the lock: the folder may have changed
        if refusal is not None:
            raise ConfigError(refusal)
        if files_under(out, at_most=1) and kind.in_place:
            delete_own_files(out)  # an earlier output of this kind, every file its own (checked above)
        if not files_under(out, at_most=1):
            write_run_marker(out, finished=False, kind=kind.name)
            try:
                yield out
            finally:
                _finish_marker(out, kind)
            return
        yield from _swapped_in(out, kind)


def _finish_marker(folder: Path, kind: OutputKind) -> None:
    # Only the kind's own names are recorded as its own (a file a user put there meanwhile stays the
    # user's), unless the kind records everything it finds (a mission run: its run function's files).
    not_ours = [] if kind.records_everything else [f for f in files_under(folder) if not kind.owns(f)]
    try:
        write_run_marker(folder, finished=True, kind=kind.name, not_ours=not_ours)
    except OSError as error:  # a full disk: the command reports its unwritten products itself
        _log.warning("could not record the output's files in %s: %s", folder / RUN_MARKER, error)


def _anything_written(folder: Path) -> bool:
    return any(f not in MARKER_FILES for f in files_under(folder, at_most=len(MARKER_FILES)))


def _swapped_in(out: Path, kind: OutputKind) -> Iterator[Path]:
    """Write into a fresh sibling folder; replace ``out`` with it at the end (also after an error)."""
    staging = out.parent / f".{out.name}.new-{os.getpid()}"
    if staging.exists() and read_run_marker(staging) is not None:
        shutil.rmtree(staging, ignore_errors=True)  # this pid's own leftover staging folder
    staging.mkdir()
    write_run_marker(staging, finished=False, kind=kind.name)
    try:
        yield staging
    finally:
        _finish_marker(staging, kind)
        if (kind.written or _anything_written)(staging):
            old = out.parent / f".{out.name}.old-{os.getpid()}"
            os.rename(out, old)
            os.rename(staging, out)
            remove_output(old)
            _log.info("replaced the earlier output in %s", out)
        else:  # the new output wrote nothing: the earlier one stays
            remove_output(staging)


def delete_own_files(folder: Path) -> list[str]:
    """Delete a marked folder's own files by name (then the folders they emptied, never ``folder``);
    the files kept because they are not its own (all of them in an unmarked folder)."""
    files, foreign = files_under(folder), foreign_files(folder)
    for rel in sorted(set(files) - set(foreign)):
        with contextlib.suppress(FileNotFoundError, IsADirectoryError):
            (folder / rel).unlink()
    remove_empty_folders(folder)
    return foreign


def remove_empty_folders(folder: Path) -> None:
    """Remove the empty folders under ``folder`` (deepest first; never ``folder`` itself)."""
    for root, _dirs, _files in sorted(os.walk(folder, topdown=False), key=lambda t: -len(t[0])):
        if Path(root) != folder:
            with contextlib.suppress(OSError):
                os.rmdir(root)  # only when empty


def remove_output(folder: Path) -> None:
    """Delete a marked folder's own files by name (then its empty folders); anything else is kept."""
    delete_own_files(folder)
    with contextlib.suppress(FileNotFoundError):
        (folder / MARKER_NAME).unlink()
    with contextlib.suppress(OSError):
        os.rmdir(folder)  # only when empty
    if folder.exists():
        _log.warning("kept %s: it holds files that are not the tool's", folder)


__all__ = [
    "BENCH_REALISM",
    "BENCH_VISION",
    "EVALUATION",
    "KINDS",
    "MARKER_FILES",
    "NAMED_AT_MOST",
    "RUN_MARKER",
    "SIM_LOGS",
    "SYSTEM_ROOTS",
    "TRAIN",
    "OutputKind",
    "check_out_file",
    "check_out_path",
    "delete_own_files",
    "files_under",
    "foreign_files",
    "marker_kind",
    "named",
    "read_run_marker",
    "refuse_unless_free",
    "register_kind",
    "remove_empty_folders",
    "remove_output",
    "results_folder",
    "write_run_marker",
]
