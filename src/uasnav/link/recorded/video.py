"""A video file's frames in order, each with its time in the video (seconds from the first frame).

OpenCV decodes the file (FFmpeg underneath); a frame's time is its presentation time when the
container gives one, else its index over the frame rate. The frame size is checked on the first
frame and the number of frames is capped, so a hostile or huge file costs a bounded effort.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError

#: frames larger than this are refused (8K is 33 MP)
MAX_FRAME_PIXELS = 40_000_000
#: frames read at most (an hour at 60 fps)
MAX_FRAMES = 216_000
MAX_VIDEO_BYTES = 16 * 1024 * 1024 * 1024


@dataclass(frozen=True)
class VideoFrame:
    """One decoded frame: ``index`` from 0, ``time_s`` in the video, ``image_bgr`` uint8 ``[H, W, 3]``."""

    index: int
    time_s: float
    image_bgr: NDArray[np.uint8]


class VideoFrames:
    """Iterate over a video file's frames (every ``every``-th one), at most ``max_frames`` read."""

    def __init__(
        self,
        path: str | Path,
        *,
        every: int = 1,
        max_frames: int = MAX_FRAMES,
        max_pixels: int = MAX_FRAME_PIXELS,
    ) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise ConfigError(f"--video {str(path)!r} does not exist or is not a file")
        if self.path.stat().st_size > MAX_VIDEO_BYTES:
            raise ConfigError(f"--video {str(path)!r} is over {MAX_VIDEO_BYTES // 1024**3} GB")
        if every < 1:
            raise ConfigError(f"frame step must be at least 1, got {every}")
        self.every = every
        self.max_frames = max_frames
        self.max_pixels = max_pixels
        capture = cv2.VideoCapture(str(self.path))
        try:
            if not capture.isOpened():
                raise ConfigError(
                    f"--video {str(path)!r} cannot be opened as a video (a damaged or unsupported file)"
                )
            self.fps = float(capture.get(cv2.CAP_PROP_FPS)) or math.nan
            self.frame_count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
            self.size_px = (
                int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)),
                int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)),
            )
        finally:
            capture.release()
        width, height = self.size_px
        if width * height > max_pixels:
            raise ConfigError(
                f"--video {str(path)!r} frames are {width}x{height} px, over {max_pixels / 1e6:.0f} MP"
            )

    def __iter__(self) -> Iterator[VideoFrame]:
        capture = cv2.VideoCapture(str(self.path))
        try:
            index = 0
            while index < self.max_frames:
                ok = capture.grab()
                if not ok:
                    break
                if index % self.every == 0:
                    ok, image = capture.retrieve()
                    if not ok or image is None:
                        break
                    if image.shape[0] * image.shape[1] > self.max_pixels:
                        raise ConfigError(
                            f"--video {str(self.path)!r}: a frame is {image.shape[1]}x{image.shape[0]} px"
                        )
                    position_ms = float(capture.get(cv2.CAP_PROP_POS_MSEC))
                    by_index = index / self.fps if math.isfinite(self.fps) and self.fps > 0 else math.nan
                    # POS_MSEC is the *next* frame's time on some backends; the index is exact
                    # for constant-rate video, which is what drones and the simulator write.
                    time_s = by_index if math.isfinite(by_index) else position_ms / 1000.0
                    yield VideoFrame(index, time_s, np.ascontiguousarray(image, dtype=np.uint8))
                index += 1
        finally:
            capture.release()


__all__ = ["MAX_FRAMES", "MAX_FRAME_PIXELS", "VideoFrame", "VideoFrames"]
