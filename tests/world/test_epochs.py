"""Epochs: years of change after the reference (content that accumulates, another acquisition)."""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from test_builder import small_spec

from uasnav.config import validate_mapping
from uasnav.errors import ConfigError
from uasnav.perturbation import (
    CONDITIONS,
    ChangeSpec,
    GroundCondition,
    SunSpec,
    condition,
    epoch_condition_names,
)
from uasnav.world import build_world, load_world
from uasnav.world.builder import ground_key
from uasnav.world.procedural import Layout, LayoutObjects, LayoutSpec, generate_layout, render_ground
from uasnav.world.procedural.acquisition import (
    Acquisition,
    acquisition_sun,
    draw_acquisition,
    lean_heights,
)
from uasnav.world.procedural.epoch_model import DEFAULT_EPOCH_MODEL, AcquisitionModel
from uasnav.world.procedural.epochs import arrival_times, epoch_layout, epoch_objects
from uasnav.world.spec import WorldSpec

SITE = {"latitude_deg": 40.0, "longitude_deg": -83.0}
SMALL = LayoutSpec(width_m=120.0, height_m=90.0, seed=7)


@pytest.fixture(scope="module")
def layout() -> Layout:
    return generate_layout(SMALL)


# --- names ---------------------------------------------------------------------------------------


def test_epoch_names_resolve_for_every_whole_year_up_to_15() -> None:
    p = CONDITIONS["summer-noon-clear+4y"]
    assert p.name == "summer-noon-clear+4y" and p.ground.epoch_years == 4
    assert p.ground.replaced(epoch_years=0) == CONDITIONS["summer-noon-clear"].ground
    assert p.image == CONDITIONS["summer-noon-clear"].image
    assert "reference+15y" in CONDITIONS and "reference+0y" in CONDITIONS
    assert "reference+16y" not in CONDITIONS and "nope+2y" not in CONDITIONS
    # Listing shows the named presets only, not hundreds of epoch variants.
    assert not any("+" in name for name in CONDITIONS)
    assert epoch_condition_names() == [f"reference+{n}y" for n in (1, 2, 4, 6, 10)]
    with pytest.raises(ConfigError, match=r"epoch_years must be a whole number from 0 to 15, got 16"):
        condition("summer-noon-clear+16y")
    with pytest.raises(ConfigError, match="unknown condition 'nope'"):
        condition("nope")
    with pytest.raises(ValueError, match="less than or equal to 15"):
        GroundCondition(epoch_years=16)


def test_a_world_spec_may_list_epoch_conditions() -> None:
    data = {"conditions": ["reference", "summer-noon-clear+2y"]}
    spec = validate_mapping(WorldSpec, data, source="test")
    assert spec.conditions == ("reference", "summer-noon-clear+2y")
    with pytest.raises(ConfigError, match="unknown conditions"):
        validate_mapping(WorldSpec, {"conditions": ["reference", "summer-noon-clear+20y"]}, source="test")


# --- epoch 0 is today's world --------------------------------------------------------------------


def test_epoch_zero_is_todays_world(layout: Layout) -> None:
    for name in ("reference", "summer-noon-clear", "winter-snow-evening-clear"):
        today, zero = CONDITIONS[name], CONDITIONS[f"{name}+0y"]
        # The same serialisation (manifests, ground keys, condition hashes) and the same mosaic.
        assert zero.ground.model_dump_json() == today.ground.model_dump_json()
        assert "epoch_years" not in today.ground.model_dump()
        assert ground_key(zero) == ground_key(today)
        assert np.array_equal(
            render_ground(layout, zero.ground, **SITE), render_ground(layout, today.ground, **SITE)
        )
    assert epoch_layout(layout, 0) is layout
    assert epoch_objects(SMALL, layout.objects, 0) is layout.objects


# --- determinism and accumulation ----------------------------------------------------------------


def test_an_epoch_is_deterministic_per_seed(layout: Layout) -> None:
    ground = CONDITIONS["reference+3y"].ground
    a = render_ground(layout, ground, **SITE)
    b = render_ground(generate_layout(SMALL), ground, **SITE)
    assert a.shape == (*SMALL.shape_px, 3) and np.array_equal(a, b)
    assert epoch_objects(SMALL, layout.objects, 3) == epoch_objects(SMALL, generate_layout(SMALL).objects, 3)
    other = render_ground(generate_layout(SMALL.replaced(seed=8)), ground, **SITE)
    assert np.mean(np.abs(a.astype(int) - other.astype(int))) > 10.0
    # Another year is another scene and another acquisition.
    later = render_ground(layout, CONDITIONS["reference+4y"].ground, **SITE)
    assert np.mean(np.abs(a.astype(int) - later.astype(int))) > 5.0
    assert draw_acquisition(7, 3, DEFAULT_EPOCH_MODEL.acquisition) == draw_acquisition(
        7, 3, DEFAULT_EPOCH_MODEL.acquisition
    )


