"""The composed simulator with a world: ground mesh, camera frames at the camera rate, stream."""

from __future__ import annotations

import time
import urllib.request

import numpy as np
import pytest

from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.simulator import SimConfig, Simulator


@pytest.fixture(scope="module")
def small_world(tmp_path_factory: pytest.TempPathFactory):
    from uasnav.world import build_world, load_preset, load_world

    spec = load_preset("residential-block").replaced(
        area_width_m=80.0,
        area_height_m=60.0,
        grid={"rows": 2, "cols": 2, "spacing_east_m": 40.0, "spacing_north_m": 30.0},
        conditions=["reference"],
    )
    return load_world(build_world(spec, tmp_path_factory.mktemp("world")))


# The PyBullet renderers cost 45-125 ms a frame on a CPU (20 frames per simulated second):
# the default run uses the exact-homography renderer, the PyBullet ones run with -m slow.
@pytest.mark.parametrize(
    "renderer",
    ["warp", pytest.param("tiny", marks=pytest.mark.slow), pytest.param("auto", marks=pytest.mark.slow)],
)
def test_simulator_renders_frames_over_the_world_and_streams_them(small_world, renderer: str) -> None:
    config = SimConfig(mavlink=None, stream_port=0, renderer=renderer, params={"MIS_TAKEOFF_ALT": 30.0})
    with Simulator(config, world=small_world) as sim:
        assert sim.georef == small_world.georef
        assert sim.camera is not None and sim.stream is not None
        sim.commander.arm()
        sim.commander.takeoff()
        for _ in range(60 * 40):
            sim.step()
            if sim.commander.mode is Px4Mode.AUTO_LOITER:
                break
        frame = sim.render_frame()
        assert frame.image_bgr.shape == (480, 640, 3) and frame.image_bgr.dtype == np.uint8
        assert frame.timestamp_s == pytest.approx(sim.time_s)
        assert frame.image_bgr.std() > 5.0  # textured ground, not the background colour
        # Frames also come at the camera rate while stepping, stamped with simulation time.
        first = sim.latest_frame
        sim.advance(0.5)
        assert sim.latest_frame is not first and sim.latest_frame.timestamp_s > first.timestamp_s
        # Moving 20 m east changes the view.
        lat, lon, _ = sim.georef.geodetic_from_enu((20.0, 0.0, 0.0))
        sim.commander.reposition(float(lat), float(lon), float("nan"))
        sim.advance(12.0)
        moved = sim.render_frame()
        diff = np.abs(moved.image_bgr.astype(np.int16) - frame.image_bgr.astype(np.int16)).mean()
        assert diff > 5.0
        with urllib.request.urlopen(sim.stream.frame_url, timeout=5) as response:
            body = response.read()
        assert body[:2] == b"\xff\xd8"  # a JPEG


# 0.12 s: TinyRenderer on a quiet CPU; 0.35 s: on a loaded one, longer than the clock's
# 0.25 s lag limit (which used to rebase the clock on every frame: 0.3x real time, measured).
@pytest.mark.parametrize("render_s", [0.12, 0.35])
def test_slow_renderer_drops_frames_instead_of_slowing_real_time(small_world, render_s: float) -> None:
    config = SimConfig(mavlink=None, renderer="warp", speed_factor=1.0)
    with Simulator(config, world=small_world) as sim:
        assert sim.camera is not None
        render = sim.camera.render

        def slow_render(state):
            time.sleep(render_s)
            return render(state)

        sim.camera.render = slow_render  # type: ignore[method-assign]
        start = time.monotonic()
        sim.run(2.0)
        wall = time.monotonic() - start
        assert wall < 2.8  # physics kept (nearly) real time
        # At most about half of the wall time goes to the camera.
        assert 2 <= sim.frames_rendered <= 1 + 2.0 * 0.5 / render_s + 1
        assert sim.frames_rendered + sim.frames_dropped == pytest.approx(40, abs=3)  # 20 Hz x 2 s
