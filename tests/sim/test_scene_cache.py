"""The 3D scene's cache: keyed on the condition's whole identity, baked atomically, flat where nothing is 3D.

* conditions that differ only in image effects (haze, noise) or name share one bake; any change
  of the ground or of the condition's other fields (a change over time, a later epoch) gets its own;
* two processes baking the same key at once leave one complete bake and no debris;
* a world without 3D objects is flown flat (and can then use ``warp``).
"""

from __future__ import annotations

import multiprocessing
import types
from pathlib import Path

import numpy as np
import pytest

from uasnav.errors import SimError
from uasnav.perturbation import CONDITIONS, ChangeSpec, Perturbation
from uasnav.sim.ground_mesh import GroundTexture, bake_ground_mesh, prune_cache, staged_directory
from uasnav.sim.world_scene import flown_scene, prepare_scene, scene_key


class _LaterEpoch(Perturbation):
    """A condition type with one more field, as an epoch or acquisition setting would add."""

    epoch_years: float = 0.0


def test_the_scene_key_follows_everything_but_image_effects_and_name(tiny_world) -> None:  # type: ignore[no-untyped-def]
    clear = CONDITIONS["summer-noon-clear"]
    key = scene_key(tiny_world, clear, "layout", None)
    assert key == scene_key(tiny_world, "summer-noon-clear", "layout", None)
    # Haze, noise, another name: the same ground, the same geometry, one bake.
    assert scene_key(tiny_world, CONDITIONS["summer-noon-haze"], "layout", None) == key
    assert scene_key(tiny_world, CONDITIONS["summer-noon-sensor"], "layout", None) == key
    assert scene_key(tiny_world, clear.replaced(name="renamed"), "layout", None) == key
    # Anything that can change what is built gets its own scene.
    later = clear.replaced(ground=clear.ground.replaced(change=ChangeSpec(changed_houses=5, seed=3)))
    assert scene_key(tiny_world, later, "layout", None) != key
    assert scene_key(tiny_world, CONDITIONS["winter-snow-noon-clear"], "layout", None) != key
    assert scene_key(tiny_world, clear.replaced(seed=4), "layout", None) != key
    epoch = _LaterEpoch(name=clear.name, ground=clear.ground, image=clear.image, epoch_years=6.0)
    assert scene_key(tiny_world, epoch, "layout", None) != key
    assert scene_key(tiny_world, clear, "layout", "other options") != key


def _bake(args: tuple[str, str]) -> str:
    cache, condition = args
    from uasnav.world import load_world

    root = Path(cache).parent / "world"
    prepared = prepare_scene(load_world(root), condition, scene="3d", renderer="tiny", cache_root=cache)
    assert prepared.ground is not None
    return str(prepared.ground.directory)


def test_two_processes_baking_one_scene_leave_one_complete_bake(tiny_world, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import shutil

    shutil.copytree(tiny_world.root, tmp_path / "world")
    cache = tmp_path / "cache"
    # The same ground (clear and haze differ in image effects only), baked by two processes at once.
    jobs = [(str(cache), "reference"), (str(cache), "reference")]
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        grounds = pool.map(_bake, jobs)
    entries = sorted(p.name for p in cache.iterdir())
    assert len(entries) == 1 and entries[0].startswith("scene3d-"), entries
    assert len(set(grounds)) == 1 and Path(grounds[0]).parent == cache / entries[0]
    assert (cache / entries[0] / "scene.json").is_file()


def test_a_failed_bake_leaves_nothing_and_stale_staging_is_pruned(tmp_path) -> None:  # type: ignore[no-untyped-def]
    final = tmp_path / "entry"
    with pytest.raises(RuntimeError), staged_directory(final) as staging:
        (staging / "half.png").write_bytes(b"x")
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []
    stale = tmp_path / "entry.tmp-1-deadbeef"
    stale.mkdir()
    prune_cache(tmp_path, min_age_s=0.0)
    assert not stale.exists()


def test_flat_bakes_in_the_default_cache_are_renamed_into_place(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # Issue 18: under the one cache ($UASNAV_CACHE/ground), not $TMPDIR/uasnav-ground shared by all users.
    monkeypatch.setenv("UASNAV_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path / "tmp"))
    texture = GroundTexture(np.full((40, 60, 3), 90, np.uint8), 0.5, -15.0, 10.0)
    first = bake_ground_mesh(texture)
    again = bake_ground_mesh(texture)
    assert first.directory == again.directory
    assert first.directory.parent == tmp_path / "cache" / "ground"
    assert not (tmp_path / "tmp").exists()
    assert [p.name for p in first.directory.parent.iterdir()] == [first.directory.name]


def test_a_world_without_3d_objects_is_flown_flat(tiny_world, tmp_path) -> None:  # type: ignore[no-untyped-def]
    imagery = types.SimpleNamespace(has_layout=False, root=tmp_path)
    assert flown_scene(imagery, "3d") == flown_scene(imagery, "auto") == "flat"
    (tmp_path / "buildings.geojson").write_text('{"type": "FeatureCollection", "features": []}')
    assert flown_scene(imagery, "3d") == "3d"
    # auto: 3D for a procedural world only (footprints over an orthophoto are asked for by name),
    # and never with warp, which draws flat ground only.
    assert flown_scene(imagery, "auto") == "flat"
    assert flown_scene(tiny_world, "3d") == flown_scene(tiny_world, "auto") == "3d"
    assert flown_scene(tiny_world, "auto", "warp") == flown_scene(tiny_world, "flat") == "flat"
    with pytest.raises(SimError, match="renderer 'warp' draws flat ground only"):
        flown_scene(tiny_world, "3d", "warp")
    with pytest.raises(SimError, match="unknown scene"):
        flown_scene(tiny_world, "2.5d")
