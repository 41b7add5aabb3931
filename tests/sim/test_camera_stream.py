"""The MJPEG/HTTP camera stream: OpenCV reads it, frames keep their timestamps, bounded and clean."""

from __future__ import annotations

import http.client
import json
import socket
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator

import cv2
import numpy as np
import pytest

from uasnav.errors import SimError
from uasnav.sim.camera_stream import BOUNDARY, CameraStreamServer
from uasnav.sim.state import Frame

TIMEOUT_S = 5.0


def _frame(index: int) -> Frame:
    """A frame whose content encodes its index (a grey level), stamped 0.05 s per index."""
    image = np.zeros((120, 160, 3), np.uint8)
    image[:, :] = (index * 10) % 250
    cv2.putText(image, str(index), (20, 80), cv2.FONT_HERSHEY_SIMPLEX, 2.0, (255, 255, 255), 3)
    return Frame(timestamp_s=index * 0.05, image_bgr=image)


class _Publisher:
    """Publishes numbered frames at ``rate_hz`` from a thread, for at most ``limit_s``."""

    def __init__(self, server: CameraStreamServer, rate_hz: float = 40.0, limit_s: float = 20.0) -> None:
        self.server = server
        self.period_s = 1.0 / rate_hz
        self.limit_s = limit_s
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        deadline = time.monotonic() + self.limit_s
        index = 1
        while not self.stop.is_set() and time.monotonic() < deadline:
            self.server.publish(_frame(index))
            index += 1
            self.stop.wait(self.period_s)

    def __enter__(self) -> _Publisher:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(TIMEOUT_S)


@pytest.fixture
def server() -> Iterator[CameraStreamServer]:
    srv = CameraStreamServer(max_clients=2).start()
    try:
        yield srv
    finally:
        srv.close()


def test_opencv_videocapture_reads_the_mjpeg_stream(server: CameraStreamServer) -> None:
    with _Publisher(server):
        capture = cv2.VideoCapture(server.stream_url, cv2.CAP_FFMPEG)
        try:
            assert capture.isOpened(), f"OpenCV could not open {server.stream_url}"
            assert capture.getBackendName() == "FFMPEG"
            grey_levels = []
            deadline = time.monotonic() + 10.0
            while len(grey_levels) < 10 and time.monotonic() < deadline:
                ok, image = capture.read()
                if ok:
                    assert image.shape == (120, 160, 3)
                    grey_levels.append(int(np.median(image[:, :5])))
        finally:
            capture.release()
    assert len(grey_levels) == 10
    # Frames arrive in order (the grey level grows by 10 per frame, modulo wrap-around).
    steps = np.diff(grey_levels) % 250
    assert (steps > 0).sum() >= 8


def test_stream_parts_carry_the_sim_timestamp(server: CameraStreamServer) -> None:
    with (
        _Publisher(server),
        socket.create_connection(("127.0.0.1", server.port), timeout=TIMEOUT_S) as sock,
    ):
        sock.sendall(b"GET /stream.mjpg HTTP/1.0\r\nHost: x\r\n\r\n")
        data = b""
        deadline = time.monotonic() + TIMEOUT_S
        while data.count(b"X-Timestamp:") < 4 and time.monotonic() < deadline:
            data += sock.recv(65536)
    head, _, body = data.partition(b"\r\n\r\n")
    assert b"200 OK" in head and f"boundary={BOUNDARY}".encode() in head
    parts = [p for p in body.split(f"--{BOUNDARY}\r\n".encode()) if b"X-Timestamp" in p]
    assert len(parts) >= 3
    for part in parts[:3]:
        headers = dict(
            line.split(": ", 1)
            for line in part.split(b"\r\n\r\n", 1)[0].decode().split("\r\n")
            if ": " in line
        )
        seq, stamp = int(headers["X-Frame-Seq"]), float(headers["X-Timestamp"])
        assert stamp == pytest.approx(seq * 0.05)  # the publisher's frame i is stamped 0.05 i
        assert float(headers["X-Sim-Timestamp"]) == stamp
        jpeg = part.split(b"\r\n\r\n", 1)[1][: int(headers["Content-Length"])]
        decoded = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert decoded.shape == (120, 160, 3)


