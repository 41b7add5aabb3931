"""The composed simulator with a world: ground mesh, camera frames at the camera rate, stream."""

from __future__ import annotations

import time
import urllib.request

import numpy as np
import pytest

from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.simulator import SimConfig, Simulator


@pytest.fixture(scope="module")
def small_world(tiny_world):
    return tiny_world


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
        # The mechanism, in counts: at most about half of the wall time goes to the camera (the
        # frames rendered bound it), the other frames are dropped, none is lost from the tally.
        assert 2 <= sim.frames_rendered <= 1 + 2.0 * 0.5 / render_s + 1
        assert sim.frames_rendered + sim.frames_dropped == pytest.approx(40, abs=3)  # 20 Hz x 2 s
        # And so the physics kept (nearly) real time: 2.0 s on an idle machine; the bound is
        # generous for a loaded one and still below the 0.3x real time (6.7 s) of the old loop.
        assert wall < 6.0


def test_render_on_demand_renders_only_when_asked(small_world) -> None:
    config = SimConfig(mavlink=None, renderer="warp", camera_rate_hz=20.0, render_on_demand=True)
    with Simulator(config, world=small_world) as sim:
        sim.advance(2.0)
        assert sim.frames_rendered == 0 and sim.latest_frame is None
        frame = sim.render_frame()
        assert frame.timestamp_s == pytest.approx(sim.time_s) and sim.latest_frame is frame


@pytest.mark.parametrize("rate_hz", [5.0, 20.0])
def test_camera_rate_sets_frames_per_simulated_second(small_world, rate_hz: float) -> None:
    config = SimConfig(mavlink=None, renderer="warp", camera_rate_hz=rate_hz)
    with Simulator(config, world=small_world) as sim:
        sim.advance(2.0)
        assert sim.frames_rendered == pytest.approx(2.0 * rate_hz, abs=1)


def test_sim_cli_start_position_from_landmark_or_metres(small_world) -> None:
    from uasnav.errors import ConfigError
    from uasnav.sim.commands import _start_position

    assert _start_position(None, None) == (0.0, 0.0, 0.0)
    assert _start_position("20,-15", None) == (20.0, -15.0, 0.0)
    landmark = small_world.grid.landmark("r0c1")
    assert _start_position("r0c1", small_world) == pytest.approx(
        (landmark.center_east_m, landmark.center_north_m, 0.0)
    )
    with pytest.raises(ConfigError, match="needs --world"):
        _start_position("r0c1", None)
    with pytest.raises(ConfigError, match="two numbers"):
        _start_position("a,b", None)
    with pytest.raises(ConfigError, match="r<row>c<col>"):
        _start_position("north", small_world)
