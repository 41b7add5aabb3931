"""Rendering: texel colours survive both PyBullet renderers, all renderers agree, frames carry effects."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _camera_support import connect_or_skip, patch_texture, smooth_texture, state_at

from uasnav.errors import SimError
from uasnav.perturbation import ImageEffects
from uasnav.sim import pybullet_scene
from uasnav.sim.camera import CameraConfig, DownwardCamera, project_ground_point, warp_ground_view
from uasnav.sim.ground_mesh import bake_ground_mesh
from uasnav.sim.state import Frame

POSES = (
    dict(position_enu_m=(0.0, 0.0, 60.0)),
    dict(position_enu_m=(14.0, -9.0, 52.0), yaw_enu_rad=0.4),
    dict(position_enu_m=(-18.0, 11.0, 48.0), roll_rad=0.1, pitch_rad=-0.12, yaw_enu_rad=2.2),
)


@pytest.fixture(scope="module")
def textures(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    patches = patch_texture()
    smooth = smooth_texture()
    return {
        "patch": (patches, bake_ground_mesh(patches, tmp_path_factory.mktemp("patch"))),
        "smooth": (smooth, bake_ground_mesh(smooth, tmp_path_factory.mktemp("smooth"))),
    }


@pytest.mark.parametrize("renderer", ["egl", "tiny", "warp"])
def test_rendered_colour_equals_texture_colour(renderer: str, textures) -> None:  # type: ignore[no-untyped-def]
    """Flat shading: inside a uniform patch the pixel is the texel, in every renderer (±2)."""
    texture, mesh = textures["patch"]
    scene = connect_or_skip(renderer, mesh)
    try:
        camera = DownwardCamera(scene, ground=texture)
        state = state_at((3.0, -2.0, 40.0), yaw_enu_rad=1.2)
        rgb = camera.render_rgb(state)
        pose = camera.pose(state)
        compared = 0
        # Patch centres: 6 m patches start at the texture's corner (-120, 90), so centres are 3 + 6k.
        for east in 3.0 + 6.0 * np.arange(-5, 5):
            for north in 3.0 + 6.0 * np.arange(-4, 4):
                col_t, row_t = texture.pixel_from_enu(east, north)
                expected = texture.image_rgb[round(row_t), round(col_t)]
                pixel = project_ground_point((east, north, 0.0), pose, camera.intrinsics)
                assert pixel is not None
                col, row = round(pixel[0]), round(pixel[1])
                if not (0 <= col < 640 and 0 <= row < 480):
                    continue
                got = rgb[row, col]
                assert np.abs(got.astype(int) - expected.astype(int)).max() <= 2, (
                    f"{renderer}: pixel {(col, row)} is {got.tolist()}, texel colour {expected.tolist()}"
                )
                compared += 1
        assert compared >= 30
    finally:
        pybullet_scene.disconnect(scene)


@pytest.mark.parametrize("renderer", ["egl", "tiny"])
def test_pybullet_renderers_agree_with_the_exact_warp(renderer: str, textures) -> None:  # type: ignore[no-untyped-def]
    texture, mesh = textures["smooth"]
    scene = connect_or_skip(renderer, mesh)
    warp = connect_or_skip("warp", None)
    try:
        rendered_camera = DownwardCamera(scene, ground=texture)
        warp_camera = DownwardCamera(warp, ground=texture)
        for pose_kwargs in POSES:
            state = state_at(**pose_kwargs)  # type: ignore[arg-type]
            diff = np.abs(
                rendered_camera.render_rgb(state).astype(int) - warp_camera.render_rgb(state).astype(int)
            )
            # TinyRenderer samples texels nearest-neighbour, EGL and the warp bilinearly.
            assert diff.mean() < 3.0, f"{renderer} vs warp at {pose_kwargs}: mean |diff| {diff.mean():.2f}"
            assert np.percentile(diff, 99) <= 12, f"{renderer} vs warp: p99 |diff| {np.percentile(diff, 99)}"
    finally:
        pybullet_scene.disconnect(scene)
        pybullet_scene.disconnect(warp)


def test_warp_paints_background_outside_the_ground_and_above_the_horizon() -> None:
    texture = smooth_texture()
    camera = DownwardCamera(pybullet_scene.connect("warp"), ground=texture)
    background = np.array(pybullet_scene.BACKGROUND_RGB)
    # Far beyond the east edge of the ground (texture ends at east = 120 m).
    off_ground = camera.render_rgb(state_at((400.0, 0.0, 60.0)))
    assert (off_ground == background).all()
    # Pitched 80 deg nose-up: the camera looks at the horizon, the upper image misses the ground.
    steep = camera.render_rgb(state_at((0.0, 0.0, 30.0), pitch_rad=-math.radians(80.0)))
    assert (steep[0] == background).all()
    assert not (steep[-1] == background).all()
    # Underground: nothing but background.
    below = warp_ground_view(texture, camera.pose(state_at((0.0, 0.0, -1.0))), camera.intrinsics)
    assert (below == background).all()


def test_warp_requires_the_ground_texture() -> None:
    scene = pybullet_scene.connect("warp")
    with pytest.raises(SimError, match="ground"):
        DownwardCamera(scene)


def test_frame_is_bgr_with_the_sim_timestamp() -> None:
    texture = patch_texture()
    camera = DownwardCamera(pybullet_scene.connect("warp"), ground=texture)
    state = state_at((3.0, -2.0, 40.0), time_s=12.345)
    frame = camera.render(state)
    assert isinstance(frame, Frame)
    assert frame.timestamp_s == 12.345
    assert frame.image_bgr.shape == (480, 640, 3) and frame.image_bgr.dtype == np.uint8
    rgb = camera.render_rgb(state)
    assert np.array_equal(frame.image_bgr, rgb[:, :, ::-1])  # identity effects, no motion: unchanged


def test_effects_are_seeded_and_applied_per_frame() -> None:
    texture = smooth_texture()
    effects = ImageEffects(noise_std=0.03, haze=0.2, rain=0.3)
    state = state_at((0.0, 0.0, 60.0))
    a = DownwardCamera(pybullet_scene.connect("warp"), ground=texture, effects=effects, seed=7)
    b = DownwardCamera(pybullet_scene.connect("warp"), ground=texture, effects=effects, seed=7)
    c = DownwardCamera(pybullet_scene.connect("warp"), ground=texture, effects=effects, seed=8)
    first_a, first_b = a.render(state).image_bgr, b.render(state).image_bgr
    assert np.array_equal(first_a, first_b)
    assert not np.array_equal(first_a, c.render(state).image_bgr)
    assert not np.array_equal(first_a, a.render(state).image_bgr)  # fresh noise every frame
    clean = a.render_rgb(state)[:, :, ::-1].astype(float)
    # Haze lifts dark pixels towards the airlight and lowers the contrast.
    assert first_a.astype(float).std() < clean.std()


def test_motion_blur_follows_the_body_rates_and_exposure() -> None:
    """A yaw-free pitch rate q smears the image along the image vertical by focal * q * exposure."""
    texture = patch_texture()
    exposure_s = 0.02
    camera = DownwardCamera(
        pybullet_scene.connect("warp"), CameraConfig(exposure_time_s=exposure_s), ground=texture, seed=0
    )
    still = camera.render(state_at((1.0, 1.0, 40.0))).image_bgr.astype(float)
    rate = 1.5  # rad/s about body y (pitch)
    moving = camera.render(state_at((1.0, 1.0, 40.0), angular_velocity_flu_rad_s=(0.0, rate, 0.0))).image_bgr
    moving = moving.astype(float)
    # Gradient energy (a blur keeps the total variation of an edge but spreads it out): the
    # vertical one collapses, the horizontal one survives.
    grad_y_still = np.square(np.diff(still, axis=0)).mean()
    grad_y_moving = np.square(np.diff(moving, axis=0)).mean()
    grad_x_still = np.square(np.diff(still, axis=1)).mean()
    grad_x_moving = np.square(np.diff(moving, axis=1)).mean()
    assert grad_y_moving < 0.25 * grad_y_still
    assert grad_x_moving > 0.6 * grad_x_still
    # A horizontal patch edge is smeared over focal * rate * exposure = 400 * 1.5 * 0.02 = 12 px:
    # the pixels that changed around it are those within 6 px of it.
    col = 320
    still_column = still[:, col, :]
    changed = np.abs(moving[:, col, :] - still_column).max(axis=1) > 3
    edges = np.nonzero(np.abs(np.diff(still_column, axis=0)).max(axis=1) > 40)[0]
    edges = edges[(edges > 30) & (edges < 450)]
    assert edges.size > 0
    for edge in edges[:3]:
        smeared_px = int(np.count_nonzero(changed[edge - 20 : edge + 21]))
        assert 12 - 3 <= smeared_px <= 12 + 1, f"edge at row {edge} smeared over {smeared_px} px, expected 12"
    # Without motion blur in the effects nothing smears.
    unblurred = DownwardCamera(
        pybullet_scene.connect("warp"),
        CameraConfig(exposure_time_s=exposure_s),
        ground=texture,
        effects=ImageEffects(motion_blur=False),
    ).render(state_at((1.0, 1.0, 40.0), angular_velocity_flu_rad_s=(0.0, rate, 0.0)))
    assert np.array_equal(unblurred.image_bgr.astype(float), still)


def test_several_scenes_render_independently_in_one_process() -> None:
    texture = patch_texture()
    mesh = bake_ground_mesh(texture)
    first = connect_or_skip("tiny", mesh)
    second = connect_or_skip("tiny", None)  # no ground in this one
    try:
        state = state_at((0.0, 0.0, 50.0))
        with_ground = DownwardCamera(first).render_rgb(state)
        without = DownwardCamera(second).render_rgb(state)
        assert (without == np.array(pybullet_scene.BACKGROUND_RGB)).all()
        assert not (with_ground == np.array(pybullet_scene.BACKGROUND_RGB)).all()
    finally:
        pybullet_scene.disconnect(first)
        pybullet_scene.disconnect(second)


def test_only_one_egl_scene_at_a_time() -> None:
    """The EGL plugin is process-global: a second EGL scene would corrupt the first one's frames."""
    first = connect_or_skip("egl", None)
    try:
        with pytest.raises(SimError, match="already renders with EGL"):
            pybullet_scene.connect("egl")
        fallback = pybullet_scene.connect("auto")
        assert fallback.renderer == "tiny"
        pybullet_scene.disconnect(fallback)
        assert pybullet_scene.egl_available()[0] is False
    finally:
        pybullet_scene.disconnect(first)
    again = pybullet_scene.connect("egl")
    assert again.renderer == "egl"
    pybullet_scene.disconnect(again)