def _changed_lots(reference: LayoutObjects, epoch: LayoutObjects) -> set[int]:
    """Lots whose buildings, pools or paving differ from the reference's."""

    def per_lot(objects: LayoutObjects) -> dict[int, tuple[object, ...]]:
        out: dict[int, tuple[object, ...]] = {}
        for lot in objects.lots:
            out[lot.index] = (
                tuple(sorted(repr(b) for b in objects.buildings if b.lot == lot.index)),
                tuple(sorted(repr(p) for p in objects.pools if p.lot == lot.index)),
                tuple(sorted(repr(p) for p in objects.paved if p.lot == lot.index)),
                lot.lawn_variant,
            )
        return out

    before, after = per_lot(reference), per_lot(epoch)
    return {k for k in before if before[k] != after[k]}


def test_change_accumulates_with_the_years() -> None:
    spec = LayoutSpec(width_m=240.0, height_m=200.0, gsd_m=0.25, seed=3)
    base = generate_layout(spec).objects
    epochs = {n: epoch_objects(spec, base, n) for n in (1, 2, 5, 10)}
    changed = {n: _changed_lots(base, objects) for n, objects in epochs.items()}
    assert 0 < len(changed[1]) <= len(changed[2]) <= len(changed[5]) <= len(changed[10])
    for a, b in ((1, 2), (2, 5), (5, 10)):
        assert changed[a] <= changed[b], "a lot changed at year a is still changed at year b"
    trees = {n: {t.index: t for t in objects.trees} for n, objects in epochs.items()}
    reference_trees = {t.index: t for t in base.trees}
    for a, b in ((1, 2), (2, 5), (5, 10)):
        removed_a = set(reference_trees) - set(trees[a])
        removed_b = set(reference_trees) - set(trees[b])
        assert removed_a <= removed_b, "a tree cut down stays cut down"
        for index in set(trees[a]) & set(trees[b]):
            assert trees[b][index].radius_m >= trees[a][index].radius_m, "trees grow"
    # Ten years: crowns wider on average, new trees planted, cars turned over.
    survivors = set(reference_trees) & set(trees[10])
    growth = np.mean([trees[10][i].radius_m - reference_trees[i].radius_m for i in survivors])
    assert 0.5 < growth < 3.0
    assert len(set(trees[10]) - set(reference_trees)) > 0
    kept = {c.center_m for c in base.cars} & {c.center_m for c in epochs[10].cars}
    assert len(kept) < 0.2 * len(base.cars)


def test_arrival_times_move_earlier_with_a_higher_rate() -> None:
    slow = arrival_times(np.random.default_rng(5), 0.1, horizon_years=100.0)
    fast = arrival_times(np.random.default_rng(5), 0.2, horizon_years=100.0)
    assert len(fast) > len(slow) > 0
    assert np.allclose(fast[: len(slow)], np.asarray(slow) / 2.0)
    assert arrival_times(np.random.default_rng(5), 0.0) == []


# --- acquisition -----------------------------------------------------------------------------------


def test_lean_displaces_tops_and_shows_the_walls_facing_the_camera() -> None:
    gsd = 0.1
    height = np.zeros((60, 80), np.float32)
    height[20:40, 20:40] = 5.0  # a 2 m x 2 m block, 5 m tall
    lean = np.full_like(height, 0.1)  # tops move 0.1 m east per metre of height
    t = lean_heights(height, lean, np.zeros_like(height), gsd)
    # The top (5 m) is seen 0.5 m = 5 px further east: columns 25..44 show it.
    assert np.all(t[25:35, 26:44] >= 4.0)
    assert np.all(t[25:35, 46:60] == 0.0) and np.all(t[25:35, 0:19] == 0.0)
    # Columns 20..24 look at the west wall: the ray meets the column below its top.
    assert np.all(t[25:35, 20:24] < 4.5)
    # No lean: every pixel sees the surface where it stands.
    assert np.array_equal(lean_heights(height, np.zeros_like(height), np.zeros_like(height), gsd), height)


def test_another_acquisition_grows_with_the_gap_and_keeps_the_sun_up() -> None:
    model = DEFAULT_EPOCH_MODEL.acquisition
    strengths = [model.strength(n) for n in range(16)]
    assert strengths[0] == 0.0 and all(b > a for a, b in itertools.pairwise(strengths))
    # Epoch 0: a drone flight is imaged by its own camera; the map by its programme (own lean and
    # resolution only, nothing drawn with the strength).
    assert draw_acquisition(0, 0, model, imagery="drone").is_identity
    own = draw_acquisition(0, 0, model)
    assert own.strength == 0.0 and own.lean_tan == 0.0 and own.base_lean_tan > 0.0
    assert own.gamma == 1.0 and own.jpeg_quality is None and own.solar_time_offset_h == 0.0
    ten = draw_acquisition(0, 10, model)
    two = draw_acquisition(0, 2, model)
    assert ten.blur_m > two.blur_m > 0 and ten.lean_tan > two.lean_tan > 0
    assert ten.misregistration_m > two.misregistration_m > 0
    # A winter evening sun (8 deg) is moved in time, never under the horizon.
    evening = SunSpec(date=CONDITIONS["winter-snow-evening-clear"].ground.sun.date, solar_time_h=16.0)
    for years in (1, 4, 15):
        strong = dataclasses.replace(draw_acquisition(0, years, model), solar_time_offset_h=3.0)
        sun = acquisition_sun(evening, strong, latitude_deg=40.0)
        assert sun.elevation_deg >= 7.9
    noon = CONDITIONS["reference"].ground.sun
    moved = acquisition_sun(
        noon, Acquisition(years=2, strength=1.0, seed=0, solar_time_offset_h=2.0), latitude_deg=40.0
    )
    assert abs(math.degrees(moved.azimuth_rad) - 180.0) > 20.0
    weak = AcquisitionModel(acquisition_scale=0.0)
    assert draw_acquisition(0, 10, weak.replaced(drift_per_year=0.0)).strength == 0.0


