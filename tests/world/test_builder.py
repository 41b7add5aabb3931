"""World folders: build_world -> load_world round trips, shared mosaics, on-demand conditions, bad input.

The procedural path is tested twice: with a small stand-in renderer (fast, checks the builder's
bookkeeping and geometry exactly) and, in ``test_procedural_world_real_renderer``, with the real
procedural block at a coarse GSD.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from world_helpers import draw_marker, marker_centroid, textured_image

import uasnav.world.builder as builder
import uasnav.world.procedural as procedural
from uasnav.config import validate_mapping
from uasnav.errors import ConfigError, WorldError
from uasnav.perturbation import CONDITIONS, SWEEP_SEASONS, TIMES_OF_DAY, GroundCondition
from uasnav.world.builder import build_world
from uasnav.world.folder import load_world
from uasnav.world.manifest import MANIFEST_NAME
from uasnav.world.mosaic_io import load_mosaic, write_image_rgb
from uasnav.world.spec import WorldSpec, load_preset, load_spec_file, preset_names

FEATURE_ENU_M = (7.25, -4.25)  # a pixel centre at 0.5 m/px on the small world's grid


def small_spec(**changes: Any) -> WorldSpec:
    data: dict[str, Any] = {
        "name": "tiny",
        "seed": 3,
        "origin_latitude_deg": 40.0,
        "origin_longitude_deg": -83.02,
        "area_width_m": 60.0,
        "area_height_m": 45.0,
        "margin_m": 14.0,
        "gsd_m": 0.5,
        "grid": {"rows": 3, "cols": 3, "spacing_east_m": 20.0, "spacing_north_m": 15.0},
        "tiles": {
            "raw_size_px": [64, 36],
            "raw_footprint_m": [32.0, 18.0],
            "match_size_px": [48, 36],
            "match_footprint_m": [24.0, 18.0],
        },
        "conditions": ["reference", "summer-noon-clear", "summer-noon-haze", "winter-snow-noon-clear"],
        "tile_format": "png",
        "mosaic_format": "png",
    }
    data.update(changes)
    return validate_mapping(WorldSpec, data, source="small spec")


# --- a stand-in for the procedural generator (same API) ----------------------------------------


class FakeLayoutSpec:
    def __init__(self, *, width_m: float, height_m: float, gsd_m: float, seed: int, **knobs: Any) -> None:
        self.width_m, self.height_m, self.gsd_m, self.seed, self.knobs = width_m, height_m, gsd_m, seed, knobs


class FakeLayout:
    def __init__(self, spec: FakeLayoutSpec) -> None:
        self.spec = spec

    def save(self, directory: Path) -> Path:
        directory.mkdir(parents=True, exist_ok=True)
        s = self.spec
        (directory / "fake.json").write_text(json.dumps([s.width_m, s.height_m, s.gsd_m, s.seed]))
        return directory

    @classmethod
    def load(cls, directory: Path) -> FakeLayout:
        w, h, g, seed = json.loads((directory / "fake.json").read_text())
        return cls(FakeLayoutSpec(width_m=w, height_m=h, gsd_m=g, seed=seed))


class FakeRenderer:
    def __init__(self) -> None:
        self.calls: list[str] = []

    def __call__(
        self, layout: FakeLayout, ground: GroundCondition, *, latitude_deg: float, longitude_deg: float
    ) -> np.ndarray:
        self.calls.append(ground.season)
        s = layout.spec
        w, h = round(s.width_m / s.gsd_m), round(s.height_m / s.gsd_m)
        image = textured_image(w, h, seed=s.seed)
        image[..., 2] = np.uint8(10 * len(self.calls) % 90)  # each render differs in its blue channel
        # The feature, in layout metres (x east from the west edge, y south from the north edge).
        col = round((FEATURE_ENU_M[0] + s.width_m / 2) / s.gsd_m - 0.5)
        row = round((s.height_m / 2 - FEATURE_ENU_M[1]) / s.gsd_m - 0.5)
        draw_marker(image, col, row)
        return image


@pytest.fixture
def fake_procedural(monkeypatch: pytest.MonkeyPatch) -> FakeRenderer:
    renderer = FakeRenderer()
    monkeypatch.setattr(procedural, "LayoutSpec", FakeLayoutSpec, raising=False)
    monkeypatch.setattr(procedural, "generate_layout", FakeLayout, raising=False)
    monkeypatch.setattr(procedural, "Layout", FakeLayout, raising=False)
    monkeypatch.setattr(procedural, "render_ground", renderer, raising=False)
    # The stand-in counts its calls in this process (forked workers would count their own).
    monkeypatch.setattr(builder, "_worker_count", lambda workers, n_groups: 1)
    return renderer


def test_procedural_round_trip(tmp_path: Path, fake_procedural: FakeRenderer) -> None:
    spec = small_spec()
    out = build_world(spec, tmp_path / "w")
    assert fake_procedural.calls == [
        "summer",
        "summer",
        "winter-snow",
    ]  # haze shares summer-noon-clear's ground
    world = load_world(out)
    assert world.condition_names == spec.conditions
    assert sorted(p.name for p in (out / "mosaics").glob("*.png")) == [
        "reference.png",
        "summer-noon-clear.png",
        "winter-snow-noon-clear.png",
    ]
    assert world.manifest.condition("summer-noon-haze").mosaic == "mosaics/summer-noon-clear.png"  # type: ignore[union-attr]
    assert (out / "layout" / "fake.json").is_file() and (out / "preview.png").is_file()

    # Geometry: 88 m x 73 m at 0.5 m/px, centred on the origin; the feature is where ENU says.
    mosaic = world.mosaic()
    assert mosaic.shape_px == (176, 146) and mosaic.gsd_m == 0.5
    assert mosaic.bounds_enu_m() == pytest.approx((-44.0, -36.5, 44.0, 36.5))
    assert world.georef.latitude_deg == 40.0 and world.georef.longitude_deg == -83.02
    expected = mosaic.pixel_from_enu(*FEATURE_ENU_M)
    found = marker_centroid(mosaic.image_rgb)
    assert math.hypot(found[0] - float(expected[0]), found[1] - float(expected[1])) < 0.05

    # Landmark tiles: ids, sizes, and the feature in the tile of r1c1 (centre (0, 0)).
    assert [lm.id for lm in world.grid.landmarks][:4] == ["r0c0", "r0c1", "r0c2", "r1c0"]
    raw = world.landmark_tile("r1c1", kind="raw")
    match = world.landmark_tile(4)
    assert raw.shape == (36, 64, 3) and match.shape == (36, 48, 3)
    assert np.array_equal(match, mosaic.view(0.0, 0.0, footprint_m=(24.0, 18.0), size_px=(48, 36)))
    col, row = marker_centroid(raw)
    assert (col, row) == pytest.approx((31.5 + 7.25 / 0.5, 17.5 + 4.25 / 0.5), abs=0.05)
    record = world.manifest.landmarks[4]
    assert (record.id, record.center_east_m, record.center_north_m) == ("r1c1", 0.0, 0.0)
    assert record.raw_bounds_enu_m == (-16.0, -9.0, 16.0, 9.0)
    assert record.match_bounds_enu_m == (-12.0, -9.0, 12.0, 9.0)
    assert (
        world.manifest.landmarks[0].center_east_m == -20.0
        and world.manifest.landmarks[0].center_north_m == 15.0
    )

    # The preview marks every landmark with a red dot (here at full scale: the mosaic is small).
    from uasnav.world.mosaic_io import read_image_rgb

    preview = read_image_rgb(out / "preview.png")
    assert preview.shape == (146, 176, 3)
    for lm in world.grid.landmarks:
        col, row = (round(float(v)) for v in mosaic.pixel_from_enu(*lm.center_enu_m))
        r, g, b = (int(v) for v in preview[row, col])
        assert r > 200 and g < 80 and b < 80, (lm.id, (r, g, b))

    # Another condition's tile is cut from that condition's mosaic.
    snow_tile = world.landmark_tile("r1c1", condition="winter-snow-noon-clear")
    assert snow_tile.shape == match.shape and not np.array_equal(snow_tile, match)


def test_conditions_not_on_disk_render_on_demand(tmp_path: Path, fake_procedural: FakeRenderer) -> None:
    world = load_world(build_world(small_spec(), tmp_path / "w"))
    fake_procedural.calls.clear()
    autumn = world.mosaic("autumn-evening-clear")
    assert fake_procedural.calls == ["autumn"]
    assert autumn.georef == world.mosaic().georef
    world.mosaic("autumn-evening-haze")  # same ground: cached
    world.mosaic(CONDITIONS["autumn-evening-clear"])
    assert fake_procedural.calls == ["autumn"]
    custom = CONDITIONS["spring-noon-clear"].replaced(
        name="mine", ground={"season": "spring", "wetness": 0.5}
    )
    world.mosaic(custom)
    assert fake_procedural.calls == ["autumn", "spring"]
    world.mosaic("summer-noon-clear")  # on disk: read, not rendered
    assert fake_procedural.calls == ["autumn", "spring"]
    with pytest.raises(ConfigError, match="unknown condition 'summer-nope'"):
        world.mosaic("summer-nope")


def test_rebuild_needs_overwrite_and_leaves_no_stale_conditions(
    tmp_path: Path, fake_procedural: FakeRenderer
) -> None:
    out = build_world(small_spec(), tmp_path / "w")
    with pytest.raises(WorldError, match="already holds a world; pass --force"):
        build_world(small_spec(), out, overwrite=False)
    build_world(small_spec(conditions=["reference"]), out)
    assert [p.name for p in (out / "mosaics").glob("*.png")] == ["reference.png"]
    assert load_world(out).condition_names == ("reference",)


def test_same_seed_same_world_files(tmp_path: Path, fake_procedural: FakeRenderer) -> None:
    a = load_world(build_world(small_spec(conditions=["reference"]), tmp_path / "a"))
    fake_procedural.calls.clear()
    b = load_world(build_world(small_spec(conditions=["reference"]), tmp_path / "b"))
    assert np.array_equal(a.mosaic().image_rgb, b.mosaic().image_rgb)
    assert (tmp_path / "a" / "tiles" / "raw" / "r2c2.png").read_bytes() == (
        tmp_path / "b" / "tiles" / "raw" / "r2c2.png"
    ).read_bytes()


# --- imagery worlds -------------------------------------------------------------------------


def _image_with_sidecar(tmp_path: Path) -> tuple[Path, tuple[float, float]]:
    image = textured_image(400, 300, seed=5)
    draw_marker(image, 260, 120)
    path = write_image_rgb(image, tmp_path / "area.png")
    sidecar = {
        "gsd_m": 0.5,
        "origin_latitude_deg": 40.01,
        "origin_longitude_deg": -83.0,
        "attribution": "synthetic",
    }
    (tmp_path / "area.json").write_text(json.dumps(sidecar))
    lat, lon = load_mosaic(path).latlon_from_pixel(260, 120)
    return path, (float(lat), float(lon))


def test_world_from_image_and_sidecar(tmp_path: Path) -> None:
    path, marker_latlon = _image_with_sidecar(tmp_path)
    spec = small_spec(
        source={"kind": "mosaic", "path": str(path)},
        conditions=["reference"],
        origin_latitude_deg=None,
        origin_longitude_deg=None,
        area_width_m=None,
        area_height_m=None,
    )
    world = load_world(build_world(spec, tmp_path / "w"))
    assert world.manifest.source_kind == "mosaic" and world.manifest.attribution == "synthetic"
    assert not world.has_layout and world.condition_names == ("reference",)
    # Default area: the imagery (200 m x 150 m) less the 14 m margin on every side, centred on its centre.
    assert world.area_bounds_enu_m == pytest.approx((-86.0, -61.0, 86.0, 61.0), abs=0.5)
    mosaic = world.mosaic()
    expected = mosaic.pixel_from_latlon(*marker_latlon)
    found = marker_centroid(mosaic.image_rgb)
    assert math.hypot(found[0] - float(expected[0]), found[1] - float(expected[1])) < 0.1
    with pytest.raises(WorldError, match="cannot be rendered without a procedural layout"):
        world.mosaic("winter-snow-noon-clear")


def test_area_larger_than_the_imagery(tmp_path: Path) -> None:
    path, _ = _image_with_sidecar(tmp_path)  # 200 m x 150 m
    spec = small_spec(
        source={"kind": "mosaic", "path": str(path)},
        conditions=["reference"],
        origin_latitude_deg=None,
        origin_longitude_deg=None,
        area_width_m=180.0,
        area_height_m=100.0,
    )
    with pytest.raises(
        ConfigError, match=r"needs 208 m x 128 m centred on the origin, more than the imagery covers"
    ):
        build_world(spec, tmp_path / "w")
    assert not (tmp_path / "w").exists()


def test_world_from_naip_geotiff(tmp_path: Path, naip_2016: Path) -> None:
    spec = small_spec(
        source={"kind": "mosaic", "path": str(naip_2016)},
        conditions=["reference"],
        origin_latitude_deg=None,
        origin_longitude_deg=None,
        area_width_m=None,
        area_height_m=None,
        gsd_m=None,
        margin_m=100.0,
        # The paper's grid scaled to 5 m/px imagery: 300 m x 250 m spacing, 640 m x 360 m raw tiles.
        grid={"rows": 10, "cols": 10, "spacing_east_m": 300.0, "spacing_north_m": 250.0},
        tiles={
            "raw_size_px": [256, 144],
            "raw_footprint_m": [640.0, 360.0],
            "match_size_px": [128, 96],
            "match_footprint_m": [480.0, 360.0],
        },
    )
    world = load_world(build_world(spec, tmp_path / "naip"))
    mosaic = world.mosaic()
    naip = load_mosaic(naip_2016)
    assert mosaic.georef.is_north_up and mosaic.gsd_m == pytest.approx(naip.gsd_m)
    # Pixels agree with the GeoTIFF at the same latitude/longitude.
    rng = np.random.default_rng(2)
    cols = rng.integers(10, mosaic.shape_px[0] - 10, 300)
    rows = rng.integers(10, mosaic.shape_px[1] - 10, 300)
    lat, lon = mosaic.latlon_from_pixel(cols, rows)
    ncols, nrows = naip.pixel_from_latlon(lat, lon)
    ours = mosaic.image_rgb[rows, cols].astype(float)
    theirs = naip.image_rgb[np.round(nrows).astype(int), np.round(ncols).astype(int)].astype(float)
    near = (np.abs(ncols - np.round(ncols)) < 0.1) & (np.abs(nrows - np.round(nrows)) < 0.1)
    assert near.sum() > 3
    assert np.abs(ours - theirs)[near].mean() < 8.0
    assert world.landmark_tile("r9c9", kind="raw").shape == (144, 256, 3)


# --- presets and bad input ----------------------------------------------------------------------


def test_default_preset_from_installed_package() -> None:
    assert "residential-block" in preset_names()
    spec = load_preset("residential-block")
    assert (spec.grid.rows, spec.grid.cols, spec.grid.spacing_east_m, spec.grid.spacing_north_m) == (
        10,
        10,
        40.0,
        30.0,
    )
    assert (spec.area_width_m, spec.area_height_m, spec.gsd_m) == (400.0, 300.0, 0.1)
    assert spec.origin_latitude_deg == pytest.approx(
        40.0, abs=0.1
    ) and spec.origin_longitude_deg == pytest.approx(-83.02, abs=0.1)
    for season in (*SWEEP_SEASONS, "winter-bare"):
        for time_of_day in TIMES_OF_DAY:
            assert (
                f"{season}-{time_of_day}-clear" in spec.conditions
                and f"{season}-{time_of_day}-haze" in spec.conditions
            )
    # The margin keeps raw tiles and 45-degree-rotated matching views of edge landmarks (+-10 m jitter) on the mosaic.
    from uasnav.world.builder import _check_tiles_inside

    extent = (spec.area_width_m + 2 * spec.margin_m, spec.area_height_m + 2 * spec.margin_m)  # type: ignore[operator]
    _check_tiles_inside(spec, extent)
    half_diag = math.hypot(96.0, 72.0) / 2
    assert 180.0 + 10.0 + half_diag <= extent[0] / 2 and 135.0 + 10.0 + half_diag <= extent[1] / 2
    import uasnav

    preset_file = Path(uasnav.__file__).parent / "world" / "presets" / "residential-block.yaml"
    assert preset_file.is_file()


def test_unknown_preset() -> None:
    with pytest.raises(ConfigError, match=r"unknown world preset 'nope'; presets: .*residential-block"):
        load_preset("nope")


def test_grid_larger_than_area() -> None:
    with pytest.raises(
        ConfigError, match=r"grid 3 x 3 at 20 m x 15 m covers 60 m x 45 m.*larger than the area 50 m x 45 m"
    ):
        small_spec(area_width_m=50.0)


def test_misspelt_spec_key_in_file(tmp_path: Path) -> None:
    path = tmp_path / "world.yaml"
    path.write_text("name: x\ngrid:\n  rowz: 3\n")
    with pytest.raises(ConfigError, match=rf"{path}: unknown key 'grid.rowz' \(misspelt\?\)"):
        load_spec_file(path)


def test_unknown_condition_and_missing_reference() -> None:
    with pytest.raises(ConfigError, match="unknown conditions"):
        small_spec(conditions=["reference", "summer-midnight-clear"])
    with pytest.raises(ConfigError, match="must include the reference condition"):
        small_spec(conditions=["summer-noon-clear"])


def test_margin_too_small_for_tiles(tmp_path: Path, fake_procedural: FakeRenderer) -> None:
    with pytest.raises(ConfigError, match="increase margin_m"):
        build_world(small_spec(margin_m=2.0), tmp_path / "w")
    assert not (tmp_path / "w" / MANIFEST_NAME).exists()


def test_out_folder_that_is_not_a_world(tmp_path: Path) -> None:
    (tmp_path / "stuff.txt").write_text("mine")
    with pytest.raises(WorldError, match=r"holds files that no world build wrote \(stuff.txt\)"):
        build_world(small_spec(), tmp_path)
    assert (tmp_path / "stuff.txt").read_text() == "mine"


def _checksums(folder: Path) -> dict[str, str]:
    import hashlib

    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_a_folder_that_looks_like_an_interrupted_build_is_refused_untouched(tmp_path: Path) -> None:
    """Issue 18 #2: ``tiles/holiday.jpg`` and ``cache/mosaics/keep.txt``, no manifest, no journal."""
    out = tmp_path / "photos"
    (out / "tiles").mkdir(parents=True)
    (out / "cache" / "mosaics").mkdir(parents=True)
    (out / "tiles" / "holiday.jpg").write_bytes(b"\xff\xd8 my holiday")
    (out / "cache" / "mosaics" / "keep.txt").write_text("keep")
    before = _checksums(out)
    for overwrite in (False, True):
        with pytest.raises(WorldError) as refused:
            build_world(small_spec(), out, overwrite=overwrite)
        assert "cache/mosaics/keep.txt" in str(refused.value) and "tiles/holiday.jpg" in str(refused.value)
    assert _checksums(out) == before


