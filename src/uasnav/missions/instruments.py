"""What a mission wraps around the agent's camera: fault injection, the overlay video, the
estimated track for the trajectory plot, and the progress display.

:class:`MissionFrames` is a :class:`~uasnav.link.frame_source.FrameSource` in front of the
backend's: every frame the navigator reads passes through it, so the blank-camera fault, the
link-loss fault (at a mission time), the video and the progress bar all see exactly what the
agent saw, in every backend.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from uasnav.agent.navigator import Navigator
from uasnav.link.frame_source import CameraFrame, FrameSource
from uasnav.missions.results import VideoRecorder


@dataclass(frozen=True)
class TrackSample:
    """Where the navigator believed the vehicle was, when a frame arrived (ENU metres)."""

    time_s: float
    east_m: float
    north_m: float


class MissionFrames:
    """The backend's frames, with the mission's faults, recording and progress (module docstring)."""

    def __init__(
        self,
        source: FrameSource,
        *,
        clock: Callable[[], float],
        blank_at_s: float | None,
        link_loss_at_s: float | None,
        cut_link: Callable[[], None],
        video: VideoRecorder | None,
        progress: Progress | None = None,
    ) -> None:
        self.source = source
        self._clock = clock
        self._blank_at_s = blank_at_s
        self._link_loss_at_s = link_loss_at_s
        self._cut_link = cut_link
        self._video = video
        self._progress = progress
        self.mission_start_s: float | None = None
        self.navigator: Navigator | None = None
        self.link_cut = False
        self.track: list[TrackSample] = []

    def start(self, navigator: Navigator) -> None:
        """Mission time counts from now (take-off is about to begin); the overlay shows ``navigator``."""
        self.navigator = navigator
        self.mission_start_s = self._clock()

    def mission_time_s(self) -> float:
        return 0.0 if self.mission_start_s is None else self._clock() - self.mission_start_s

    def read(self, *, timeout_s: float = 1.0) -> CameraFrame | None:
        frame = self.source.read(timeout_s=timeout_s)
        if frame is None:
            return None
        if self._blank_at_s is not None and self.mission_time_s() >= self._blank_at_s:
            frame = CameraFrame(frame.timestamp_s, np.zeros_like(frame.image_bgr), frame.sequence)
        if self._link_loss_at_s is not None and self.mission_time_s() >= self._link_loss_at_s:
            self.cut_link()
        if self._progress is not None:
            self._progress.update(self.navigator)
        estimate = None if self.navigator is None else self.navigator.estimate
        if estimate is not None and math.isfinite(estimate.east_m):
            self.track.append(TrackSample(frame.timestamp_s, estimate.east_m, estimate.north_m))
        if self._video is not None:
            self._video.add(frame.image_bgr, self._overlay())
        return frame

    def cut_link(self) -> None:
        """The link-loss fault, once."""
        if not self.link_cut:
            self.link_cut = True
            self._cut_link()

    def _overlay(self) -> list[str]:
        nav = self.navigator
        if nav is None:
            return []
        lines = [
            f"t={self.mission_time_s():6.1f} s  {nav.state.value}",
            f"at {nav.current.id} -> {nav.target.id}",
        ]
        if nav.log.recognitions:
            last = nav.log.recognitions[-1]
            if last.landmark_id is None:
                lines.append("no match")
            else:
                lines.append(
                    f"match {last.landmark_id} ({last.offset_east_m:+.1f}, {last.offset_north_m:+.1f}) m"
                )
        return lines

    def close(self) -> None:
        self.source.close()


class Progress:
    """A tqdm bar over the optimal number of landmark visits, showing the navigator's state."""

    def __init__(self, enabled: bool, total: int | None, label: str) -> None:
        self._bar: Any = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit="landmark", file=sys.stderr, leave=True)
        self._shown = 0

    def update(self, navigator: Navigator | None) -> None:
        if self._bar is None or navigator is None:
            return
        visited = len(navigator.log.visited)
        if visited > self._shown:
            self._bar.update(visited - self._shown)
            self._shown = visited
        self._bar.set_postfix_str(
            f"{navigator.state.value} {navigator.current.id}->{navigator.target.id}", refresh=False
        )

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


__all__ = ["MissionFrames", "Progress", "TrackSample"]
