"""The 3D scene in the simulator: geometry with parallax and occlusion, rendered by EGL and TinyRenderer.

* a roof corner lands on the pinhole projection of its 3D point within 1 px, at the frame centre
  and at its edge, where it leans ~6 m (~40 px) away from its footprint;
* a tree crown hides a ground marker under it;
* flat and 3D scenes agree on ground away from objects;
* the 3D camera's composite (objects rasterised over the warped ground) looks like the renderer
  drawing the ground meshes too;
* ``warp`` refuses 3D, TinyRenderer draws it, frames are byte-identical per seed.
"""

from __future__ import annotations

import logging
import math

import cv2
import numpy as np
import pytest
from _camera_support import connect_or_skip, refine_corner

from uasnav.errors import ConfigError, SimError
from uasnav.perturbation import REFERENCE
from uasnav.sim import pybullet_scene, world_scene
from uasnav.sim.camera import (
    CameraConfig,
    DownwardCamera,
    camera_pose,
    project_ground_point,
    warp_ground_view,
)
from uasnav.sim.ground_mesh import GroundTexture, bake_ground_mesh, bake_object_tiles
from uasnav.sim.world_scene import SceneRenderer, nadir_state, prepare_scene
from uasnav.world.buildings import triangulate_polygon
from uasnav.world.procedural import LayoutObjects, LayoutSpec, Tree, render_ground
from uasnav.world.procedural.layout import rasterize
from uasnav.world.procedural.meshes import build_footprint_meshes
from uasnav.world.procedural.scene3d import build_scene_3d, covered_mask, scene_mosaic
from uasnav.world.sun import sun_position

RENDERERS = ["egl", "tiny"]
GSD_M = 0.1
TOP_LEFT = (-60.0, 45.0)  # 120 m x 90 m of ground
SIZE_PX = (1200, 900)


def _scene_with(renderer: str, ground_rgb: np.ndarray, tiles, tmp_path, name: str):  # type: ignore[no-untyped-def]
    ground = GroundTexture(np.ascontiguousarray(ground_rgb), GSD_M, *TOP_LEFT)
    mesh = bake_ground_mesh(ground, tmp_path / f"{name}-ground", texture_gsd_m=0.15)
    scene = connect_or_skip(renderer, mesh)
    if tiles:
        pybullet_scene.load_ground(scene, bake_object_tiles(tiles, tmp_path / f"{name}-objects"))
    return scene


def _boxes(footprints_enu: list[tuple[float, float, float, float]], height_m: float):  # type: ignore[no-untyped-def]
    """Flat-roofed boxes (the GeoJSON extrusion path) with yellow roofs (no blue) over black ground."""
    image = np.zeros((SIZE_PX[1], SIZE_PX[0], 3), np.uint8)
    solids = []
    for west, south, east, north in footprints_enu:
        ring_enu = np.array([[west, south], [east, south], [east, north], [west, north]])
        ring = np.stack([ring_enu[:, 0] - TOP_LEFT[0], TOP_LEFT[1] - ring_enu[:, 1]], axis=1)
        c0, c1 = round(ring[:, 0].min() / GSD_M), round(ring[:, 0].max() / GSD_M)
        r0, r1 = round(ring[:, 1].min() / GSD_M), round(ring[:, 1].max() / GSD_M)
        image[r0:r1, c0:c1] = (255, 255, 0)
        solids.append((ring, triangulate_polygon(ring_enu), height_m))
    sun = sun_position(REFERENCE.ground.sun, latitude_deg=40.0, longitude_deg=-83.0)
    meshes = build_footprint_meshes(solids, image, GSD_M, TOP_LEFT, sun, REFERENCE.ground)
    return meshes.tiles