def test_a_rebuild_deletes_only_what_builds_wrote(tmp_path: Path, fake_procedural: FakeRenderer) -> None:
    """A user's files inside a world folder (beside the build's, in its own subfolders) survive a
    rebuild; the build's files of conditions no longer built, and on-demand mosaics, do not."""
    out = build_world(small_spec(), tmp_path / "w")
    load_world(out).mosaic("autumn-noon-clear")  # an on-demand mosaic, cached in the folder
    cached = sorted((out / "cache" / "mosaics").glob("*.png"))
    assert cached
    (out / "notes.md").write_text("my notes")
    (out / "tiles" / "raw" / "my-sketch.png").write_bytes(b"sketch")
    (out / "mosaics" / "keep").mkdir()
    (out / "mosaics" / "keep" / "x.txt").write_text("x")
    mine = {
        k: v
        for k, v in _checksums(out).items()
        if k in ("notes.md", "tiles/raw/my-sketch.png", "mosaics/keep/x.txt")
    }
    build_world(small_spec(conditions=["reference"]), out)
    after = _checksums(out)
    assert {k: after.get(k) for k in mine} == mine, "every user file intact"
    assert not any(p.exists() for p in cached), "the on-demand mosaics of the old build are gone"
    assert [p.name for p in (out / "mosaics").glob("*.png")] == ["reference.png"]


