"""The one world cache: folders as they are, presets built once per resolved spec."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from uasnav.errors import ConfigError
from uasnav.world.cache import cached_world_dir, preset_spec, resolve_world

TINY = {
    "area_width_m": 80.0,
    "area_height_m": 60.0,
    "grid": {"rows": 2, "cols": 2},
    "conditions": ["reference"],
}


def test_a_preset_is_built_once_under_uasnav_cache_and_keyed_by_its_overrides(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("UASNAV_CACHE", str(tmp_path))
    first = resolve_world("residential-block", TINY)
    assert first.parent == tmp_path / "worlds" and first.name.startswith("residential-block-")
    assert first == cached_world_dir(preset_spec("residential-block", TINY))
    stamp = (first / "world.json").stat().st_mtime_ns
    assert resolve_world("residential-block", TINY) == first
    assert (first / "world.json").stat().st_mtime_ns == stamp, "the second call reuses the cache"
    other = cached_world_dir(preset_spec("residential-block", {**TINY, "grid": {"rows": 1, "cols": 2}}))
    assert other != first


def test_folders_are_used_as_they_are(tiny_world, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING):
        assert resolve_world(tiny_world.root) == tiny_world.root
    with pytest.raises(ConfigError, match="overrides apply to presets only"):
        resolve_world(tiny_world.root, {"grid": {"rows": 3}})


def test_an_unknown_world_names_the_presets() -> None:
    with pytest.raises(
        ConfigError, match=r"neither a world folder nor a preset; presets: .*residential-block"
    ):
        resolve_world("no-such-world")
