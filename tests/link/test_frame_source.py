"""FrameSource: the OpenCV capture source against the simulator's real MJPEG server."""

from __future__ import annotations

import itertools
import threading
import time

import numpy as np
import pytest

from uasnav.errors import ConfigError, LinkError
from uasnav.link.frame_source import CallableFrameSource, VideoCaptureSource, iterate_frames

camera_stream = pytest.importorskip("uasnav.sim.camera_stream")
from uasnav.sim.state import Frame  # noqa: E402


def _image(level: int) -> np.ndarray:
    # A left half at `level`, a textured right half: JPEG keeps the mean of a flat region.
    image = np.zeros((120, 160, 3), np.uint8)
    image[:, :80] = level
    image[:, 80:] = np.random.default_rng(level).integers(0, 255, (120, 80, 3), dtype=np.uint8)
    return image


def _publisher(server: object, stop: threading.Event, rate_hz: float) -> threading.Thread:
    def run() -> None:
        level = 0
        while not stop.is_set():
            server.publish(Frame(time.monotonic(), _image(level % 250)))  # type: ignore[attr-defined]
            level += 10
            time.sleep(1.0 / rate_hz)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_reads_newest_frames_from_the_mjpeg_stream_and_times_out_when_it_stops() -> None:
    server = camera_stream.CameraStreamServer(port=0).start()
    stop = threading.Event()
    thread = _publisher(server, stop, rate_hz=30.0)
    try:
        source = VideoCaptureSource(server.stream_url, open_timeout_s=10.0, expected_size_px=(160, 120))
        try:
            frames = []
            deadline = time.monotonic() + 10.0
            while len(frames) < 5 and time.monotonic() < deadline:
                frame = source.read(timeout_s=5.0)
                if frame is not None:
                    frames.append(frame)
                time.sleep(0.15)  # a slow consumer: must still get the newest frame, not a backlog
            assert len(frames) == 5
            assert all(f.image_bgr.shape == (120, 160, 3) and f.image_bgr.dtype == np.uint8 for f in frames)
            timestamps = [f.timestamp_s for f in frames]
            assert timestamps == sorted(timestamps)
            # Newest-frame semantics: 0.15 s between reads at 30 fps skips ~4 frames each time.
            levels = [round(float(f.image_bgr[:, :80].mean())) for f in frames]
            steps = np.diff(levels)
            assert np.median(steps) >= 20, levels
            stop.set()
            thread.join(2.0)
            # No new frames: reads time out (None) within their bound.
            source.read(timeout_s=0.5)
            started = time.monotonic()
            assert source.read(timeout_s=0.5) is None
            assert time.monotonic() - started < 10.0  # bounded (0.5 s when idle), never a hang
        finally:
            source.close()
    finally:
        stop.set()
        server.close()


def test_unreachable_camera_raises_a_link_error_within_the_deadline() -> None:
    started = time.monotonic()
    with pytest.raises(LinkError, match="could not open camera"):
        VideoCaptureSource("http://127.0.0.1:9/stream.mjpg", open_timeout_s=1.0)
    assert time.monotonic() - started < 10.0


def test_callable_source_and_iteration() -> None:
    images = [np.full((4, 4, 3), i, np.uint8) for i in range(3)]
    queue = list(images)

    def render() -> tuple[float, np.ndarray] | None:
        return (float(len(images) - len(queue)), queue.pop(0)) if queue else None

    source = CallableFrameSource(render)
    frames = list(iterate_frames(source))
    assert [f.timestamp_s for f in frames] == [0.0, 1.0, 2.0]
    assert [f.sequence for f in frames] == [0, 1, 2]
    timestamp, image = frames[1]
    assert timestamp == 1.0 and int(image[0, 0, 0]) == 1  # type: ignore[index]
    with pytest.raises(ConfigError, match="uint8"):
        CallableFrameSource(lambda: (0.0, np.zeros((4, 4), np.float32))).read()


def test_mjpeg_source_gets_the_newest_frame_with_the_vehicle_timestamp() -> None:
    from uasnav.link.frame_source import MjpegStreamSource, open_frame_source

    server = camera_stream.CameraStreamServer(port=0).start()
    stop = threading.Event()
    thread = _publisher(server, stop, rate_hz=30.0)
    try:
        source = open_frame_source(server.stream_url, open_timeout_s=10.0)
        assert isinstance(source, MjpegStreamSource)
        try:
            frames = []
            for _ in range(4):
                frame = source.read(timeout_s=5.0)
                assert frame is not None
                frames.append(frame)
                time.sleep(0.2)
            # The publisher stamps frames with time.monotonic(): the part headers carry it.
            assert all(f.vehicle_time_s is not None for f in frames)
            assert all(abs(f.timestamp_s - f.vehicle_time_s) < 0.5 for f in frames)  # type: ignore[operator]
            sequences = [f.sequence for f in frames]
            assert all(b - a >= 3 for a, b in itertools.pairwise(sequences)), sequences
            assert frames[-1].image_bgr.shape == (120, 160, 3)
        finally:
            source.close()
    finally:
        stop.set()
        thread.join(2.0)
        server.close()