# --- a world renders epochs on demand and caches them ---------------------------------------------


def test_world_renders_an_epoch_on_demand_and_caches_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = small_spec(conditions=["reference", "summer-noon-clear+2y"], mosaic_format="jpg")
    root = build_world(spec, tmp_path / "w", workers=1)
    world = load_world(root)
    built = world.mosaic("summer-noon-clear+2y")  # built: from mosaics/
    assert not np.array_equal(built.image_rgb, world.mosaic("reference").image_rgb)
    first = world.mosaic("reference+4y").image_rgb  # not built: rendered, then cached
    cached = list((root / "cache" / "mosaics").glob("reference+4y-*.jpg"))
    assert len(cached) == 1 and cached[0].with_suffix(".json").is_file()
    from uasnav.world import procedural

    def no_render(*args: object, **kwargs: object) -> None:
        raise AssertionError("a cached epoch must not be rendered again")

    monkeypatch.setattr(procedural, "render_ground", no_render)
    again = load_world(root).mosaic("reference+4y").image_rgb
    assert np.array_equal(first, again), "the renderer sees what later readers of the cache see"
    # A rebuild drops the cache with the rest of the world.
    monkeypatch.undo()
    build_world(spec.replaced(conditions=("reference",)), root, workers=1)
    assert not list((root / "cache" / "mosaics").glob("*.jpg"))


def test_an_epoch_scene_is_a_layout_and_a_plain_ground(layout: Layout) -> None:
    """What a 3D scene takes from an epoch: its layout and a ground with nothing left to apply."""
    from uasnav.world.procedural.acquisition import apply_acquisition
    from uasnav.world.procedural.epochs import epoch_scene

    ground = CONDITIONS["autumn-morning-clear+5y"].ground
    scene = epoch_scene(layout, ground, latitude_deg=SITE["latitude_deg"])
    assert scene.ground.epoch_years == 0 and scene.ground.change == ChangeSpec()
    assert scene.ground.season == "autumn" and scene.ground.sun.is_direct
    assert scene.layout.objects == epoch_objects(SMALL, layout.changed(ground.change).objects, 5)
    image = render_ground(scene.layout, scene.ground, **SITE)
    assert np.array_equal(
        apply_acquisition(image, scene.layout, scene.acquisition, scene.sun),
        render_ground(layout, ground, **SITE),
    )


# --- the same bytes as recorded ------------------------------------------------------------------

#: sha256 of what SMALL draws at 4 and 10 years: the objects (every lot event, tree, car and street
#: patch) and the ``reference`` mosaic (content, textures and acquisition). Recorded again for
#: issue 19 (builder version 3, epoch model version 2: the map an orthophoto with its own lean,
#: days with every car re-parked and garden clutter, seasons, courts, roof repairs, pattern renewal),
#: the mosaics again for builder version 4 (sunflecks in leafy crowns' shadows; the objects unchanged).
RECORDED_EPOCHS = {
    4: (
        "ef6ac4c7fd07a6c6b3018e0f035392da4096dd97889c5ec97d7ae4365646db03",
        "07640215afb4afdb5c7445a006916d4d7f24d11bbfefca02d31c0f795b8162b4",
    ),
    10: (
        "079982ccda56c999931a665a7443cd20b27e96115edc110d213a9f3a947923df",
        "18047d0ff3e61e92fcf03f1fff4da6769004cb5b2a5224f0472c4d2bb57efa97",
    ),
}


@pytest.mark.parametrize("years", sorted(RECORDED_EPOCHS))
def test_an_epoch_draws_the_recorded_bytes(layout: Layout, years: int) -> None:
    """A change of what an epoch draws is a decision, never a side effect of tidying the code.

    When it is meant (a recalibration, a new kind of change): bump ``BUILDER_VERSION`` (world
    caches hold epoch mosaics), check the before/after with
    ``python benchmarks/epoch_realism_identity.py`` and record the new digests here.
    """
    objects_sha, mosaic_sha = RECORDED_EPOCHS[years]
    objects = epoch_objects(SMALL, layout.objects, years)
    assert hashlib.sha256(repr(objects).encode()).hexdigest() == objects_sha
    image = render_ground(layout, CONDITIONS[f"reference+{years}y"].ground, **SITE)
    assert hashlib.sha256(np.ascontiguousarray(image).tobytes()).hexdigest() == mosaic_sha