def test_an_interrupted_build_is_resumed_over_its_own_files_only(
    tmp_path: Path, fake_procedural: FakeRenderer
) -> None:
    out = build_world(small_spec(), tmp_path / "w")
    (out / MANIFEST_NAME).unlink()  # as a build killed before its last step leaves it
    (out / "tiles" / "mine.txt").write_text("mine")
    build_world(small_spec(), out, overwrite=False)
    assert (out / "tiles" / "mine.txt").read_text() == "mine"
    assert load_world(out).condition_names


def test_a_world_of_an_older_uasnav_without_a_journal_is_not_deleted(
    tmp_path: Path, fake_procedural: FakeRenderer
) -> None:
    from uasnav.world.build_journal import JOURNAL_NAME

    out = build_world(small_spec(), tmp_path / "w")
    (out / JOURNAL_NAME).unlink()
    before = _checksums(out)
    with pytest.raises(WorldError, match="kept no record of the files it wrote"):
        build_world(small_spec(), out, overwrite=True)
    assert _checksums(out) == before


def test_load_world_errors(tmp_path: Path, fake_procedural: FakeRenderer) -> None:
    with pytest.raises(WorldError, match="does not exist"):
        load_world(tmp_path / "absent")
    (tmp_path / "empty").mkdir()
    with pytest.raises(WorldError, match=r"has no world\.json"):
        load_world(tmp_path / "empty")
    out = build_world(small_spec(conditions=["reference"]), tmp_path / "w")
    data = json.loads((out / MANIFEST_NAME).read_text())
    data["schema_version"] = 99
    (out / MANIFEST_NAME).write_text(json.dumps(data))
    with pytest.raises(WorldError, match="schema_version 99 is not the supported 1"):
        load_world(out)