@pytest.mark.parametrize("renderer", RENDERERS)
def test_roof_corners_land_on_their_pinhole_projection(renderer: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    height = 8.0
    centre_box = (1.0, 1.0, 5.0, 5.0)  # outer (north-east) corner near the principal point
    edge_box = (32.0, 18.0, 38.0, 24.0)  # outer corner at (612, 55) px: near the top-right edge
    tiles = _boxes([centre_box, edge_box], height)
    scene = _scene_with(renderer, np.zeros((SIZE_PX[1], SIZE_PX[0], 3), np.uint8), tiles, tmp_path, "boxes")
    try:
        camera = DownwardCamera(scene)
        state = nadir_state(0.0, 0.0, altitude_m=60.0)
        rgb = camera.render_rgb(state)
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
        pose = camera_pose(state)
        for box in (centre_box, edge_box):
            corner = np.array([box[2], box[3], height])
            expected = np.array(project_ground_point(corner, pose, camera.intrinsics))
            found = refine_corner(gray, expected)
            error = float(np.hypot(*(found - expected)))
            assert error <= 1.0, (
                f"{renderer}: roof corner {corner} at {found}, pinhole says {expected} ({error:.2f} px)"
            )
            footprint = np.array(
                project_ground_point(np.array([box[2], box[3], 0.0]), pose, camera.intrinsics)
            )
            lean_px = float(np.hypot(*(expected - footprint)))
            if box is edge_box:
                # The lean is real: ~6 m at 48 m off axis, ~40 px, away from the optical axis.
                assert lean_px > 35 and found[0] > footprint[0] and found[1] < footprint[1]
                # The roof is yellow where it leans to.
                assert gray[round(expected[1]) + 3, round(expected[0]) - 3] > 200
        # Walls facing the optical axis are drawn (siding colour, not ground black, not the yellow roof).
        wall_px = project_ground_point(np.array([32.0, 21.0, 3.0]), pose, camera.intrinsics)
        assert wall_px is not None
        assert rgb[round(wall_px[1]), round(wall_px[0]), 2] > 25  # roof and ground have no blue
    finally:
        pybullet_scene.disconnect(scene)


def _one_tree_scene():  # type: ignore[no-untyped-def]
    """A 120 m x 90 m layout with one maple (radius 5 m, crown 4-14 m) at ENU (0, 0), and its 3D scene."""
    spec = LayoutSpec(width_m=120.0, height_m=90.0, seed=2)
    tree = Tree(
        index=0,
        center_m=(60.0, 45.0),
        radius_m=5.0,
        height_m=14.0,
        crown_base_m=4.0,
        species="maple",
        variant=0,
    )
    layout = rasterize(spec, LayoutObjects(trees=(tree,)))
    ground = REFERENCE.ground
    mosaic = render_ground(layout, ground, latitude_deg=40.0, longitude_deg=-83.0)
    scene = build_scene_3d(
        layout, ground, mosaic, latitude_deg=40.0, longitude_deg=-83.0, top_left_enu_m=TOP_LEFT
    )
    return layout, mosaic, scene


@pytest.mark.parametrize("renderer", RENDERERS)
def test_a_tree_hides_a_ground_marker_under_it(renderer: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    _, _, built = _one_tree_scene()
    ground = built.ground_rgb.copy()
    # A 1.2 m magenta marker on the ground under the crown, 1.5 m from the trunk.
    c, r = round((60.0 + 1.5) / GSD_M), round(45.0 / GSD_M)
    ground[r - 6 : r + 6, c - 6 : c + 6] = (255, 0, 255)
    marker_enu = np.array([1.5, 0.0, 0.0])

    def magenta(image: np.ndarray) -> np.ndarray:
        i = image.astype(int)
        return (i[..., 0] > 200) & (i[..., 2] > 200) & (i[..., 1] < 80)

    state = nadir_state(-25.0, 0.0, altitude_m=60.0)  # the line of sight passes through the crown
    for with_objects in (False, True):
        scene = _scene_with(
            renderer, ground, built.meshes.tiles if with_objects else [], tmp_path, f"tree{with_objects}"
        )
        try:
            camera = DownwardCamera(scene)
            image = camera.render_rgb(state)
            px = project_ground_point(marker_enu, camera_pose(state), camera.intrinsics)
            assert px is not None
            seen = magenta(image)
            if with_objects:
                assert seen.sum() == 0, f"{renderer}: {seen.sum()} marker pixels show through the crown"
                crown = image[round(px[1]), round(px[0])].astype(int)
                assert crown[1] > crown[0] and crown[1] > crown[2]  # foliage green where the marker is
            else:
                assert seen[round(px[1]) - 2 : round(px[1]) + 3, round(px[0]) - 2 : round(px[0]) + 3].all()
        finally:
            pybullet_scene.disconnect(scene)


@pytest.mark.parametrize("renderer", RENDERERS)
def test_flat_and_3d_agree_on_ground_away_from_objects(renderer: str, tiny_world, tmp_path) -> None:  # type: ignore[no-untyped-def]
    state = nadir_state(6.0, -4.0, altitude_m=60.0, heading_ned_rad=0.4)
    frames = {}
    try:
        with SceneRenderer(
            tiny_world, scene="3d", renderer=renderer, effects=False, cache_root=tmp_path
        ) as views:
            frames["3d"] = views.camera.render_rgb(state)
            prepared = views.prepared
    except SimError as error:
        pytest.skip(f"renderer {renderer!r} unavailable: {error}")
    # The 3D camera warps its ground (the renderer draws only the objects): the flat scene drawn
    # the same way, from the flat mosaic at the same texel size, is the like-for-like reference
    # (EGL's and TinyRenderer's own flat ground against warp: tests/sim/test_camera_render.py).
    assert prepared.ground_by_warp and prepared.ground_texture is not None
    # The map's mosaic is an orthophoto (leaned, misregistered, its own camera response): the 3D
    # scene textures from the layout rendered unleaned (scene_mosaic), and so does this reference.
    world_mosaic = GroundTexture.from_mosaic(tiny_world.mosaic())
    origin = tiny_world.georef
    scene_rgb = scene_mosaic(
        tiny_world.layout(),
        tiny_world.resolve_condition("reference").ground,
        world_mosaic.image_rgb,
        latitude_deg=origin.latitude_deg,
        longitude_deg=origin.longitude_deg,
    )
    unleaned = GroundTexture(
        np.ascontiguousarray(scene_rgb),
        world_mosaic.gsd_m,
        world_mosaic.top_left_east_m,
        world_mosaic.top_left_north_m,
    )
    flat = unleaned.resampled(prepared.ground_texture.gsd_m)
    frames["flat"] = warp_ground_view(flat, camera_pose(state), CameraConfig().intrinsics)
    # Where objects are drawn: render the objects alone (no ground: the background colour elsewhere).
    only = connect_or_skip(renderer, None)
    try:
        assert prepared.objects is not None
        pybullet_scene.load_ground(only, prepared.objects)
        objects_rgb = DownwardCamera(only).render_rgb(state)
    finally:
        pybullet_scene.disconnect(only)
    drawn = np.any(objects_rgb != np.array(pybullet_scene.BACKGROUND_RGB, np.uint8), axis=2)
    # Where the flat mosaic shows roofs and crowns (the ground there differs by design).
    mosaic = tiny_world.mosaic()
    mask = covered_mask(tiny_world.layout())
    mask_texture = GroundTexture(
        np.ascontiguousarray(np.repeat(mask[:, :, None] * 255, 3, axis=2)),
        mosaic.georef.gsd_m,
        mosaic.georef.top_left_east_m,
        mosaic.georef.top_left_north_m,
    )
    covered = (
        warp_ground_view(
            mask_texture, camera_pose(state), CameraConfig().intrinsics, background_rgb=(255, 255, 255)
        )[..., 0]
        > 0
    )
    excluded = cv2.dilate((drawn | covered).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    far = ~excluded
    assert far.mean() > 0.25, f"only {far.mean():.0%} of the frame is ground away from objects"
    diff = np.abs(frames["flat"].astype(int) - frames["3d"].astype(int)).max(axis=2)[far]
    assert diff.mean() < 0.5 and np.percentile(diff, 99) <= 3, (diff.mean(), np.percentile(diff, 99))
    # ... while the frames as a whole differ: the 3D scene shows walls, leaning roofs, trunks.
    whole = np.abs(frames["flat"].astype(int) - frames["3d"].astype(int)).max(axis=2)
    assert (whole > 30).mean() > 0.05


@pytest.mark.parametrize("renderer", RENDERERS)
def test_objects_over_the_warped_ground_look_like_drawing_everything(
    renderer: str, tiny_world, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    """The 3D camera's composite (warped ground, rasterised objects) against the renderer drawing
    the ground meshes too: the tolerance of warp against EGL/TinyRenderer on flat ground."""
    state = nadir_state(-7.0, 5.0, altitude_m=60.0, heading_ned_rad=-0.3)
    try:
        with SceneRenderer(
            tiny_world, scene="3d", renderer=renderer, effects=False, cache_root=tmp_path
        ) as views:
            composite = views.camera.render_rgb(state)
            prepared = views.prepared
    except SimError as error:
        pytest.skip(f"renderer {renderer!r} unavailable: {error}")
    everything = connect_or_skip(renderer, None)
    try:
        world_scene.load_scene(everything, prepared, ground_meshes=True)
        drawn = DownwardCamera(everything).render_rgb(state)
    finally:
        pybullet_scene.disconnect(everything)
    diff = np.abs(composite.astype(int) - drawn.astype(int)).max(axis=2)
    # warp against a renderer's texture sampling (mean < 3 on flat ground); the ground under the
    # objects has sharp shadow and paving edges, where TinyRenderer's unfiltered texels differ most.
    assert diff.mean() < 3.0 and np.percentile(diff, 99) <= 24, (diff.mean(), np.percentile(diff, 99))
    assert (diff > 60).mean() < 0.002, "objects missing or misplaced in the composite"


def test_an_epoch_condition_flies_over_the_epoch_in_3d(tiny_world, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """``reference+4y`` bakes its own 3D scene, whose objects are the epoch's (what its mosaic draws)."""
    from uasnav.world.procedural.meshes import flight_layout

    today = prepare_scene(tiny_world, "reference", scene="3d", renderer="tiny", cache_root=tmp_path)
    later = prepare_scene(tiny_world, "reference+4y", scene="3d", renderer="tiny", cache_root=tmp_path)
    ground = tiny_world.resolve_condition("reference+4y").ground
    epoch, _ = flight_layout(tiny_world.layout(), ground, latitude_deg=tiny_world.georef.latitude_deg)
    spec = epoch.spec

    def on_area(p: tuple[float, float]) -> int:
        return int(0 <= p[0] < spec.width_m and 0 <= p[1] < spec.height_m)

    objects = epoch.objects
    assert later.info["counts"] == {
        "buildings": sum(on_area(b.parts[0].center_m) for b in objects.buildings),
        "roof_parts": sum(len(b.parts) for b in objects.buildings if on_area(b.parts[0].center_m)),
        "trees": sum(on_area(t.center_m) for t in objects.trees),
        "cars": sum(on_area(c.center_m) for c in objects.cars),
    }
    assert later.info["counts"] != today.info["counts"]
    assert later.ground_texture is not None and today.ground_texture is not None
    assert not np.array_equal(later.ground_texture.image_rgb, today.ground_texture.image_rgb)


def test_warp_refuses_a_3d_scene(tiny_world, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from uasnav.sim.simulator import SimConfig

    # (pydantic reports the ConfigError of the validator as a ValidationError, a ValueError)
    with pytest.raises((ConfigError, ValueError), match=r"'warp' draws flat ground only"):
        SimConfig(scene="3d", renderer="warp")
    with pytest.raises(SimError, match="flat ground only"):
        prepare_scene(tiny_world, scene="3d", renderer="warp", cache_root=tmp_path)
    prepared = prepare_scene(tiny_world, scene="3d", renderer="tiny", cache_root=tmp_path)
    warp = pybullet_scene.connect("warp")
    try:
        with pytest.raises(SimError, match="ignores 3D"):
            world_scene.load_scene(warp, prepared)
    finally:
        pybullet_scene.disconnect(warp)
    with pytest.raises(SimError, match="unknown scene"):
        prepare_scene(tiny_world, scene="2.5d", renderer="tiny")


def test_without_egl_auto_falls_back_to_tiny_and_says_what_it_costs(
    tiny_world, tmp_path, monkeypatch, caplog
) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setattr(pybullet_scene, "_egl_plugin_path", lambda: None)
    caplog.set_level(logging.INFO, logger="uasnav.sim")
    with SceneRenderer(tiny_world, scene="3d", renderer="auto", effects=False, cache_root=tmp_path) as views:
        assert views.renderer == "tiny"
        frame = views.view(0.0, 0.0)
    assert frame.shape == (480, 640, 3) and frame.std() > 10
    messages = " ".join(r.getMessage() for r in caplog.records)
    assert "EGL unavailable" in messages and "TinyRenderer draws the 3D scene" in messages


@pytest.mark.parametrize("renderer", RENDERERS)
def test_3d_frames_are_byte_identical_per_seed(renderer: str, tiny_world, tmp_path) -> None:  # type: ignore[no-untyped-def]
    poses = [(0.0, 0.0, 0.0), (12.0, -5.0, 0.7), (-20.0, 10.0, 2.0)]
    runs = []
    for seed in (3, 3, 4):
        try:
            runs.append(
                world_scene.render_views(
                    tiny_world, poses, "summer-noon-sensor", scene="3d", renderer=renderer, seed=seed
                )
            )
        except SimError as error:
            pytest.skip(f"renderer {renderer!r} unavailable: {error}")
    for a, b in zip(runs[0], runs[1], strict=True):
        assert np.array_equal(a, b)
    assert not np.array_equal(runs[0][0], runs[2][0])  # another seed: other sensor noise


def test_simulator_flies_over_the_3d_scene(tiny_world) -> None:  # type: ignore[no-untyped-def]
    from uasnav.sim.simulator import SimConfig, Simulator

    config = SimConfig(
        scene="3d", renderer="tiny", mavlink=None, camera_rate_hz=10.0, start_position_enu_m=(0.0, 0.0, 0.0)
    )
    with Simulator(config, world=tiny_world) as sim:
        assert sim.prepared_scene.kind == "3d" and sim.prepared_scene.objects is not None
        sim.advance(0.3)
        frame = sim.render_frame()
        assert frame.image_bgr.shape == (480, 640, 3) and sim.frames_rendered >= 3
        assert sim.prepared_scene.triangle_count > 1000
    assert math.isfinite(frame.timestamp_s)


@pytest.mark.parametrize("renderer", RENDERERS)
def test_true_and_perspective_orthophotos_of_the_3d_scene(renderer: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from uasnav.sim.orthophoto import lean_vector, render_ortho_view

    height = 8.0
    box = (1.0, 1.0, 5.0, 5.0)
    scene = _scene_with(
        renderer, np.zeros((SIZE_PX[1], SIZE_PX[0], 3), np.uint8), _boxes([box], height), tmp_path, "ortho"
    )
    try:
        bounds = (-4.0, -4.0, 10.0, 10.0)  # 140 x 140 px at 0.1 m
        for lean_deg, azimuth_deg in ((0.0, 0.0), (10.0, 135.0), (6.0, 300.0)):
            image = render_ortho_view(scene, bounds, GSD_M, lean_deg=lean_deg, lean_azimuth_deg=azimuth_deg)
            gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32)
            shift = lean_vector(lean_deg, azimuth_deg) * height
            for corner in ((box[0], box[1]), (box[2], box[3]), (box[0], box[3]), (box[2], box[1])):
                east, north = corner[0] + shift[0], corner[1] + shift[1]
                # Pixel of a ground point: (east - west) / gsd - 0.5 (pixel centres at integers).
                expected = np.array([(east - bounds[0]) / GSD_M - 0.5, (bounds[3] - north) / GSD_M - 0.5])
                found = refine_corner(gray, expected)
                # Corners on the lit side of a leaned box border its walls, not ground: check the others.
                if lean_deg > 0 and float(np.dot([corner[0] - 3.0, corner[1] - 3.0], shift)) < 0:
                    continue
                assert np.hypot(*(found - expected)) <= 1.0, (renderer, lean_deg, corner, found, expected)
            if lean_deg > 0:
                # The wall facing the satellite shows between the footprint and the leaned roof:
                # its middle (half the height up) lands half the lean away from its footprint.
                edge = box[0] if shift[0] > 0 else box[2]
                east, north = edge + 0.5 * shift[0], 3.0 + 0.5 * shift[1]
                wall = image[
                    round((bounds[3] - north) / GSD_M - 0.5), round((east - bounds[0]) / GSD_M - 0.5)
                ]
                assert wall[2] > 60, (
                    renderer,
                    lean_deg,
                    wall,
                )  # siding (has blue), not roof (none) or ground
    finally:
        pybullet_scene.disconnect(scene)


def test_perspective_ortho_world_is_a_new_world_with_leaned_reference_tiles(tiny_world, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from uasnav.sim.orthophoto import perspective_ortho_world
    from uasnav.world import load_world

    original_tile = np.array(tiny_world.landmark_tile("r0c0"))
    out = perspective_ortho_world(tiny_world, tmp_path / "leaned", lean_deg=12.0, renderer="auto")
    leaned = load_world(out)
    tile = leaned.landmark_tile("r0c0")
    assert tile.shape == original_tile.shape
    difference = np.abs(tile.astype(int) - original_tile).mean()
    assert difference > 3.0  # roofs and crowns moved, walls appeared
    assert np.array_equal(
        np.array(tiny_world.landmark_tile("r0c0")), original_tile
    )  # the original is untouched
    assert (out / "ORTHO.txt").is_file()
    with pytest.raises(SimError, match="exists"):
        perspective_ortho_world(tiny_world, out)


def test_egl_and_tiny_draw_the_same_3d_scene(tiny_world, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The light is baked and every face carries the up normal: both renderers draw the texels."""
    state = nadir_state(-10.0, 8.0, altitude_m=60.0, heading_ned_rad=0.3)
    frames = {}
    for renderer in RENDERERS:
        try:
            with SceneRenderer(
                tiny_world, scene="3d", renderer=renderer, effects=False, cache_root=tmp_path
            ) as views:
                frames[renderer] = views.camera.render_rgb(state).astype(int)
        except SimError as error:
            pytest.skip(f"renderer {renderer!r} unavailable: {error}")
    diff = np.abs(frames["egl"] - frames["tiny"]).max(axis=2)
    # Object silhouettes rasterise a pixel apart (coverage rules differ); everything else matches.
    assert diff.mean() < 4.0 and np.median(diff) <= 2, (diff.mean(), np.median(diff))


def test_the_sim_command_refuses_warp_with_3d_in_one_line(tiny_world, capsys) -> None:  # type: ignore[no-untyped-def]
    from uasnav.cli import main

    code = main(
        ["sim", "--world", str(tiny_world.root), "--scene", "3d", "--renderer", "warp", "--duration", "0.1"]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith("uasnav: error: renderer 'warp' draws flat ground only")
