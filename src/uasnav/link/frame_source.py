"""Camera frames for the agent: ``(timestamp_s, image_bgr)`` from a URL, a device, or in-process.

* :class:`VideoCaptureSource` opens anything OpenCV's ``VideoCapture`` opens: the simulator's
  MJPEG stream (``http://127.0.0.1:8080/stream.mjpg``), an RTSP camera, ``/dev/video0`` or a
  device index (``"0"``). A reader thread drains the stream continuously so that :meth:`read`
  always returns the *newest* frame: a navigator that is slower than the camera must not act on
  stale, buffered images.
* :class:`CallableFrameSource` wraps an in-process renderer (lockstep runs): each :meth:`read`
  renders one frame at the caller's current time.

Timestamps of a capture source are ``time.monotonic()`` at arrival (the agent's clock in a real
flight); an in-process source returns whatever its renderer says (simulated time).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError, LinkError
from uasnav.image_decode import decode_image

_log = logging.getLogger(__name__)

#: the largest MJPEG part a stream may announce (a 4K JPEG is a few MB): a larger one ends the stream
MAX_FRAME_BYTES = 32 << 20
#: the longest header or boundary line read from a stream
_MAX_HEADER_LINE_BYTES = 8192

ImageBGR = NDArray[np.uint8]


@dataclass(frozen=True)
class CameraFrame:
    """One frame: ``image_bgr`` is ``uint8 [H, W, 3]`` in OpenCV's BGR order."""

    timestamp_s: float
    image_bgr: ImageBGR
    sequence: int = 0
    #: capture time on the vehicle's clock, when the camera stamps frames (the simulator does)
    vehicle_time_s: float | None = None

    def __iter__(self) -> Iterator[object]:
        # Lets callers unpack ``timestamp_s, image_bgr = frame`` as the contract promises.
        yield self.timestamp_s
        yield self.image_bgr


@runtime_checkable
class FrameSource(Protocol):
    """Yields camera frames; ``read`` blocks at most ``timeout_s`` and returns None on timeout."""

    def read(self, *, timeout_s: float = 1.0) -> CameraFrame | None: ...

    def close(self) -> None: ...


def iterate_frames(source: FrameSource, *, timeout_s: float = 1.0) -> Iterator[CameraFrame]:
    """Frames until one read times out (a lost camera ends the iteration)."""
    while True:
        frame = source.read(timeout_s=timeout_s)
        if frame is None:
            return
        yield frame


def _open_target(url: str) -> int | str:
    # A bare integer means a local device index, as with OpenCV's own tools.
    text = url.strip()
    if not text:
        raise ConfigError("camera URL is empty; give e.g. http://127.0.0.1:8080/stream.mjpg or /dev/video0")
    return int(text) if text.isdigit() else text