def test_single_frame_and_status_endpoints(server: CameraStreamServer) -> None:
    with pytest.raises(urllib.error.HTTPError) as before:
        urllib.request.urlopen(server.frame_url, timeout=TIMEOUT_S)
    assert before.value.code == 503
    server.publish(_frame(7))
    with urllib.request.urlopen(server.frame_url, timeout=TIMEOUT_S) as response:
        assert response.headers["Content-Type"] == "image/jpeg"
        assert float(response.headers["X-Sim-Timestamp"]) == pytest.approx(0.35)
        assert response.headers["X-Frame-Seq"] == "1"
        image = cv2.imdecode(np.frombuffer(response.read(), np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (120, 160, 3)
    assert abs(int(np.median(image[:, :5])) - 70) <= 3
    with urllib.request.urlopen(server.status_url, timeout=TIMEOUT_S) as response:
        status = json.loads(response.read())
    assert status["latest_seq"] == 1 and status["latest_timestamp_s"] == pytest.approx(0.35)
    assert (status["width_px"], status["height_px"]) == (160, 120)
    assert status["frames_published"] == 1 and status["jpeg_encoded"] == 1
    with pytest.raises(urllib.error.HTTPError) as missing:
        urllib.request.urlopen(server.base_url + "/nope", timeout=TIMEOUT_S)
    assert missing.value.code == 404


def test_in_process_access_without_http() -> None:
    server = CameraStreamServer()  # not started: in-process use needs no socket
    assert server.latest() is None
    assert server.wait_for_frame(0, timeout_s=0.05) is None
    seq = server.publish(_frame(3))
    assert seq == 1 and server.latest() is not None and server.latest().timestamp_s == pytest.approx(0.15)  # type: ignore[union-attr]
    got = server.wait_for_frame(0, timeout_s=0.05)
    assert got is not None and got[0] == 1
    waiter: list[object] = []
    thread = threading.Thread(target=lambda: waiter.append(server.wait_for_frame(1, timeout_s=TIMEOUT_S)))
    thread.start()
    time.sleep(0.05)
    server.publish(_frame(4))
    thread.join(TIMEOUT_S)
    assert waiter and waiter[0] is not None and waiter[0][0] == 2  # type: ignore[index]
    assert server.status()["jpeg_encoded"] == 0  # nobody watched: nothing was encoded
    with pytest.raises(SimError, match="uint8"):
        server.publish(Frame(0.0, np.zeros((4, 4, 3), np.float32)))


def test_stream_clients_are_bounded(server: CameraStreamServer) -> None:
    server.publish(_frame(1))
    streams = []
    try:
        for _ in range(2):
            conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=TIMEOUT_S)
            conn.request("GET", "/stream.mjpg")
            response = conn.getresponse()
            assert response.status == 200
            streams.append((conn, response))
        extra = http.client.HTTPConnection("127.0.0.1", server.port, timeout=TIMEOUT_S)
        extra.request("GET", "/stream.mjpg")
        assert extra.getresponse().status == 503
        extra.close()
        assert server.status()["streams_rejected"] == 1
    finally:
        for conn, response in streams:
            response.close()  # an HTTP/1.0 response owns the socket; closing the connection is not enough
            conn.close()
    # Closed clients free their slots (their threads notice within a wait slice or a write).
    deadline = time.monotonic() + TIMEOUT_S
    while server.status()["streams_active"] > 0 and time.monotonic() < deadline:
        server.publish(_frame(2))
        time.sleep(0.05)
    assert server.status()["streams_active"] == 0


def test_close_ends_open_streams_quickly() -> None:
    server = CameraStreamServer().start()
    server.publish(_frame(1))
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=TIMEOUT_S)
    conn.request("GET", "/stream.mjpg")
    response = conn.getresponse()
    assert response.status == 200
    port = server.port
    started = time.monotonic()
    server.close(timeout_s=3.0)
    assert time.monotonic() - started < 10.0  # its 3 s bound (milliseconds when idle); never a hang
    assert server.status()["streams_active"] == 0
    response.close()
    conn.close()
    with pytest.raises(OSError), socket.create_connection(("127.0.0.1", port), timeout=1.0):
        pass
    server.close()  # idempotent


def test_a_port_in_use_is_a_sim_error() -> None:
    with CameraStreamServer() as first, pytest.raises(SimError, match="another port"):
        CameraStreamServer(port=first.port).start()


def test_rate_cap_limits_the_stream() -> None:
    capped = CameraStreamServer(max_rate_hz=5.0).start()
    try:
        with (
            _Publisher(capped, rate_hz=50.0),
            socket.create_connection(("127.0.0.1", capped.port), timeout=TIMEOUT_S) as sock,
        ):
            sock.sendall(b"GET /stream.mjpg HTTP/1.0\r\n\r\n")
            data = b""
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:
                sock.settimeout(max(0.01, deadline - time.monotonic()))
                try:
                    data += sock.recv(65536)
                except TimeoutError:
                    break
        parts = data.count(b"X-Timestamp:")
        assert 3 <= parts <= 7, f"{parts} frames in 1 s at a 5 Hz cap"
    finally:
        capped.close()


def test_a_connection_flood_is_refused_and_the_server_recovers(server: CameraStreamServer) -> None:
    """Idle sockets beyond max_clients + 8 are closed at once; once they go, the server answers."""
    idle = []
    try:
        for _ in range(16):
            idle.append(socket.create_connection(("127.0.0.1", server.port), timeout=TIMEOUT_S))
        deadline = time.monotonic() + TIMEOUT_S
        while server.status()["connections_refused"] < 6 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert server.status()["connections_refused"] == 16 - (2 + 8)
    finally:
        for sock in idle:
            sock.close()
    deadline = time.monotonic() + TIMEOUT_S
    status = None
    while status is None and time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(server.status_url, timeout=1.0) as response:
                status = json.loads(response.read())
        except (urllib.error.URLError, ConnectionError):
            time.sleep(0.05)
    assert status is not None and status["max_clients"] == 2
