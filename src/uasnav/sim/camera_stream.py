"""The camera's frames for any client: MJPEG over HTTP, a single-frame endpoint, JSON status.

Endpoints (bound to 127.0.0.1 by default):

* ``/stream.mjpg`` — ``multipart/x-mixed-replace`` JPEG stream that
  ``cv2.VideoCapture("http://127.0.0.1:PORT/stream.mjpg")`` (FFmpeg's mpjpeg demuxer), browsers
  and VLC read. Each part carries ``X-Timestamp`` and ``X-Sim-Timestamp`` (both simulation
  seconds) and ``X-Frame-Seq``. ``cv2.VideoCapture`` does not expose part headers: a client
  that needs the sim time of each frame reads parts itself or polls ``/frame.jpg``.
* ``/frame.jpg`` — the latest frame, with ``X-Sim-Timestamp`` and ``X-Frame-Seq`` headers
  (503 before the first frame).
* ``/status.json`` — frames published, latest sim timestamp, size, clients.

In-process consumers skip HTTP: :meth:`CameraStreamServer.latest` and
:meth:`CameraStreamServer.wait_for_frame`. A JPEG is encoded at most once per frame, lazily,
so publishing costs nothing while nobody watches.

The server is threaded with a bounded number of stream clients (others get 503) and of
connections overall (extra ones are closed at once); :meth:`CameraStreamServer.close` stops
it within a bounded time, streams included.
"""

from __future__ import annotations

import http.server
import json
import logging
import socketserver
import threading
import time
from dataclasses import dataclass
from types import TracebackType
from typing import Any

import cv2
import numpy as np

from uasnav.errors import SimError
from uasnav.sim.state import Frame

logger = logging.getLogger(__name__)

BOUNDARY = "uasnavframe"
STREAM_PATH = "/stream.mjpg"
FRAME_PATH = "/frame.jpg"
STATUS_PATH = "/status.json"
_WAIT_SLICE_S = 0.25  # how often a waiting stream re-checks for shutdown


@dataclass(frozen=True)
class _Published:
    seq: int
    frame: Frame


class _Server(socketserver.ThreadingMixIn, http.server.HTTPServer):
    daemon_threads = True
    allow_reuse_address = True
    block_on_close = False

    def __init__(self, address: tuple[str, int], owner: CameraStreamServer, max_connections: int) -> None:
        self.owner = owner
        self._connection_slots = threading.BoundedSemaphore(max_connections)
        super().__init__(address, _Handler)

    def process_request(self, request: Any, client_address: Any) -> None:
        # Bound the number of handler threads: a connection flood cannot exhaust the process.
        if not self._connection_slots.acquire(blocking=False):
            self.owner._count("connections_refused")
            self.shutdown_request(request)
            return
        super().process_request(request, client_address)

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._connection_slots.release()


class _Handler(http.server.BaseHTTPRequestHandler):
    server: _Server
    protocol_version = "HTTP/1.0"
    timeout = 5.0  # a client that stops reading is dropped instead of blocking a thread forever

    def log_message(self, format: str, *args: Any) -> None:
        logger.debug("camera stream %s: " + format, self.client_address[0], *args)

    def do_GET(self) -> None:
        path = self.path.split("?", 1)[0]
        owner = self.server.owner
        if path == STREAM_PATH:
            owner._serve_stream(self)
        elif path == FRAME_PATH:
            owner._serve_frame(self)
        elif path in (STATUS_PATH, "/"):
            self._send_bytes(200, "application/json", json.dumps(owner.status()).encode())
        else:
            self._send_bytes(404, "text/plain", f"no such endpoint {path!r}; try {STREAM_PATH}\n".encode())

    def _send_bytes(
        self, code: int, content_type: str, body: bytes, headers: dict[str, str] | None = None
    ) -> None:
        self.send_response(code)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-cache, no-store")
        for key, value in (headers or {}).items():
            self.send_header(key, value)
        self.end_headers()
        self.wfile.write(body)


