"""The record of what a world build wrote, kept as it goes, so that a rebuild or a resumed build
deletes only those files (issue 18: a folder holding ``tiles/holiday.jpg`` was once taken for an
interrupted build and emptied).

The journal, ``.uasnav-build`` in the world folder, is a text file: a JSON header line (schema,
``written_by``, the uasnav version), then one JSON string per line, the folder-relative path of
a file, appended (``O_APPEND``, one ``write``) *before* the file is written, so that a build
killed mid-write leaves no file of its own unrecorded. Forked render workers and ``World.mosaic``
(the on-demand mosaics under ``cache/mosaics``) append to it too; appends of a line are atomic.

* :func:`start_journal`: a build's first step in its folder (a new journal, or the one there).
* :func:`record` (:meth:`BuildJournal.will_write`): before each file.
* :func:`recorded_paths`: what the builds of a folder wrote (None: no journal, no build wrote here).
* :func:`remove_recorded`: delete those files, and the folders that are then empty; anything
  else in the folder is kept.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
from pathlib import Path

from uasnav import __version__

logger = logging.getLogger(__name__)

JOURNAL_NAME = ".uasnav-build"
JOURNAL_SCHEMA = 1


def _header() -> str:
    return json.dumps(
        {"schema_version": JOURNAL_SCHEMA, "written_by": "uasnav", "uasnav_version": __version__}
    )


class BuildJournal:
    """The journal of world folder ``root`` (see the module docstring)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.path = self.root / JOURNAL_NAME

    def exists(self) -> bool:
        return self.path.is_file()

    def will_write(self, *paths: str | Path) -> None:
        """Record ``paths`` (under the root) as this build's, before they are written."""
        root = os.path.abspath(self.root)
        lines = [json.dumps(Path(os.path.relpath(os.path.abspath(p), root)).as_posix()) + "\n" for p in paths]
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, "".join(lines).encode("utf-8"))
        finally:
            os.close(fd)

    def record_tree(self, folder: str | Path) -> None:
        """Record every file under ``folder`` (after a writer that fills a folder of its own)."""
        base = Path(folder)
        self.will_write(*(p for p in sorted(base.rglob("*")) if p.is_file()))


def start_journal(root: Path) -> BuildJournal:
    """A fresh journal in ``root`` (an existing one is replaced: call after :func:`remove_recorded`)."""
    root.mkdir(parents=True, exist_ok=True)
    journal = BuildJournal(root)
    tmp = root / (JOURNAL_NAME + ".tmp")
    tmp.write_text(_header() + "\n", encoding="utf-8")
    tmp.replace(journal.path)
    return journal


def recorded_paths(root: Path) -> set[str] | None:
    """The folder-relative paths the builds of ``root`` recorded; None without a uasnav journal."""
    try:
        text = (root / JOURNAL_NAME).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    lines = text.splitlines()
    try:
        header = json.loads(lines[0]) if lines else None
    except json.JSONDecodeError:
        return None
    if not isinstance(header, dict) or header.get("written_by") != "uasnav":
        return None
    paths: set[str] = set()
    for line in lines[1:]:
        try:
            value = json.loads(line)
        except json.JSONDecodeError:  # a line cut short by a kill: its file was never written
            continue
        if isinstance(value, str) and value and not value.startswith("/") and ".." not in Path(value).parts:
            paths.add(value)
    return paths


def files_under(root: Path) -> list[str]:
    """Every file (and link) under ``root``, folder-relative, sorted; the journal left out."""
    found = []
    for folder, dirs, files in os.walk(root):
        base = Path(folder).relative_to(root)
        for name in files + [d for d in dirs if (Path(folder) / d).is_symlink()]:
            rel = (base / name).as_posix()
            if rel not in (JOURNAL_NAME, JOURNAL_NAME + ".tmp"):
                found.append(rel)
    return sorted(found)


def remove_recorded(root: Path) -> list[str]:
    """Delete the recorded files of ``root`` and the folders left empty; returns the files kept."""
    recorded = recorded_paths(root) or set()
    emptied: set[Path] = set()
    for rel in sorted(recorded):
        path = root / rel
        if path.is_file() or path.is_symlink():
            path.unlink()
            emptied.update(p for p in path.parents if root in p.parents)
    for folder in sorted(emptied, key=lambda p: len(p.parts), reverse=True):
        with contextlib.suppress(OSError):
            folder.rmdir()  # only when empty
    kept = files_under(root)
    if kept:
        logger.info("kept %d files in %s that no build wrote: %s", len(kept), root, ", ".join(kept[:5]))
    return kept


__all__ = [
    "JOURNAL_NAME",
    "BuildJournal",
    "files_under",
    "recorded_paths",
    "remove_recorded",
    "start_journal",
]