@pytest.mark.parametrize("renderer", ["egl", "tiny"])
def test_collision_bodies_with_an_invisible_visual_do_not_show(renderer: str, textures) -> None:  # type: ignore[no-untyped-def]
    """The simulator's composition: a collision plane at z = 0 first, the ground, a vehicle box.

    With ``invisible_visual_shape`` neither body appears in the frame (without it TinyRenderer
    draws the collision plane over the ground and EGL crashes on the plane).
    """
    import pybullet as p

    texture, mesh = textures["smooth"]
    scene = connect_or_skip(renderer, None)
    try:
        cid = scene.client_id
        plane = p.createCollisionShape(p.GEOM_PLANE, planeNormal=[0, 0, 1], physicsClientId=cid)
        p.createMultiBody(
            0.0, plane, pybullet_scene.invisible_visual_shape(cid), [0, 0, 0], physicsClientId=cid
        )
        pybullet_scene.load_ground(scene, mesh)
        box = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.25, 0.25, 0.08], physicsClientId=cid)
        p.createMultiBody(
            2.0, box, pybullet_scene.invisible_visual_shape(cid), [3.0, -2.0, 40.0], physicsClientId=cid
        )
        # A second vehicle 10 m below the camera would be in view if it were drawn.
        p.createMultiBody(
            2.0, box, pybullet_scene.invisible_visual_shape(cid), [3.0, -2.0, 30.0], physicsClientId=cid
        )
        state = state_at((3.0, -2.0, 40.0))
        rendered = DownwardCamera(scene).render_rgb(state)
        exact = DownwardCamera(pybullet_scene.connect("warp"), ground=texture).render_rgb(state)
        diff = np.abs(rendered.astype(int) - exact.astype(int)).max(axis=2)
        assert (diff > 20).mean() < 1e-3, (
            f"{renderer}: {(diff > 20).mean():.3%} of the pixels show something else"
        )
    finally:
        pybullet_scene.disconnect(scene)


