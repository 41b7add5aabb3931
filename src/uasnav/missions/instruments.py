"""What a mission puts around the agent: the camera and link faults in front of its frames, and a
recorder behind its decisions.

* :class:`MissionFrames` is a :class:`~uasnav.link.frame_source.FrameSource` in front of the
  backend's: from their mission times on, it blanks every frame (the blank-camera fault) and cuts
  the backend's link (the link-loss fault), in every backend alike.
* :class:`WrongRecognitions` is a :class:`~uasnav.agent.sighting.SightingRecognizer` in front
  of the mission's: it answers a seeded fraction of the recognised frames with a neighbouring
  landmark (the wrong-recognition fault), to measure mission success against per-frame accuracy.
* :class:`FlightRecorder` is the navigator's :class:`~uasnav.agent.navigator.NavigationObserver`:
  after each frame the navigator handled, it adds the frame to the video (its subtitles: the
  state and the match that frame gave, and the frame's time on the vehicle's clock), samples the navigator's estimated track for the
  trajectory plot, and moves the progress bar.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from uasnav.agent.navigator import Navigator
from uasnav.agent.sighting import RectifyingSightingRecognizer, Sighting, SightingRecognizer
from uasnav.link.frame_source import CameraFrame, FrameSource
from uasnav.link.vehicle import Telemetry
from uasnav.missions.results import VideoRecorder
from uasnav.world.grid import Landmark, LandmarkGrid


class MissionFrames:
    """The backend's frames with the mission's faults (see the module docstring).

    Mission time counts from ``start_s`` on ``clock`` (the vehicle's): take-off is about to begin.
    """

    def __init__(
        self,
        source: FrameSource,
        *,
        clock: Callable[[], float],
        start_s: float,
        blank_at_s: float | None,
        link_loss_at_s: float | None,
        cut_link: Callable[[], None],
    ) -> None:
        self.source = source
        self._clock = clock
        self.start_s = start_s
        self._blank_at_s = blank_at_s
        self._link_loss_at_s = link_loss_at_s
        self._cut_link = cut_link
        self.link_cut = False

    def mission_time_s(self) -> float:
        return self._clock() - self.start_s

    def read(self, *, timeout_s: float = 1.0) -> CameraFrame | None:
        frame = self.source.read(timeout_s=timeout_s)
        if frame is None:
            return None
        if self._blank_at_s is not None and self.mission_time_s() >= self._blank_at_s:
            frame = CameraFrame(frame.timestamp_s, np.zeros_like(frame.image_bgr), frame.sequence)
        if self._link_loss_at_s is not None and self.mission_time_s() >= self._link_loss_at_s:
            self.cut_link()
        return frame

    def cut_link(self) -> None:
        """The link-loss fault, once."""
        if not self.link_cut:
            self.link_cut = True
            self._cut_link()

    def close(self) -> None:
        self.source.close()


@dataclass(frozen=True)
class InjectedMatch:
    """A wrong candidate match: the true match's offsets, attributed to another landmark."""

    landmark_id: str
    offset_east_m: float
    offset_north_m: float
    confidence: float


@dataclass(frozen=True)
class InjectedSighting:
    """A confident wrong answer (a :class:`~uasnav.agent.sighting.Sighting`)."""

    best: InjectedMatch
    confidence: float

    @property
    def landmark_id(self) -> str:
        return self.best.landmark_id

    @property
    def results(self) -> tuple[InjectedMatch, ...]:
        return (self.best,)


class WrongRecognitions:
    """The wrong-recognition fault (see the module docstring); ``injected`` counts the wrong answers.

    A wrong answer keeps the frame's offsets and names a random 4-neighbour of the recognised
    landmark: the vehicle's implied position jumps by one grid spacing, the error an aliased
    tile (repeated houses, fields) makes. Deterministic for a seed.
    """

    def __init__(self, recognizer: SightingRecognizer, grid: LandmarkGrid, *, rate: float, seed: int) -> None:
        self.recognizer = recognizer
        self.grid = grid
        self.rate = rate
        self._rng = np.random.default_rng(np.random.SeedSequence([seed, 0x57524F4E47]))
        self.injected = 0

    def recognise(self, image_bgr: np.ndarray, candidates: Sequence[Landmark]) -> Sighting | None:
        return self._maybe_wrong(self.recognizer.recognise(image_bgr, candidates))

    def relocalise(self, image_bgr: np.ndarray) -> Sighting | None:
        return self._maybe_wrong(self.recognizer.relocalise(image_bgr))

    @property
    def rectifies(self) -> bool:
        """As the recognizer behind it (the navigator then passes each frame's attitude)."""
        inner = self.recognizer
        return isinstance(inner, RectifyingSightingRecognizer) and bool(inner.rectifies)

    def recognise_at(
        self, image_bgr: np.ndarray, candidates: Sequence[Landmark], attitude: Telemetry
    ) -> Sighting | None:
        inner = self.recognizer
        if isinstance(inner, RectifyingSightingRecognizer):
            return self._maybe_wrong(inner.recognise_at(image_bgr, candidates, attitude))
        return self.recognise(image_bgr, candidates)

    def relocalise_at(self, image_bgr: np.ndarray, attitude: Telemetry) -> Sighting | None:
        inner = self.recognizer
        if isinstance(inner, RectifyingSightingRecognizer):
            return self._maybe_wrong(inner.relocalise_at(image_bgr, attitude))
        return self.relocalise(image_bgr)

    def _maybe_wrong(self, sighting: Sighting | None) -> Sighting | None:
        if sighting is None or self._rng.uniform() >= self.rate:
            return sighting
        neighbours = list(self.grid.neighbours(self.grid.landmark(sighting.best.landmark_id)).values())
        wrong = neighbours[int(self._rng.integers(len(neighbours)))]
        self.injected += 1
        best = sighting.best
        match = InjectedMatch(
            wrong.id, float(best.offset_east_m), float(best.offset_north_m), best.confidence
        )
        return InjectedSighting(match, sighting.confidence)


@dataclass(frozen=True)
class TrackSample:
    """Where the navigator believed the vehicle was after a frame (ENU metres)."""

    time_s: float
    east_m: float
    north_m: float


class FlightRecorder:
    """The navigator's observer: overlay video, estimated track, progress (module docstring)."""

    def __init__(
        self, *, mission_time_s: Callable[[], float], video: VideoRecorder | None, progress: Progress | None
    ) -> None:
        self._mission_time_s = mission_time_s
        self._video = video
        self._progress = progress
        self.track: list[TrackSample] = []

    def frame_handled(self, navigator: Navigator, frame: CameraFrame) -> None:
        estimate = navigator.estimate
        if estimate is not None and math.isfinite(estimate.east_m):
            self.track.append(TrackSample(frame.timestamp_s, estimate.east_m, estimate.north_m))
        if self._progress is not None:
            self._progress.update(navigator)
        if self._video is not None:
            time_s = frame.vehicle_time_s if frame.vehicle_time_s is not None else frame.timestamp_s
            self._video.add(frame.image_bgr, self._overlay(navigator, frame), time_s=time_s)

    def _overlay(self, nav: Navigator, frame: CameraFrame) -> list[str]:
        lines = [
            f"t={self._mission_time_s():6.1f} s  {nav.state.value}",
            f"at {nav.current.id} -> {nav.target.id}",
        ]
        recognitions = nav.log.recognitions
        if recognitions and recognitions[-1].frame_sequence == frame.sequence:
            last = recognitions[-1]
            if last.landmark_id is None:
                lines.append("no match")
            else:
                lines.append(
                    f"match {last.landmark_id} ({last.offset_east_m:+.1f}, {last.offset_north_m:+.1f}) m"
                )
        return lines


class Progress:
    """A tqdm bar over the optimal number of landmark visits, showing the navigator's state."""

    def __init__(self, enabled: bool, total: int | None, label: str) -> None:
        self._bar: Any = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit="landmark", file=sys.stderr, leave=True)
        self._shown = 0

    def update(self, navigator: Navigator) -> None:
        if self._bar is None:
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


__all__ = ["FlightRecorder", "MissionFrames", "Progress", "TrackSample"]
