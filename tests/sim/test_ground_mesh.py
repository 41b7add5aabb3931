"""The baked ground: tiles, files, georeference, reuse, seams, and no collision."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pybullet as p
import pytest
from _camera_support import GSD_M, TOP_LEFT, connect_or_skip, state_at

from uasnav.errors import SimError, WorldError
from uasnav.sim import pybullet_scene
from uasnav.sim.camera import DownwardCamera
from uasnav.sim.ground_mesh import GroundTexture, bake_ground_mesh


def _gradient(width: int, height: int) -> np.ndarray:
    rows, cols = np.mgrid[0:height, 0:width]
    image = np.stack([cols % 256, rows % 256, (cols + rows) % 256], axis=2).astype(np.uint8)
    return image


def test_tiles_cover_the_mosaic_exactly(tmp_path: Path) -> None:
    texture = GroundTexture(_gradient(2500, 1100), 0.1, -100.0, 50.0)
    mesh = bake_ground_mesh(texture, tmp_path, tile_px=1024)
    assert len(mesh.tiles) == 3 * 2
    assert mesh.bounds_enu_m == pytest.approx((-100.0, -60.0, 150.0, 50.0))
    area = sum((t.east_m - t.west_m) * (t.north_m - t.south_m) for t in mesh.tiles)
    assert area == pytest.approx(250.0 * 110.0)
    sizes = sorted({t.texture_size_px for t in mesh.tiles})
    assert sizes == [(452, 76), (452, 1024), (1024, 76), (1024, 1024)]
    first = next(t for t in mesh.tiles if t.urdf_path.stem == "ground_r000_c000")
    assert (first.west_m, first.north_m, first.east_m, first.south_m) == pytest.approx(
        (-100.0, 50.0, 2.4, -52.4)
    )
    # The PNG is the tile plus a one-texel border, padded to a width that is a multiple of 4.
    import cv2

    png = cv2.imread(str(first.texture_path), cv2.IMREAD_COLOR)
    assert png.shape[0] == 1026 and png.shape[1] % 4 == 0 and png.shape[1] >= 1026
    assert np.array_equal(png[1:-1, 1:1025, ::-1], texture.image_rgb[:1024, :1024])
    assert np.array_equal(png[0, 1:1025, ::-1], texture.image_rgb[0, :1024])  # replicated outer edge
    assert np.array_equal(png[1:-1, 1025, ::-1], texture.image_rgb[:1024, 1024])  # the neighbour's column


def test_obj_and_urdf_are_visual_only_and_flat(tmp_path: Path) -> None:
    mesh = bake_ground_mesh(GroundTexture(_gradient(64, 48), 0.5, 0.0, 0.0), tmp_path)
    tile = mesh.tiles[0]
    obj = tile.obj_path.read_text()
    vertices = [
        tuple(float(v) for v in line.split()[1:]) for line in obj.splitlines() if line.startswith("v ")
    ]
    assert vertices == [(0.0, -24.0, 0.0), (32.0, -24.0, 0.0), (32.0, 0.0, 0.0), (0.0, 0.0, 0.0)]
    assert "map_Kd ground_r000_c000.png" in tile.obj_path.with_suffix(".mtl").read_text()
    urdf = tile.urdf_path.read_text()
    assert "<collision" not in urdf and 'rgba="1 1 1 1"' in urdf


def test_bake_is_reused_when_nothing_changed(tmp_path: Path) -> None:
    texture = GroundTexture(_gradient(300, 200), 0.1, 0.0, 0.0)
    first = bake_ground_mesh(texture, tmp_path / "a")
    stamp = first.tiles[0].texture_path.stat().st_mtime_ns
    again = bake_ground_mesh(texture, tmp_path / "a")
    assert again == first and again.tiles[0].texture_path.stat().st_mtime_ns == stamp
    changed = texture.image_rgb.copy()
    changed[0, 0] = 7
    other = bake_ground_mesh(GroundTexture(changed, 0.1, 0.0, 0.0), tmp_path / "a")
    assert other.tiles[0].texture_path.stat().st_mtime_ns >= stamp  # rebaked in place


def test_resampling_keeps_the_extent() -> None:
    texture = GroundTexture(_gradient(1500, 900), 0.1, -10.0, 20.0)
    coarse = texture.resampled(0.15)
    assert (coarse.width_px, coarse.height_px) == (1000, 600)
    assert coarse.bounds_enu_m == pytest.approx(texture.bounds_enu_m)


def test_texture_validation_and_mosaic_adapter() -> None:
    with pytest.raises(WorldError, match="uint8"):
        GroundTexture(np.zeros((10, 10), np.float32), 0.1, 0.0, 0.0)  # type: ignore[arg-type]
    with pytest.raises(WorldError, match="gsd_m"):
        GroundTexture(np.zeros((10, 10, 3), np.uint8), 0.0, 0.0, 0.0)
    with pytest.raises(SimError, match="tile_px"):
        bake_ground_mesh(GroundTexture(np.zeros((10, 10, 3), np.uint8), 0.1, 0.0, 0.0), tile_px=8)
    mosaic = SimpleNamespace(
        image_rgb=np.zeros((20, 30, 3), np.uint8),
        georef=SimpleNamespace(gsd_m=0.1, top_left_east_m=-1.5, top_left_north_m=1.0, rotation_rad=0.0),
    )
    texture = GroundTexture.from_mosaic(mosaic)
    assert texture.bounds_enu_m == pytest.approx((-1.5, -1.0, 1.5, 1.0))
    # The world package's own Mosaic reads the same way, pixel convention included.
    from uasnav.frames import GeoReference
    from uasnav.world.georef import MosaicGeoref
    from uasnav.world.mosaic import Mosaic

    georef = MosaicGeoref(
        gsd_m=0.1, top_left_east_m=-1.5, top_left_north_m=1.0, origin=GeoReference(40.0, -83.0)
    )
    world_texture = GroundTexture.from_mosaic(Mosaic(np.zeros((20, 30, 3), np.uint8), georef))
    assert world_texture.bounds_enu_m == pytest.approx((-1.5, -1.0, 1.5, 1.0))
    east, north = georef.enu_from_pixel(np.array(3.0), np.array(4.0))
    assert world_texture.pixel_from_enu(float(east), float(north)) == pytest.approx((3.0, 4.0))
    rotated = SimpleNamespace(image_rgb=mosaic.image_rgb, georef=SimpleNamespace(gsd_m=0.1, rotation_rad=0.2))
    with pytest.raises(WorldError, match="north-up"):
        GroundTexture.from_mosaic(rotated)


@pytest.mark.parametrize("renderer", ["egl", "tiny"])
def test_no_seams_where_tiles_meet(renderer: str, tmp_path: Path) -> None:
    """A smooth ramp split into tiles renders as the exact warp does, four-tile corners included.

    A tile texture that wrapped around at its edge would blend in its opposite side: a seam.
    """
    rows, cols = np.mgrid[0:1800, 0:2400]
    image = np.stack([cols * 255 // 2399, rows * 255 // 1799, np.full_like(rows, 80)], axis=2).astype(
        np.uint8
    )
    texture = GroundTexture(image, GSD_M, *TOP_LEFT)
    mesh = bake_ground_mesh(texture, tmp_path, tile_px=512)
    scene = connect_or_skip(renderer, mesh)
    try:
        corner = mesh.tiles[0]  # its south-east corner is a four-tile corner
        state = state_at((corner.east_m + 3.0, corner.south_m - 2.0, 40.0), yaw_enu_rad=0.6)
        rgb = DownwardCamera(scene).render_rgb(state)
        exact = DownwardCamera(pybullet_scene.connect("warp"), ground=texture).render_rgb(state)
        diff = np.abs(rgb.astype(int) - exact.astype(int)).max(axis=2)
        assert diff.max() <= 3, (
            f"{renderer}: seam pixels up to {diff.max()} off at {np.argwhere(diff > 3)[:5].tolist()}"
        )
    finally:
        pybullet_scene.disconnect(scene)


def test_ground_is_visual_only(tmp_path: Path) -> None:
    """A ball dropped onto the visual ground falls through it: the mesh never collides."""
    mesh = bake_ground_mesh(GroundTexture(_gradient(200, 200), 0.1, -10.0, 10.0), tmp_path)
    scene = pybullet_scene.connect("tiny")
    try:
        pybullet_scene.load_ground(scene, mesh)
        cid = scene.client_id
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        sphere = p.createCollisionShape(p.GEOM_SPHERE, radius=0.2, physicsClientId=cid)
        ball = p.createMultiBody(1.0, sphere, -1, [0.0, 0.0, 0.5], physicsClientId=cid)
        p.changeDynamics(ball, -1, linearDamping=0.0, physicsClientId=cid)  # PyBullet's default is 0.04
        for _ in range(240):
            p.stepSimulation(physicsClientId=cid)
        z = p.getBasePositionAndOrientation(ball, physicsClientId=cid)[0][2]
        # Free fall for 1 s from 0.5 m: z = 0.5 - g/2 (minus a little for discretisation).
        assert z == pytest.approx(0.5 - 9.81 / 2, abs=0.05)
    finally:
        pybullet_scene.disconnect(scene)


def test_warp_scene_loads_nothing(tmp_path: Path) -> None:
    mesh = bake_ground_mesh(GroundTexture(_gradient(64, 64), 0.1, 0.0, 0.0), tmp_path)
    scene = pybullet_scene.connect("warp")
    try:
        assert pybullet_scene.load_ground(scene, mesh) == []
        assert p.getNumBodies(physicsClientId=scene.client_id) == 0
    finally:
        pybullet_scene.disconnect(scene)


def test_unknown_renderer_is_a_sim_error() -> None:
    with pytest.raises(SimError, match="unknown renderer 'vulkan'"):
        pybullet_scene.connect("vulkan")


def test_auto_falls_back_to_tiny_without_egl_and_says_so(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.setattr(pybullet_scene, "_egl_plugin_path", lambda: None)
    with caplog.at_level("INFO", logger="uasnav.sim.pybullet_scene"):
        scene = pybullet_scene.connect("auto")
    try:
        assert scene.renderer == "tiny"
        assert any(
            "EGL unavailable" in r.getMessage() and "renderer tiny" in r.getMessage() for r in caplog.records
        )
    finally:
        pybullet_scene.disconnect(scene)
    with pytest.raises(SimError, match=r"renderer 'egl' is not available.*use --renderer tiny or auto"):
        pybullet_scene.connect("egl")
    assert pybullet_scene.egl_available() == (False, "the eglRenderer module of pybullet is not installed")


def test_cache_pruning_keeps_recent_bakes(tmp_path: Path) -> None:
    import os

    from uasnav.sim.ground_mesh import prune_cache

    for i in range(5):
        bake_ground_mesh(GroundTexture(np.full((8, 8, 3), i, np.uint8), 0.1, 0.0, 0.0), tmp_path / f"b{i}")
    (tmp_path / "not-a-bake").mkdir()
    old = 1_000_000.0
    for i in range(3):
        os.utime(tmp_path / f"b{i}" / "ground.json", (old + i, old + i))
    assert prune_cache(tmp_path, keep=2, min_age_s=3600.0) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b3", "b4", "not-a-bake"]
    assert prune_cache(tmp_path, keep=0, min_age_s=3600.0) == 0  # the recent ones are too young