class CameraStreamServer:
    """Serves published frames over HTTP; also the in-process latest-frame mailbox.

    ``port=0`` picks a free port (read :attr:`port` after :meth:`start`). ``max_clients``
    bounds simultaneous MJPEG streams; ``max_rate_hz`` optionally caps each stream's rate.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        max_clients: int = 4,
        jpeg_quality: int = 90,
        max_rate_hz: float | None = None,
    ) -> None:
        if not 1 <= max_clients <= 64:
            raise SimError(f"max_clients must be in [1, 64], got {max_clients!r}")
        if not 1 <= jpeg_quality <= 100:
            raise SimError(f"jpeg_quality must be in [1, 100], got {jpeg_quality!r}")
        if max_rate_hz is not None and not max_rate_hz > 0:
            raise SimError(f"max_rate_hz must be positive or None, got {max_rate_hz!r}")
        if not 0 <= port <= 65535:
            raise SimError(f"port must be in [0, 65535], got {port!r}")
        self.host = host
        self._requested_port = port
        self.max_clients = max_clients
        self.jpeg_quality = jpeg_quality
        self.max_rate_hz = max_rate_hz
        self._condition = threading.Condition()
        self._latest: _Published | None = None
        self._jpeg_cache: tuple[int, bytes] | None = None
        self._encode_lock = threading.Lock()
        self._stop = threading.Event()
        self._streams = 0
        self._counters = {
            "frames_published": 0,
            "streams_rejected": 0,
            "connections_refused": 0,
            "jpeg_encoded": 0,
        }
        self._server: _Server | None = None
        self._thread: threading.Thread | None = None
        self._started_monotonic = time.monotonic()

    # --- lifecycle ---------------------------------------------------------------------------

    def start(self) -> CameraStreamServer:
        if self._server is not None:
            return self
        try:
            server = _Server((self.host, self._requested_port), self, max_connections=self.max_clients + 8)
        except OSError as error:
            raise SimError(
                f"camera stream cannot listen on {self.host}:{self._requested_port}: {error}; pick another port"
            ) from None
        self._server = server
        self._stop.clear()
        self._thread = threading.Thread(
            target=server.serve_forever, kwargs={"poll_interval": 0.1}, name="camera-stream", daemon=True
        )
        self._thread.start()
        logger.info("camera stream on %s", self.stream_url)
        return self

    def close(self, timeout_s: float = 3.0) -> None:
        """Stop serving: wake and end the streams, close the socket; bounded by ``timeout_s``."""
        server = self._server
        if server is None:
            return
        deadline = time.monotonic() + timeout_s
        self._stop.set()
        with self._condition:
            self._condition.notify_all()
        server.shutdown()
        server.server_close()
        if self._thread is not None:
            self._thread.join(max(0.0, deadline - time.monotonic()))
        with self._condition:
            while self._streams > 0 and time.monotonic() < deadline:
                self._condition.wait(min(_WAIT_SLICE_S, max(0.0, deadline - time.monotonic())))
            if self._streams > 0:
                logger.warning("camera stream closed with %d stream thread(s) still ending", self._streams)
        self._server = None
        self._thread = None

    def __enter__(self) -> CameraStreamServer:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # --- addresses ---------------------------------------------------------------------------

    @property
    def port(self) -> int:
        if self._server is None:
            raise SimError("the camera stream is not started; call start() first")
        return int(self._server.server_address[1])

    @property
    def base_url(self) -> str:
        host = self.host if self.host not in ("", "0.0.0.0") else "127.0.0.1"
        return f"http://{host}:{self.port}"

    @property
    def stream_url(self) -> str:
        return self.base_url + STREAM_PATH

    @property
    def frame_url(self) -> str:
        return self.base_url + FRAME_PATH

    @property
    def status_url(self) -> str:
        return self.base_url + STATUS_PATH

    # --- in-process access -------------------------------------------------------------------

    def publish(self, frame: Frame) -> int:
        """Make ``frame`` the latest; returns its sequence number (1, 2, ...)."""
        image = frame.image_bgr
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim not in (2, 3):
            got = f"{image.dtype} {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
            raise SimError(f"published frames must hold a uint8 [H, W, 3] BGR image, got {got}")
        with self._condition:
            seq = (self._latest.seq if self._latest is not None else 0) + 1
            self._latest = _Published(seq, frame)
            self._counters["frames_published"] += 1
            self._condition.notify_all()
        return seq

    def latest(self) -> Frame | None:
        """The most recently published frame, or ``None``."""
        published = self._latest
        return None if published is None else published.frame

    def wait_for_frame(self, after_seq: int = 0, timeout_s: float = 1.0) -> tuple[int, Frame] | None:
        """The first frame with sequence number above ``after_seq``, waiting up to ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        with self._condition:
            while True:
                published = self._latest
                if published is not None and published.seq > after_seq:
                    return published.seq, published.frame
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self._stop.is_set():
                    return None
                self._condition.wait(min(remaining, _WAIT_SLICE_S))

    def status(self) -> dict[str, Any]:
        published = self._latest
        shape = None if published is None else np.asarray(published.frame.image_bgr).shape
        with self._condition:
            counters = dict(self._counters)
            streams = self._streams
        return {
            "latest_seq": None if published is None else published.seq,
            "latest_timestamp_s": None if published is None else published.frame.timestamp_s,
            "width_px": None if shape is None else int(shape[1]),
            "height_px": None if shape is None else int(shape[0]),
            "streams_active": streams,
            "max_clients": self.max_clients,
            "jpeg_quality": self.jpeg_quality,
            "uptime_s": time.monotonic() - self._started_monotonic,
            "stream_url": self.stream_url if self._server is not None else None,
            **counters,
        }

    # --- serving (called from handler threads) -----------------------------------------------

    def _count(self, key: str) -> None:
        with self._condition:
            self._counters[key] += 1

    def _jpeg(self, published: _Published) -> bytes:
        with self._encode_lock:
            cache = self._jpeg_cache
            if cache is not None and cache[0] == published.seq:
                return cache[1]
            ok, data = cv2.imencode(
                ".jpg", np.asarray(published.frame.image_bgr), [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality]
            )
            if not ok:
                raise SimError(f"JPEG encoding failed for frame {published.seq}")
            jpeg = data.tobytes()
            self._jpeg_cache = (published.seq, jpeg)
            self._counters["jpeg_encoded"] += 1
            return jpeg

    def _serve_frame(self, handler: _Handler) -> None:
        published = self._latest
        if published is None:
            handler._send_bytes(503, "text/plain", b"no frame published yet\n", {"Retry-After": "1"})
            return
        handler._send_bytes(
            200,
            "image/jpeg",
            self._jpeg(published),
            {"X-Sim-Timestamp": f"{published.frame.timestamp_s:.6f}", "X-Frame-Seq": str(published.seq)},
        )

    def _serve_stream(self, handler: _Handler) -> None:
        with self._condition:
            if self._streams >= self.max_clients:
                self._counters["streams_rejected"] += 1
                rejected = True
            else:
                self._streams += 1
                rejected = False
        if rejected:
            handler._send_bytes(503, "text/plain", f"at most {self.max_clients} streams\n".encode())
            return
        try:
            handler.send_response(200)
            handler.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
            handler.send_header("Cache-Control", "no-cache, no-store")
            handler.send_header("Pragma", "no-cache")
            handler.send_header("Connection", "close")
            handler.end_headers()
            last_seq = 0
            min_interval_s = 0.0 if self.max_rate_hz is None else 1.0 / self.max_rate_hz
            next_send = time.monotonic()
            while not self._stop.is_set():
                got = self.wait_for_frame(last_seq, _WAIT_SLICE_S)
                if got is None:
                    continue
                now = time.monotonic()
                if now < next_send:
                    self._stop.wait(next_send - now)
                    continue
                published = self._latest or _Published(*got)
                jpeg = self._jpeg(published)
                head = (
                    f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n"
                    f"X-Timestamp: {published.frame.timestamp_s:.6f}\r\n"
                    f"X-Sim-Timestamp: {published.frame.timestamp_s:.6f}\r\nX-Frame-Seq: {published.seq}\r\n\r\n"
                ).encode("ascii")
                handler.wfile.write(head + jpeg + b"\r\n")
                handler.wfile.flush()
                last_seq = published.seq
                next_send = now + min_interval_s
        except (TimeoutError, BrokenPipeError, ConnectionResetError, OSError) as error:
            logger.debug("camera stream client %s left: %s", handler.client_address[0], error)
        finally:
            with self._condition:
                self._streams -= 1
                self._condition.notify_all()


__all__ = ["BOUNDARY", "FRAME_PATH", "STATUS_PATH", "STREAM_PATH", "CameraStreamServer"]