@pytest.mark.parametrize("renderer", ["egl", "tiny"])
def test_camera_over_the_real_vehicle_and_ground_plane(renderer: str, textures) -> None:  # type: ignore[no-untyped-def]
    """The simulator's order: collision plane (no visual), ground, quadrotor; the frame is the ground.

    Guards two PyBullet traps handled in ``pybullet_scene``: the EGL crash on a collision-only
    first body, and TinyRenderer drawing the collision plane over the ground.
    """
    from uasnav.sim.pybullet_vehicle import PyBulletQuadrotor, add_ground_plane

    texture, mesh = textures["smooth"]
    scene = connect_or_skip(renderer, None)
    try:
        add_ground_plane(scene.client_id)
        pybullet_scene.load_ground(scene, mesh)
        vehicle = PyBulletQuadrotor(scene.client_id, initial_position_enu_m=(3.0, -2.0, 40.0))
        state = vehicle.state
        rendered = DownwardCamera(scene).render_rgb(state)
        exact = DownwardCamera(pybullet_scene.connect("warp"), ground=texture).render_rgb(state)
        diff = np.abs(rendered.astype(int) - exact.astype(int)).max(axis=2)
        assert (diff > 20).mean() < 1e-3, (
            f"{renderer}: {(diff > 20).mean():.3%} of the pixels are not the ground"
        )
    finally:
        pybullet_scene.disconnect(scene)