# --- the real procedural generator --------------------------------------------------------------


def test_procedural_world_real_renderer(tmp_path: Path) -> None:
    if not all(
        hasattr(procedural, name) for name in ("LayoutSpec", "generate_layout", "render_ground", "Layout")
    ):
        pytest.skip(
            "uasnav.world.procedural does not export LayoutSpec/generate_layout/render_ground/Layout yet"
        )
    spec = small_spec(conditions=["reference", "winter-snow-noon-clear"], gsd_m=0.5)
    world = load_world(build_world(spec, tmp_path / "real"))
    reference = world.mosaic()
    snow = world.mosaic("winter-snow-noon-clear")
    assert reference.shape_px == snow.shape_px == (176, 146)
    assert not np.array_equal(reference.image_rgb, snow.image_rgb)
    assert float(snow.image_rgb.mean()) > float(reference.image_rgb.mean())  # snow is brighter than summer
    again = load_world(build_world(spec, tmp_path / "again"))
    assert np.array_equal(again.mosaic().image_rgb, reference.image_rgb)  # same seed, same world


def test_workers_do_not_change_the_world(tmp_path: Path) -> None:
    """The real generator: 2 forked render workers write byte-identical files to 1 in-process."""
    spec = small_spec(
        conditions=["reference", "summer-noon-clear", "winter-snow-evening-clear", "autumn-noon-wet"]
    )
    serial = build_world(spec, tmp_path / "serial", workers=1)
    parallel = build_world(spec, tmp_path / "parallel", workers=2)
    from uasnav.world.build_journal import JOURNAL_NAME, recorded_paths

    skip = (MANIFEST_NAME, JOURNAL_NAME)  # the journal's lines come in the workers' order
    files = sorted(p.relative_to(serial) for p in serial.rglob("*") if p.is_file() and p.name not in skip)
    assert len(files) > 2 * 9 + 4
    assert files == sorted(
        p.relative_to(parallel) for p in parallel.rglob("*") if p.is_file() and p.name not in skip
    )
    assert (
        recorded_paths(serial)
        == recorded_paths(parallel)
        == {p.as_posix() for p in files}
        | {
            MANIFEST_NAME,
            MANIFEST_NAME + ".tmp",
        }
    )
    for rel in files:
        assert (serial / rel).read_bytes() == (parallel / rel).read_bytes(), rel
    a, b = load_world(serial), load_world(parallel)
    assert a.manifest.conditions == b.manifest.conditions
    assert a.manifest.landmarks == b.manifest.landmarks


