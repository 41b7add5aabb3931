"""Procedural layout: determinism, content, save/load, change over time, bad inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uasnav.config import validate_mapping
from uasnav.errors import ConfigError, WorldError
from uasnav.perturbation import ChangeSpec
from uasnav.world.procedural import Layout, LayoutSpec, SemanticClass, apply_change, generate_layout
from uasnav.world.procedural.houses import footprint_polygons

SMALL = LayoutSpec(width_m=120.0, height_m=90.0, seed=7)


@pytest.fixture(scope="module")
def layout() -> Layout:
    return generate_layout(SMALL)


def test_same_seed_gives_identical_layout(layout: Layout) -> None:
    again = generate_layout(SMALL)
    assert again.objects == layout.objects
    assert again.same_rasters(layout)
    assert np.array_equal(again.semantic, layout.semantic)


def test_different_seed_gives_a_different_layout(layout: Layout) -> None:
    other = generate_layout(SMALL.replaced(seed=8))
    assert other.objects != layout.objects
    assert np.mean(other.semantic != layout.semantic) > 0.2


def test_raster_shapes_dtypes_and_grid(layout: Layout) -> None:
    rows, cols = SMALL.shape_px
    assert (rows, cols) == (900, 1200)
    assert layout.semantic.shape == (rows, cols) and layout.semantic.dtype == np.uint8
    assert layout.height_m.shape == (rows, cols) and layout.height_m.dtype == np.float32
    assert layout.surface_normal_xy.shape == (rows, cols, 2)
    assert set(np.unique(layout.semantic)) <= {int(c) for c in SemanticClass}


def test_a_suburb_has_streets_houses_lawns_trees_and_cars(layout: Layout) -> None:
    sem = layout.semantic
    fraction = {c: float(np.mean(sem == c)) for c in SemanticClass}
    assert fraction[SemanticClass.ROAD] > 0.08
    assert fraction[SemanticClass.SIDEWALK] > 0.01
    assert fraction[SemanticClass.ROOF] > 0.05
    assert fraction[SemanticClass.LAWN] > 0.1
    assert fraction[SemanticClass.TREE] > 0.05
    assert fraction[SemanticClass.LANE_MARKING] > 0.0
    assert len(layout.houses) >= 4 and len(layout.cars) >= 3 and len(layout.trees) >= 10
    # Houses vary: several have more than one roof part (L-shapes, garages, wings).
    assert sum(len(h.parts) >= 3 for h in layout.houses) >= 2
    assert {p.kind for h in layout.houses for p in h.parts} >= {"gable"}
    assert len({t.species for t in layout.trees}) >= 3


def test_roof_heights_match_the_house_records(layout: Layout) -> None:
    g = layout.gsd_m
    for house in layout.houses[:5]:
        for part, corners in zip(house.parts, footprint_polygons(house), strict=True):
            cx, cy = part.center_m
            col, row = int(cx / g), int(cy / g)
            if not (0 <= row < layout.shape[0] and 0 <= col < layout.shape[1]):
                continue
            h = float(layout.surface_height_m[row, col])
            # The centre of a part is on (or under a higher part of) the ridge.
            assert h >= part.ridge_m - 0.15
            assert corners.shape == (4, 2)
    # Nothing on open ground is elevated; roofs are 2.5-12 m.
    roof = layout.semantic == SemanticClass.ROOF
    assert np.all(layout.surface_height_m[layout.semantic == SemanticClass.ROAD] == 0.0)
    assert 2.5 < float(np.median(layout.surface_height_m[roof])) < 12.0


def test_lawns_are_textured_not_flat(layout: Layout) -> None:
    lawn = layout.semantic == SemanticClass.LAWN
    assert float(np.std(layout.ground_detail[lawn].astype(np.float32))) > 15.0


def test_save_load_round_trip_is_exact(layout: Layout, tmp_path: Path) -> None:
    layout.save(tmp_path / "layout")
    loaded = Layout.load(tmp_path / "layout")
    assert loaded.spec == layout.spec
    assert loaded.objects == layout.objects
    assert loaded.same_rasters(layout)
    assert np.array_equal(loaded.height_m, layout.height_m)


def test_load_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(WorldError, match=r"layout\.json"):
        Layout.load(tmp_path)


def test_change_moves_cars_and_changes_houses_deterministically(layout: Layout) -> None:
    change = ChangeSpec(moved_cars_fraction=0.5, changed_houses=2, tree_growth_m=1.0, seed=3)
    after = apply_change(SMALL, layout.objects, change)
    assert after == apply_change(SMALL, layout.objects, change)
    before_cars = {c.center_m for c in layout.objects.cars}
    after_cars = {c.center_m for c in after.cars}
    moved = len(before_cars - after_cars)
    assert moved >= round(0.5 * len(before_cars)) - 1
    houses_changed = len(after.construction_sites) + abs(len(after.houses) - len(layout.houses))
    assert houses_changed >= 1
    assert all(
        b.radius_m == pytest.approx(a.radius_m + 1.0) for a, b in zip(layout.trees, after.trees, strict=True)
    )
    other = apply_change(SMALL, layout.objects, change.replaced(seed=4))
    assert other.cars != after.cars
    # The changed layout is cached, keeps the streets, and changes pixels only locally.
    changed = layout.changed(change)
    assert changed is layout.changed(change)
    assert changed.objects.streets == layout.objects.streets
    assert 0.0 < float(np.mean(changed.semantic != layout.semantic)) < 0.2
    assert layout.changed(ChangeSpec()) is layout


@pytest.mark.parametrize(
    "overrides",
    [{"width_m": -10.0}, {"height_m": 0.0}, {"gsd_m": -0.1}, {"seed": -1}, {"lot_depth_m": (50.0, 20.0)}],
)
def test_bad_layout_specs_raise_config_error(overrides: dict[str, object]) -> None:
    with pytest.raises(ConfigError, match="LayoutSpec"):
        LayoutSpec(**overrides)  # type: ignore[arg-type]


def test_misspelt_layout_key_is_named() -> None:
    with pytest.raises(ConfigError, match="widht_m"):
        validate_mapping(LayoutSpec, {"widht_m": 100.0})