class VideoCaptureSource:
    """Newest-frame reader over ``cv2.VideoCapture`` (URL, RTSP, device path or index)."""

    def __init__(
        self,
        url: str,
        *,
        open_timeout_s: float = 10.0,
        expected_size_px: tuple[int, int] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        import cv2

        self.url = url
        self._clock = clock
        self._expected_size_px = expected_size_px
        self._condition = threading.Condition()
        self._latest: CameraFrame | None = None
        self._delivered_sequence = -1
        self._sequence = 0
        self._stopped = threading.Event()
        self._failure: str | None = None
        self.frames_received = 0

        target = _open_target(url)
        deadline = time.monotonic() + open_timeout_s
        capture = None
        # The simulator's stream server may still be starting: retry until the deadline.
        while True:
            capture = self._open(cv2, target, open_timeout_s)
            if capture.isOpened():
                break
            capture.release()
            if time.monotonic() >= deadline:
                raise LinkError(
                    f"could not open camera {url!r} within {open_timeout_s:.1f} s; check the URL "
                    "(e.g. http://127.0.0.1:8080/stream.mjpg) and that the stream is running"
                )
            time.sleep(0.2)
        self._capture = capture
        self._thread = threading.Thread(target=self._run, name=f"camera:{url}", daemon=True)
        self._thread.start()

    @staticmethod
    def _open(cv2: Any, target: int | str, open_timeout_s: float) -> Any:
        if isinstance(target, str) and "://" in target:
            # Bounded FFmpeg open/read timeouts: a stalled stream must not block the reader
            # thread forever (close() could then never release the capture safely).
            params = [
                cv2.CAP_PROP_OPEN_TIMEOUT_MSEC,
                int(max(1.0, min(open_timeout_s, 5.0)) * 1000),
                cv2.CAP_PROP_READ_TIMEOUT_MSEC,
                2000,
            ]
            return cv2.VideoCapture(target, cv2.CAP_FFMPEG, params)
        return cv2.VideoCapture(target)

    def _run(self) -> None:
        try:
            self._read_loop()
        finally:
            # Released by the thread that reads: releasing under a blocked read() crashes FFmpeg.
            self._capture.release()

    def _read_loop(self) -> None:
        while not self._stopped.is_set():
            ok, image = self._capture.read()
            if not ok or image is None:
                with self._condition:
                    self._failure = "stream ended or stopped delivering frames"
                    self._condition.notify_all()
                time.sleep(0.05)
                if self._stopped.is_set():
                    break
                continue
            if image.ndim == 2:
                image = np.repeat(image[:, :, None], 3, axis=2)
            if (
                self._expected_size_px is not None
                and (image.shape[1], image.shape[0]) != self._expected_size_px
            ):
                with self._condition:
                    self._failure = (
                        f"frame size {image.shape[1]}x{image.shape[0]} differs from the expected "
                        f"{self._expected_size_px[0]}x{self._expected_size_px[1]}"
                    )
                    self._condition.notify_all()
                continue
            frame = CameraFrame(self._clock(), np.ascontiguousarray(image, dtype=np.uint8), self._sequence)
            with self._condition:
                self._sequence += 1
                self._latest = frame
                self._failure = None
                self.frames_received += 1
                self._condition.notify_all()

    @property
    def last_failure(self) -> str | None:
        """Why the last read attempt failed (None while frames flow)."""
        return self._failure

    def read(self, *, timeout_s: float = 1.0) -> CameraFrame | None:
        """The newest frame not yet returned, waiting up to ``timeout_s``; None if none came."""
        deadline = time.monotonic() + timeout_s
        with self._condition:
            while self._latest is None or self._latest.sequence <= self._delivered_sequence:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or self._stopped.is_set():
                    return None
                self._condition.wait(remaining)
            self._delivered_sequence = self._latest.sequence
            return self._latest

    def close(self) -> None:
        self._stopped.set()
        self._thread.join(timeout=4.0)
        if self._thread.is_alive():
            _log.warning(
                "camera reader for %s did not stop within 4 s; it ends after its read timeout", self.url
            )

    def __enter__(self) -> VideoCaptureSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class CallableFrameSource:
    """In-process frames: each read calls ``render() -> (timestamp_s, image_bgr)``.

    ``render`` may return None (no frame, e.g. a camera fault injected by a test); the source
    then returns None as a capture source does on timeout.
    """

    def __init__(self, render: Callable[[], tuple[float, ImageBGR] | None]) -> None:
        self._render = render
        self._sequence = 0
        self.frames_received = 0

    def read(self, *, timeout_s: float = 1.0) -> CameraFrame | None:
        del timeout_s  # rendering in-process is synchronous
        result = self._render()
        if result is None:
            return None
        timestamp_s, image_bgr = result
        image = np.asarray(image_bgr)
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            raise ConfigError(
                f"in-process renderer returned {image.dtype} {image.shape}; expected uint8 [H, W, 3]"
            )
        frame = CameraFrame(float(timestamp_s), image, self._sequence)
        self._sequence += 1
        self.frames_received += 1
        return frame

    def close(self) -> None:
        return None


class MjpegStreamSource:
    """Newest-frame reader of an MJPEG-over-HTTP stream (``multipart/x-mixed-replace``).

    A reader thread parses the multipart stream as it arrives and keeps only the newest JPEG;
    :meth:`read` decodes that one. Unlike ``VideoCapture`` (whose demuxer decodes every frame,
    and falls behind on a busy CPU), a slow consumer here never sees a stale frame, and only the
    frames actually used are decoded. Part headers ``X-Frame-Seq`` are kept as the sequence.
    """

    def __init__(
        self,
        url: str,
        *,
        open_timeout_s: float = 10.0,
        read_timeout_s: float = 3.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        import http.client
        import urllib.parse

        parts = urllib.parse.urlsplit(url)
        if parts.scheme != "http" or not parts.hostname:
            raise ConfigError(f"MJPEG source needs an http:// URL, got {url!r}")
        self.url = url
        self._clock = clock
        self._condition = threading.Condition()
        self._latest: tuple[float, bytes, int, float | None] | None = None
        self._delivered = -1
        self._stopped = threading.Event()
        self.frames_received = 0
        deadline = time.monotonic() + open_timeout_s
        path = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
        while True:
            connection = http.client.HTTPConnection(parts.hostname, parts.port or 80, timeout=read_timeout_s)
            try:
                connection.request("GET", path)
                response = connection.getresponse()
                if response.status == 200:
                    break
                reason = f"HTTP {response.status}"
            except OSError as error:
                reason = str(error)
            connection.close()
            if time.monotonic() >= deadline:
                raise LinkError(f"could not open camera {url!r} within {open_timeout_s:.1f} s ({reason})")
            time.sleep(0.2)
        content_type = response.getheader("Content-Type", "")
        if "boundary=" not in content_type:
            connection.close()
            raise LinkError(f"camera {url!r} is not an MJPEG stream (Content-Type {content_type!r})")
        self._boundary = b"--" + content_type.split("boundary=", 1)[1].strip().strip('"').encode()
        self._connection = connection
        self._response = response
        self._thread = threading.Thread(target=self._run, name=f"mjpeg:{url}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        stream = self._response
        try:
            while not self._stopped.is_set():
                line = stream.readline(_MAX_HEADER_LINE_BYTES)
                if not line:
                    break  # the server closed the stream
                if not line.strip().startswith(self._boundary):
                    continue
                headers: dict[str, str] = {}
                while True:
                    header = stream.readline(_MAX_HEADER_LINE_BYTES)
                    if not header or not header.strip():
                        break
                    name, _, value = header.decode("latin-1").partition(":")
                    headers[name.strip().lower()] = value.strip()
                length = int(headers.get("content-length", "0"))
                if length <= 0:
                    continue
                if length > MAX_FRAME_BYTES:  # never buffered: the stream is not a camera's
                    raise ValueError(f"a frame of {length} bytes, over {MAX_FRAME_BYTES}")
                data = stream.read(length)
                if len(data) < length:
                    break
                sequence = int(headers.get("x-frame-seq", self.frames_received))
                stamp = headers.get("x-sim-timestamp", headers.get("x-timestamp"))
                vehicle_time_s = float(stamp) if stamp else None
                with self._condition:
                    self._latest = (self._clock(), data, sequence, vehicle_time_s)
                    self.frames_received += 1
                    self._condition.notify_all()
        except (OSError, ValueError) as error:
            _log.debug("MJPEG stream %s ended: %s", self.url, error)
        finally:
            with self._condition:
                self._stopped.set()
                self._condition.notify_all()

    def read(self, *, timeout_s: float = 1.0) -> CameraFrame | None:
        import cv2

        deadline = time.monotonic() + timeout_s
        with self._condition:
            while self._latest is None or self._latest[2] <= self._delivered:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or self._stopped.is_set():
                    return None
                self._condition.wait(remaining)
            arrived_s, data, sequence, vehicle_time_s = self._latest
            self._delivered = sequence
        try:
            image = decode_image(data, cv2.IMREAD_COLOR, what=f"a frame of {self.url}")
        except ConfigError as error:  # not a JPEG, or over the decode cap: not a frame
            _log.warning("%s", error)
            return None
        if image is None:
            return None
        return CameraFrame(arrived_s, np.asarray(image, dtype=np.uint8), sequence, vehicle_time_s)

    def close(self) -> None:
        self._stopped.set()
        with contextlib.suppress(OSError):
            if self._connection.sock is not None:
                self._connection.sock.shutdown(2)  # unblocks the reader
        self._connection.close()
        self._thread.join(timeout=3.0)

    def __enter__(self) -> MjpegStreamSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_frame_source(url: str, **kwargs: Any) -> FrameSource:
    """The best source for a camera URL: MJPEG over HTTP parsed directly, anything else by OpenCV."""
    if url.startswith("http://") and url.split("?", 1)[0].endswith((".mjpg", ".mjpeg")):
        return MjpegStreamSource(url, **kwargs)
    return VideoCaptureSource(url, **kwargs)


__all__ = [
    "CallableFrameSource",
    "CameraFrame",
    "FrameSource",
    "ImageBGR",
    "MjpegStreamSource",
    "VideoCaptureSource",
    "iterate_frames",
    "open_frame_source",
]