def test_workers_must_be_positive(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="workers=0"):
        build_world(small_spec(), tmp_path / "w", workers=0)


def test_a_failing_render_worker_fails_the_build(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An error in a forked worker reaches the caller as itself (no hang, no world.json)."""
    real = procedural.render_ground

    def render(layout: Any, ground: GroundCondition, **site: float) -> np.ndarray:
        if ground.season == "winter-snow":
            raise WorldError("snow renderer broke")
        return real(layout, ground, **site)

    monkeypatch.setattr(procedural, "render_ground", render)
    spec = small_spec(conditions=["reference", "summer-noon-clear", "winter-snow-noon-clear"])
    with pytest.raises(WorldError, match="snow renderer broke"):
        build_world(spec, tmp_path / "w", workers=2)
    assert not (tmp_path / "w" / MANIFEST_NAME).exists()


def test_workers_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(builder.WORKERS_ENV, "1")
    assert builder._worker_count(None, 5) == 1
    assert builder._worker_count(2, 5) == 2  # an explicit argument wins
    monkeypatch.setenv(builder.WORKERS_ENV, "two")
    with pytest.raises(ConfigError, match="UASNAV_WORLD_WORKERS='two'"):
        builder._worker_count(None, 5)


def test_the_progress_bar_shows_the_last_steps(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 18: with forked workers the bar stood still at 15/19 while the reference process wrote
    the tiles, the preview and the layout; now each of those steps, and the manifest, moves it."""

    class Recorder:
        bars: ClassVar[list[Recorder]] = []

        def __init__(self, *, total: int, **_: Any) -> None:
            self.total, self.n, self.postfixes = total, 0, []
            Recorder.bars.append(self)

        def update(self, n: int = 1) -> None:
            self.n += n
            self.postfixes.append((self.n, self.postfix))

        def set_postfix_str(self, text: str) -> None:
            self.postfix = text

        postfix = ""

        def close(self) -> None:
            pass

    monkeypatch.setattr(builder, "tqdm", Recorder)
    spec = small_spec(conditions=["reference", "summer-noon-clear", "winter-snow-evening-clear"])
    build_world(spec, tmp_path / "w", workers=2, progress=True)
    (bar,) = Recorder.bars
    assert bar.n == bar.total
    shown = [text for _, text in bar.postfixes]
    assert shown[-4:] == [
        "reference tiles and preview written",
        "layout saved",
        "manifest",
        "written",
    ] or shown[-4:] == ["layout saved", "reference tiles and preview written", "manifest", "written"]
    assert [n for n, _ in bar.postfixes] == list(range(1, bar.total + 1)), "one step at a time, none skipped"
