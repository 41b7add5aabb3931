"""Where a mission run's results go (``--out``), and a sweep's: the results-folder rule of
:mod:`uasnav.results_folder` (every command's ``--out``), with the names a run and a sweep write.

* :func:`check_out_path` (the base layer's): ``--out`` must name a folder that can be written.
* :func:`results_folder` is where a run writes (``mission run``, ``fly``, ``demo``, ``locate``,
  ``replay``, ``bench photos``): locked meanwhile, marked :data:`RUN_MARKER` (``.uasnav-run``)
  as a ``mission`` output; an earlier run is replaced with ``--force`` only when every file in it
  is the run's (an unfinished run's: the names in :data:`RUN_PRODUCTS`), written into a fresh
  sibling folder and swapped in once its ``result.json`` (or ``mission.yaml``) is written.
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
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from uasnav.errors import ConfigError
from uasnav.results_folder import (
    KINDS,
    MARKER_FILES,
    NAMED_AT_MOST,
    RUN_MARKER,
    OutputKind,
    check_out_path,
    delete_own_files,
    files_under,
    foreign_files,
    marker_kind,
    named,
    read_run_marker,
    refuse_unless_free,
    register_kind,
    remove_empty_folders,
    write_run_marker,
)
from uasnav.results_folder import results_folder as _results_folder
from uasnav.run_lock import MARKER_NAME, folder_locked, run_lock

if TYPE_CHECKING:
    from uasnav.signals import StopEvent

_log = logging.getLogger(__name__)

#: what a marked folder holds: one mission run, or a sweep (its runs under ``runs/``); a marker
#: without a kind is a mission run's
FolderKind = Literal["mission", "sweep"]
#: the names a run writes at the top of its folder (how an unfinished run's files are known)
RUN_PRODUCTS = MARKER_FILES | frozenset(
    {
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


def _run_written(staging: Path) -> bool:
    """A forced run replaces the earlier one once it has written its result (or its mission)."""
    return (staging / "result.json").exists() or (staging / "mission.yaml").exists()


MISSION = register_kind(
    OutputKind(
        "mission",
        "a mission run",
        "uasnav mission run --out",
        products=RUN_PRODUCTS,
        product_folders=RUN_PRODUCT_FOLDERS,
        key_files=("result.json", "mission.yaml"),
        records_everything=True,
        written=_run_written,
    )
)
SWEEP = register_kind(
    OutputKind(
        "sweep",
        "a sweep",
        "uasnav sweep --out",
        products=MARKER_FILES | SWEEP_PRODUCTS,
        product_folders=("runs",),
        key_files=("sweep.json",),
    )
)


# The recorded-data commands (missions/recorded): each its own kind, so that a mission run's
# --force never takes their folders for its own, nor they a mission run's.
LOCATE = register_kind(
    OutputKind(
        "locate",
        "a photo location",
        "uasnav locate --out",
        products=frozenset({"locate.csv", "result.json"}),
        product_folders=("overlays",),
        key_files=("locate.csv", "result.json"),
    )
)
BENCH_PHOTOS = register_kind(
    OutputKind(
        "bench-photos",
        "a photo benchmark",
        "uasnav bench photos --out",
        products=frozenset({"locate.csv", "result.json", "summary.md"}),
        product_folders=("overlays",),
        key_files=("summary.md", "locate.csv"),
    )
)
REPLAY = register_kind(
    OutputKind(
        "replay",
        "a flight replay",
        "uasnav replay --out",
        products=frozenset({"replay.csv", "replay.png", "result.json"}),
        key_files=("replay.csv", "result.json"),
    )
)


def check_output_folder(
    path: str | Path, kind: OutputKind, *, force: bool = False, option: str = "--out"
) -> Path:
    """Check ``path`` for ``kind``'s output (one of the kinds above) without writing anything."""
    return refuse_unless_free(path, kind, force=force, option=option)


@contextlib.contextmanager
def output_folder(
    path: str | Path, kind: OutputKind, *, force: bool = False, option: str = "--out"
) -> Iterator[Path]:
    """The folder ``kind``'s output (one of the kinds above) is written into, locked as a run's."""
    with _results_folder(path, kind, force=force, option=option, lock=run_lock) as out:
        yield out


def holds_run(folder: Path) -> bool:
    """Whether ``folder`` holds an earlier run (a folder uasnav marked as its own)."""
    return read_run_marker(folder) is not None


def _run_product(rel: str) -> bool:
    """Whether ``rel`` (relative to a run folder) is a name a run writes."""
    return MISSION.owns(rel)


