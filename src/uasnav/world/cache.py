"""The one world cache: a world folder from a folder path or a preset name (built on first use).

:func:`resolve_world` is what ``uasnav sim``, missions, sweeps and ``uasnav fly`` call:

* a **folder** is used as it is (a warning when an older builder made it: a user's world is
  never rebuilt behind their back);
* a **preset** name, with optional ``overrides`` (nested keys of the :class:`~uasnav.world.spec.WorldSpec`,
  e.g. ``{"grid": {"rows": 3}}``), is built once into ``$UASNAV_CACHE/worlds/<name>-<hash>``
  (default ``~/.cache/uasnav``), keyed by the hash of the resolved spec. A cached entry that is
  stale (another builder version, another spec) or unreadable is rebuilt. The build goes to a
  temporary folder renamed into place, so concurrent sweep workers never see half a world.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from uasnav.errors import ConfigError

_log = logging.getLogger(__name__)

CACHE_ENV = "UASNAV_CACHE"


def cache_root() -> Path:
    """``$UASNAV_CACHE``, default ``~/.cache/uasnav`` (worlds, trained policies)."""
    return Path(os.environ.get(CACHE_ENV, Path.home() / ".cache" / "uasnav")).expanduser()


def _flatten(mapping: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    items: list[tuple[str, Any]] = []
    for key, value in mapping.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping):
            items.extend(_flatten(value, path + "."))
        else:
            items.append((path, value))
    return items


def preset_spec(name: str, overrides: Mapping[str, Any] | None = None, *, source: str | None = None) -> Any:
    """The validated :class:`~uasnav.world.spec.WorldSpec` of preset ``name`` with ``overrides``."""
    from uasnav.config import apply_overrides, validate_mapping
    from uasnav.world.spec import WorldSpec, preset_data, preset_names

    if name not in preset_names():
        raise ConfigError(
            f"world {name!r} is neither a world folder nor a preset; presets: {', '.join(preset_names())}"
        )
    data = preset_data(name)
    if overrides:
        data = apply_overrides(data, [f"{key}={json.dumps(value)}" for key, value in _flatten(overrides)])
    return validate_mapping(WorldSpec, data, source=source or f"world preset {name!r}")


def cached_world_dir(spec: Any) -> Path:
    """Where the cache keeps the world of ``spec`` (a WorldSpec): ``<name>-<hash of the spec>``."""
    digest = hashlib.sha256(json.dumps(spec.model_dump(mode="json"), sort_keys=True).encode()).hexdigest()
    return cache_root() / "worlds" / f"{spec.name}-{digest[:12]}"


def resolve_world(
    name_or_dir: str | Path,
    overrides: Mapping[str, Any] | None = None,
    *,
    progress: bool = False,
    source: str | None = None,
) -> Path:
    """The world folder for a folder path or a preset name (see the module docstring).

    ``source`` names who asked, for error messages (e.g. ``mission 'residential-block' world``).
    """
    from uasnav.world.builder import stale_reason
    from uasnav.world.folder import load_world

    folder = Path(name_or_dir).expanduser()
    if folder.is_dir():
        if overrides:
            raise ConfigError(
                f"world {str(name_or_dir)!r} is a folder, already built: overrides apply to presets only "
                f"(got {dict(overrides)})"
            )
        reason = stale_reason(load_world(folder))
        if reason is not None:
            _log.warning("world %s was %s; rebuild it for the current appearance", folder, reason)
        return folder
    spec = preset_spec(str(name_or_dir), overrides, source=source)
    target = cached_world_dir(spec)
    if target.is_dir():
        stale: str | None
        try:
            cached = load_world(target)
            stale = stale_reason(cached, spec)
            if stale is None and cached.has_layout:
                cached.layout()  # a layout from an older uasnav fails here, not in the simulator
        except Exception as error:  # a broken cache entry is rebuilt, not trusted
            stale = str(error)
        if stale is None:
            return target
        _log.warning("rebuilding cached world %s (%s)", target, stale)
        shutil.rmtree(target, ignore_errors=True)
    return _build_into(spec, target, progress=progress)


def _build_into(spec: Any, target: Path, *, progress: bool) -> Path:
    from uasnav.world.builder import build_world

    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.parent / f".{target.name}.{os.getpid()}.tmp"
    shutil.rmtree(temporary, ignore_errors=True)
    _log.info("building world %s into %s", spec.name, target)
    build_world(spec, temporary, overwrite=True, progress=progress)
    try:
        temporary.rename(target)
    except OSError:
        # Another worker finished first: use theirs.
        shutil.rmtree(temporary, ignore_errors=True)
    return target


__all__ = ["CACHE_ENV", "cache_root", "cached_world_dir", "preset_spec", "resolve_world"]
