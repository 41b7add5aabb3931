"""Imagery worlds with building footprints (GeoJSON + heights) get extruded buildings in the 3D scene."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from _camera_support import refine_corner

from uasnav.errors import SimError, WorldError
from uasnav.frames import GeoReference
from uasnav.sim.camera import camera_pose, project_ground_point
from uasnav.sim.world_scene import SceneRenderer, nadir_state, scene_source
from uasnav.world.buildings import add_buildings, load_buildings, triangulate_polygon

GSD_M = 0.25
UTM_ORIGIN = (330000.0, 4430000.0)  # UTM 17N, near Columbus, Ohio
ROOF_PX = (260, 300, 180, 220)  # cols, rows of a 10 m x 10 m yellow roof in the GeoTIFF


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _geotiff(path: Path) -> None:
    import rasterio
    from affine import Affine

    image = np.full((400, 480, 3), 60, np.uint8)
    c0, c1, r0, r1 = ROOF_PX
    image[r0:r1, c0:c1] = (255, 255, 0)
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=480,
        height=400,
        count=3,
        dtype="uint8",
        crs="EPSG:32617",
        transform=Affine(GSD_M, 0.0, UTM_ORIGIN[0], 0.0, -GSD_M, UTM_ORIGIN[1]),
    ) as dataset:
        dataset.write(np.transpose(image, (2, 0, 1)))


def _roof_lonlat() -> list[list[float]]:
    from rasterio.warp import transform

    c0, c1, r0, r1 = ROOF_PX
    ring = [(c0, r1), (c1, r1), (c1, r0), (c0, r0), (c0, r1)]  # pixel edges, counter-clockwise on the map
    xs = [UTM_ORIGIN[0] + c * GSD_M for c, _ in ring]
    ys = [UTM_ORIGIN[1] - r * GSD_M for _, r in ring]
    lons, lats = transform("EPSG:32617", "EPSG:4326", xs, ys)
    return [[float(lon), float(lat)] for lon, lat in zip(lons, lats, strict=True)]


@pytest.fixture(scope="module")
def geotiff_world(tmp_path_factory):  # type: ignore[no-untyped-def]
    pytest.importorskip("rasterio", reason="GeoTIFF worlds need the geo extra (rasterio)")
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "world"))
    from test_builder import small_spec

    from uasnav.world import build_world, load_world

    root = tmp_path_factory.mktemp("geotiff-world")
    _geotiff(root / "area.tif")
    spec = small_spec(
        source={"kind": "mosaic", "path": str(root / "area.tif")},
        conditions=["reference"],
        origin_latitude_deg=None,
        origin_longitude_deg=None,
        area_width_m=None,
        area_height_m=None,
        gsd_m=GSD_M,
    )
    world = load_world(build_world(spec, root / "world"))
    geojson = root / "buildings.geojson"
    geojson.write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "properties": {"building": "yes", "height": "9 m"},
                        "geometry": {"type": "Polygon", "coordinates": [_roof_lonlat()]},
                    },
                ],
            }
        )
    )
    assert scene_source(world) is None  # flat until footprints are added
    add_buildings(world.root, geojson)
    assert scene_source(world) == "buildings"
    return world


@pytest.mark.parametrize("renderer", ["egl", "tiny"])
def test_footprints_are_extruded_to_their_height(renderer: str, geotiff_world, tmp_path) -> None:  # type: ignore[no-untyped-def]
    world = geotiff_world
    footprint = load_buildings(world.root / "buildings.geojson", world.georef)[0]
    assert footprint.height_m == 9.0
    centre = footprint.polygon_enu_m.mean(axis=0)
    state = nadir_state(centre[0] - 28.0, centre[1] - 18.0, altitude_m=60.0)
    try:
        views = SceneRenderer(world, scene="3d", renderer=renderer, effects=False, cache_root=tmp_path)
    except SimError as error:
        pytest.skip(f"renderer {renderer!r} unavailable: {error}")
    with views:
        rgb = views.camera.render_rgb(state)
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    pose = camera_pose(state)
    intrinsics = views.camera.intrinsics
    ne = footprint.polygon_enu_m[np.argmax(footprint.polygon_enu_m.sum(axis=1))]  # the corner farthest out
    expected = np.array(project_ground_point(np.array([ne[0], ne[1], 9.0]), pose, intrinsics))
    found = refine_corner(gray, expected)
    # Within 1 px plus the imagery's pixel (0.25 m = 2 px at the roof): the roof texture is the imagery's.
    assert np.hypot(*(found - expected)) <= 1.5, (found, expected)
    at_ground = np.array(project_ground_point(np.array([ne[0], ne[1], 0.0]), pose, intrinsics))
    assert np.hypot(*(expected - at_ground)) > 25  # it leans ~4 m


def test_heights_and_bad_footprints(tmp_path) -> None:  # type: ignore[no-untyped-def]
    origin = GeoReference(40.0, -83.0, 0.0)
    square = [[-83.0, 40.0], [-82.9999, 40.0], [-82.9999, 40.0001], [-83.0, 40.0001], [-83.0, 40.0]]

    def write(features: list[dict]) -> Path:  # type: ignore[type-arg]
        path = tmp_path / "b.geojson"
        path.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
        return path

    def feature(properties: dict, geometry: dict | None = None) -> dict:  # type: ignore[type-arg]
        return {
            "type": "Feature",
            "properties": properties,
            "geometry": geometry or {"type": "Polygon", "coordinates": [square]},
        }

    found = load_buildings(
        write(
            [
                feature({"height": 12}),
                feature({"height": "7.5m"}),
                feature({"building:levels": "3"}),
                feature({}),
            ]
        ),
        origin,
        default_height_m=5.0,
    )
    assert [f.height_m for f in found] == [12.0, 7.5, 9.0, 5.0]
    ring = found[0].polygon_enu_m
    assert (
        ring.shape == (4, 2) and 70 < abs(_cross(ring[1] - ring[0], ring[3] - ring[0])) < 110
    )  # ~8.5 m x 11 m
    multi = {"type": "MultiPolygon", "coordinates": [[square], [square]]}
    assert len(load_buildings(write([feature({"height": 4}, multi)]), origin)) == 2
    with pytest.raises(WorldError, match="Polygon or MultiPolygon"):
        load_buildings(write([feature({}, {"type": "Point", "coordinates": [-83.0, 40.0]})]), origin)
    with pytest.raises(WorldError, match="height"):
        load_buildings(write([feature({"height": 5000})]), origin)
    (tmp_path / "bad.geojson").write_text("{not json")
    with pytest.raises(WorldError, match="cannot read"):
        load_buildings(tmp_path / "bad.geojson", origin)


def test_concave_footprints_triangulate_to_their_area() -> None:
    ell = np.array([[0, 0], [10, 0], [10, 4], [4, 4], [4, 10], [0, 10]], dtype=float)
    triangles = triangulate_polygon(ell)
    assert triangles.shape == (4, 3)
    area = sum(0.5 * abs(_cross(ell[b] - ell[a], ell[c] - ell[a])) for a, b, c in triangles)
    assert area == pytest.approx(64.0)