def check_run_folder(path: str | Path, *, force: bool = False, option: str = "--out") -> Path:
    """Check ``path`` for a run without writing anything (what :func:`results_folder` will refuse,
    refused now: before a command's long set-up)."""
    return check_output_folder(path, MISSION, force=force, option=option)


@contextlib.contextmanager
def results_folder(path: str | Path, *, force: bool = False, option: str = "--out") -> Iterator[Path]:
    """The folder a run writes into (module docstring); an earlier run is replaced only once this one is written."""
    with output_folder(path, MISSION, force=force, option=option) as out:
        yield out


@contextlib.contextmanager
def recorded_results_folder(
    path: str | Path,
    stop: StopEvent,
    interrupted: Callable[[Path, str], None],
    *,
    record: str = "result.json",
    kind: OutputKind = MISSION,
    force: bool = False,
    option: str = "--out",
) -> Iterator[Path]:
    """:func:`output_folder` of ``kind`` (a mission's run by default) for a run under ``stop``, a
    ``stop_on_signals(interrupt_while_starting=True)``: a stop signal that unwinds the run once
    the folder is locked calls ``interrupted(out, signal_name)``, which writes the run's
    ``record``, before the lock goes (unless the run wrote its record itself).

    A signal while the folder is locked and marked unwinds once it is (``stop.held()``), never
    between the lock and the run: that left exit 143 with no record (a CI failure).
    """
    import signal

    from uasnav.signals import SignalInterrupt

    with contextlib.ExitStack() as stack:
        out: Path | None = None
        try:
            with stop.held():
                out = stack.enter_context(output_folder(path, kind, force=force, option=option))
            yield out
        except SignalInterrupt as interrupt:
            if out is not None and not (out / record).is_file():
                interrupted(out, signal.Signals(interrupt.signum).name)
            raise


def clear_run_folder(folder: Path) -> list[str]:
    """Empty a run folder of what runs wrote there, before a run is flown in it again (a sweep's
    ``runs/<id>``); returns the files kept, which are not a run's. The lock marker stays.

    An unmarked folder (a sweep's run from before runs were marked) counts only the names a run
    writes as its own; one holding anything else is refused (ConfigError naming those files):
    nothing in it is known to be a run's, and the new run would write over it.
    """
    if read_run_marker(folder) is None:
        files = files_under(folder)
        foreign = [f for f in files if not _run_product(f)]
        if foreign:
            raise ConfigError(
                f"run folder {str(folder)!r} holds files that are not a uasnav run's ({named(foreign)}); "
                "move them away to run it"
            )
        for rel in files:
            with contextlib.suppress(FileNotFoundError, IsADirectoryError):
                (folder / rel).unlink()
        remove_empty_folders(folder)
        return []
    kept = delete_own_files(folder)
    if kept:
        _log.warning("%s: kept %s (not a run's)", folder, named(kept))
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
        return files_under(out, at_most=NAMED_AT_MOST), False  # never a walk of a home folder

    def sweeps(rel: str) -> bool:
        parts = rel.split("/", 2)
        return rel in SWEEP_PRODUCTS or (
            len(parts) == 3 and parts[0] == "runs" and (parts[2] == MARKER_NAME or _run_product(parts[2]))
        )

    return [f for f in files_under(out) if not sweeps(f)], True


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
        held = KINDS.get(marker_kind(marker), MISSION)
        raise ConfigError(f"{shown} holds {held.described()}, not a sweep; choose another folder")
    if not files_under(out, at_most=0):
        return out
    foreign, complete = _not_a_sweeps(out)
    if foreign:
        raise ConfigError(
            f"{shown} holds files that are not a uasnav sweep's ({named(foreign, complete=complete)}); give a "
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
            if files_under(out, at_most=0):
                _log.info("%s: a sweep of an earlier uasnav (unmarked): marked as a sweep's now", out)
            write_run_marker(out, finished=False, kind="sweep")
    return out


__all__ = [
    "BENCH_PHOTOS",
    "LOCATE",
    "MISSION",
    "REPLAY",
    "RUN_MARKER",
    "RUN_PRODUCTS",
    "RUN_PRODUCT_FOLDERS",
    "SWEEP",
    "SWEEP_PRODUCTS",
    "FolderKind",
    "check_out_path",
    "check_output_folder",
    "check_run_folder",
    "check_sweep_folder",
    "claim_sweep_folder",
    "clear_run_folder",
    "foreign_files",
    "holds_run",
    "marker_kind",
    "output_folder",
    "read_run_marker",
    "recorded_results_folder",
    "results_folder",
    "write_run_marker",
]
