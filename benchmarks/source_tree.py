"""Helpers of the behaviour-identity checks (``mission_identity.py``, ``epoch_realism_identity.py``).

Not a benchmark itself: it prints nothing when run. A refactor that must not change behaviour is
checked by running the same thing with the source tree of a git revision (``extracted_src``,
first on ``PYTHONPATH``) and with the working tree, then comparing the outputs with their
machine-dependent keys (timings, load, temporary paths) taken out (``strip_keys``).
"""

from __future__ import annotations

import contextlib
import subprocess
import tarfile
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


@contextlib.contextmanager
def extracted_src(rev: str) -> Iterator[Path]:
    """``src/`` of git revision ``rev`` (``git archive``) in a temporary folder, for ``PYTHONPATH``."""
    with tempfile.TemporaryDirectory(prefix="uasnav-base-") as tree:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", rev, "src"], capture_output=True, check=True
        ).stdout
        with tempfile.TemporaryFile() as handle:
            handle.write(archive)
            handle.seek(0)
            with tarfile.open(fileobj=handle) as tar:
                tar.extractall(tree, filter="data")
        yield Path(tree) / "src"


def strip_keys(value: Any, keys: frozenset[str]) -> Any:
    """``value`` without the given keys at any depth (key order kept)."""
    if isinstance(value, dict):
        return {k: strip_keys(v, keys) for k, v in value.items() if k not in keys}
    if isinstance(value, list):
        return [strip_keys(v, keys) for v in value]
    return value
