"""Lazy public names for a package's ``__init__`` (PEP 562), written once.

Subpackages re-export their public names without importing every module at package import, so
``import uasnav.world`` and the CLI stay cheap while ``from uasnav.world import load_world`` works.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, exports: Mapping[str, str], namespace: Mapping[str, Any]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for a package whose public ``name`` lives in ``exports[name]``."""

    def get_attribute(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    def list_names() -> list[str]:
        return sorted([*namespace, *exports])

    return get_attribute, list_names
