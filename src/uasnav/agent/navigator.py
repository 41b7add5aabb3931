"""The navigator: a state machine that flies from landmark to landmark by the camera alone.

States and transitions (every transition is logged and recorded)::

    IDLE -> TAKING_OFF -> CONFIRMING_START -> CENTERING(start) -> DECIDING
    DECIDING -> TRANSIT(neighbour chosen by the policy)  | LANDING (at the goal)
    TRANSIT -> CENTERING (target recognised close enough)  | LOST (nothing recognised for
               travel_factor x the expected travel distance)
    CENTERING -> DECIDING (arrived: centre offset under arrival_radius_m on consecutive frames)
    LOST -> RELOCALISING (stopped and holding; from the second try climbing for a wider view)
            -> CENTERING(relocalised landmark) | FAILSAFE
    any flying state -> HOLDING_BLIND (camera blank or missing) -> RELOCALISING | FAILSAFE
    LANDING -> DONE;  FAILSAFE -> DONE (failed);  link lost / pilot override -> ABORTED

Rules the implementation keeps:

* **No motion from an unrecognised frame.** Every non-zero velocity command is computed from
  a frame the recogniser matched; each :class:`CommandRecord` names that frame. An unrecognised
  frame may only keep the current transit command (decided at a recognised frame) until the
  lost budget runs out, or stop the vehicle.
* **No horizontal position telemetry.** The position estimate
  (:class:`~uasnav.agent.estimator.PositionEstimator`) is a recognised landmark plus the match's
  centre offset, dead-reckoned with the commanded velocity between fixes; it feeds the geofence,
  the lost test and the arrival rule (:class:`~uasnav.agent.arrival.ArrivalRule`).
* **Decisions rest on the evidence of several frames** when the navigator has an evidence
  fusion (:class:`~uasnav.agent.sighting.EvidenceFusion`, a Bayes filter over the grid stepped
  with every frame and the commanded velocity between frames): a frame's sighting gives a fix
  only when it agrees with the fused belief, so a wrong recognition (an outlier against the
  frames before it) neither moves the estimate nor decides an arrival, a capture or a
  relocalisation. Agreement costs no frame when the belief is right (the fix is the frame's own),
  and two or three consistent frames overturn a belief that is wrong. Without a fusion every
  recognised frame is a fix (per-frame decisions).
* **Frames are rectified by attitude** when the recognizer can
  (:class:`~uasnav.agent.sighting.RectifyingSightingRecognizer`): it gets the telemetry of each
  frame's moment, takes the camera's tilt out, and its sightings place the camera, so no tilt
  correction applies; otherwise the match's image-centre offset is tilt-corrected.
* **Relocalising from higher up.** From the ``relocalise_climb_from_try``-th try on, the vehicle
  climbs (vertical motion only) to ``relocalise_climb_factor`` x the mission altitude and asks the
  landmarks around its estimate from there: ground the map no longer shows can fill a frame at
  the mission altitude (snow over lawns under bare crowns that were leafy in the map), and a
  frame from higher up sees the ground around it. The mission altitude is taken up again at the
  next arrival.
* North heading (``yaw_ned_rad = 0``) is held throughout, and the mission altitude but while
  relocalising from higher up.
* Time comes from the vehicle (:meth:`Vehicle.now_s`/:meth:`Vehicle.wait`), so a lockstep run is
  deterministic and a real run is paced by the wall clock.

What it needs from recognition and the policy is declared in :mod:`uasnav.agent.sighting`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from uasnav.agent.arrival import ArrivalRule
from uasnav.agent.estimator import PositionEstimate, PositionEstimator
from uasnav.agent.navigation_log import (
    TERMINAL_STATES,
    AgentFailsafe,
    CommandRecord,
    NavigationLog,
    NavigationOutcome,
    NavState,
    RecognitionRecord,
    TransitionRecord,
)
from uasnav.agent.safety import SafetyLimits, limit_command
from uasnav.agent.sighting import (
    DirectionPolicy,
    EvidenceFusion,
    EvidenceRecognizer,
    EvidenceSighting,
    FusedPosition,
    RectifyingSightingRecognizer,
    Sighting,
    SightingRecognizer,
)
from uasnav.errors import LinkError
from uasnav.link.frame_source import CameraFrame, FrameSource
from uasnav.link.vehicle import FlightMode, Telemetry, Vehicle, VelocityCommand
from uasnav.world.grid import ALL_DIRECTIONS, CARDINAL_DIRECTIONS, Direction, Landmark, LandmarkGrid

_log = logging.getLogger(__name__)


#: the landmarks each frame is matched against (see :meth:`Navigator._candidates`)
CandidateSet = Literal["neighbours", "path"]


class StopRequest(Protocol):
    """An operator's stop (``threading.Event`` fits: Ctrl-C in ``uasnav fly`` sets one)."""

    def is_set(self) -> bool: ...


class NavigationObserver(Protocol):
    """Told after every frame the navigator has handled (a recorder: video overlay, progress)."""

    def frame_handled(self, navigator: Navigator, frame: CameraFrame) -> None: ...


@dataclass(frozen=True)
class NavigatorConfig:
    start_id: str
    goal_id: str
    altitude_m: float = 60.0
    cruise_speed_m_s: float = 5.0
    centering_gain_per_s: float = 0.5
    altitude_gain_per_s: float = 0.8
    #: slew limit on commanded horizontal velocity: gentle tilts keep the nadir view usable
    max_accel_m_s2: float = 1.5
    #: while centring, an unrecognised frame keeps the last command this long, then stops
    centring_grace_s: float = 0.6
    max_vertical_speed_m_s: float = 1.5
    arrival_radius_m: float = 2.0
    arrival_frames: int = 2
    #: arrival is judged on the mean of this many latest fixes: weak matches (snow, haze) place
    #: the vehicle with metres of scatter, and one noisy fix must neither fake nor deny arrival
    arrival_window: int = 4
    #: arrival also needs the latest fix within 1.5 x the radius and the last command no faster
    #: than this: the mean of fixes lags a vehicle that is still closing in (measured overshoot of
    #: 5 m at 3 m/s in SITL at 2x real time without it)
    arrival_max_speed_m_s: float = 1.5
    #: centring: lost after this long without a fix (not a count of frames in the state)
    centring_lost_s: float = 6.0
    #: centring that has not converged after this long accepts a mean offset within twice the
    #: arrival radius, otherwise the vehicle counts as lost
    centring_timeout_s: float = 30.0
    #: switch from transit to centring once the target is this close (fraction of the step)
    capture_fraction: float = 0.6
    frame_rate_hz: float = 5.0
    #: "neighbours" (the paper: the current landmark's 4 neighbours) or "path" (current + target)
    candidates: CandidateSet = "neighbours"
    travel_factor: float = 1.5
    max_relocalisations: int = 3
    relocalise_frames: int = 8
    #: with a fusion, while the local candidates' refused frames keep placing the vehicle (a ratio of
    #: at least ``min_weak_likelihood_ratio`` in the last ``relocalise_gather_gap_frames`` frames),
    #: every relocalisation frame is matched locally (global retrieval carries no weak evidence) and
    #: the try lasts up to this many frames: over changed ground the fused belief needs more refused
    #: frames to add up than 8 frames alternating with retrieval give (0: always alternate)
    relocalise_gather_frames: int = 40
    relocalise_gather_gap_frames: int = 3
    #: from this relocalisation try on, the vehicle climbs to ``relocalise_climb_factor`` x the
    #: mission altitude (under the safety ceiling) and relocalises from there: ground the map no
    #: longer shows (snow over lawns, bare crowns where the map had leaves) can fill a frame at the
    #: mission altitude, and a frame from higher up sees the ground around it. Vertical motion only
    #: (still no horizontal motion from an unrecognised frame); the try's frames count from the new
    #: altitude on; back to the mission altitude at the next arrival. A factor of 1: never climb
    relocalise_climb_factor: float = 1.6
    relocalise_climb_from_try: int = 2
    blank_frames_before_hold: int = 10
    blind_hold_s: float = 5.0
    confirm_start_frames: int = 15
    time_limit_s: float = 900.0
    failsafe: AgentFailsafe = "return"
    #: what an operator's stop does: "failsafe" (hold, then the failsafe: a real vehicle must come
    #: down) or "abort" (stop at once: a simulated vehicle is discarded with its simulator)
    on_stop: Literal["failsafe", "abort"] = "failsafe"
    max_steps: int = 200
    min_confidence: float = 0.0
    #: frames whose pixel standard deviation is below this are blank (lens cap, dead sensor)
    blank_std_threshold: float = 3.0
    takeoff_timeout_s: float = 90.0
    #: heartbeats may pause on a loaded machine; the link counts as lost after this long
    link_loss_grace_s: float = 3.0
    landing_timeout_s: float = 180.0
    #: the evidence filter starts afresh after a longer gap between processed frames (a stalled
    #: stream, a blind hold): its motion noise is per frame, not per second
    fusion_max_gap_s: float = 2.0
    #: a frame refused alone still weighs into the fused belief by its likelihood ratio; it gives a
    #: fix (where the accepted belief agrees with it) only from this ratio on: a placement barely
    #: above chance may agree with the belief by luck, and its offset is no better than the belief
    min_weak_likelihood_ratio: float = 3.0
    #: ... or at any ratio above 1 where the belief it agrees with is at least this sure: the frames
    #: fused so far carry the confidence, and agreement bounds the frame's offset to the belief's
    #: window. Over snow at noon a vehicle near its target's centre, with a belief of 0.985-0.998
    #: there, got frames at ratios 1-2 only and counted itself lost; fixes by this rule were 0.95 m
    #: off the truth at the median, 2.4 m at the p95 (docs/vision-benchmark.md). Above 1 (a belief
    #: reads 1.0 when it is sure to the float's precision): the ratio rule alone
    weak_fix_sure_probability: float = 0.98


class _AbortError(Exception):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def centring_velocity(
    offset_east_m: float, offset_north_m: float, *, gain_per_s: float, max_speed_m_s: float
) -> tuple[float, float]:
    """(east, north) velocity that removes the vehicle's offset from a landmark (P law, capped)."""
    north = -gain_per_s * offset_north_m
    east = -gain_per_s * offset_east_m
    speed = math.hypot(north, east)
    if speed > max_speed_m_s > 0.0:
        north, east = north * max_speed_m_s / speed, east * max_speed_m_s / speed
    return east, north


def is_blank(image_bgr: np.ndarray, std_threshold: float) -> bool:
    """A frame with (almost) no contrast carries nothing to match: lens cap, dead sensor, fog."""
    # Subsampled for speed: the standard deviation of a 1/64 sample is plenty to tell.
    return float(np.asarray(image_bgr)[::8, ::8].std()) < std_threshold


class Navigator:
    """Flies one mission. ``run`` returns a :class:`NavigationOutcome` and never leaves motion on."""

    def __init__(
        self,
        config: NavigatorConfig,
        *,
        vehicle: Vehicle,
        frames: FrameSource,
        recognizer: SightingRecognizer,
        policy: DirectionPolicy,
        grid: LandmarkGrid,
        safety: SafetyLimits,
        directions: tuple[Direction, ...] = CARDINAL_DIRECTIONS,
        stop_requested: StopRequest | None = None,
        observer: NavigationObserver | None = None,
        fusion: EvidenceFusion | None = None,
    ) -> None:
        self.config = config
        self.vehicle = vehicle
        self.frames = frames
        self.recognizer = recognizer
        #: frames are rectified by attitude and sightings place the camera (no tilt correction)
        self._rectifying = isinstance(recognizer, RectifyingSightingRecognizer) and bool(recognizer.rectifies)
        self.policy = policy
        self.grid = grid
        self.safety = safety
        self.directions = directions
        self._stop_requested = stop_requested
        self._observer = observer
        self.fusion = fusion
        #: the frame the filter last stepped with: (sequence, timestamp, odometry at its moment)
        self._fused_frame: tuple[int, float, tuple[float, float]] | None = None
        self._last_fused: FusedPosition | None = None
        self.state = NavState.IDLE
        self.log = NavigationLog()
        self.start = grid.landmark(config.start_id)
        self.goal = grid.landmark(config.goal_id)
        self.current: Landmark = self.start
        self.target: Landmark = self.start
        self.estimator = PositionEstimator()
        self.arrival = ArrivalRule(
            radius_m=config.arrival_radius_m,
            frames=config.arrival_frames,
            window=config.arrival_window,
            max_speed_m_s=config.arrival_max_speed_m_s,
        )
        self._last_send_s = 0.0
        self._disconnected_since_s: float | None = None
        self._state_entered_s = 0.0
        self._blank_count = 0
        self._failures = 0
        self._frames_in_state = 0
        #: the frame (count in the state) of the latest refused frame whose placement could give a fix
        self._weak_frame_in_state: int | None = None
        self._failsafe_engaged: AgentFailsafe | None = None
        self._reached_goal = False
        self._reason = ""
        self._period_s = 1.0 / config.frame_rate_hz
        #: the altitude the vertical command holds: the mission's, or higher while relocalising
        self._altitude_target_m = config.altitude_m
        #: frames of the state spent climbing to it (a relocalisation try counts from there)
        self._frames_before_altitude = 0

    @property
    def estimate(self) -> PositionEstimate | None:
        """Where the navigator believes the vehicle is (None before the first fix)."""
        return self.estimator.estimate

    # --- bookkeeping ---------------------------------------------------------------------------

    def _transition(self, new_state: NavState, reason: str) -> None:
        now = self.vehicle.now_s()
        record = TransitionRecord(now, self.state.value, new_state.value, reason)
        self.log.transitions.append(record)
        _log.info("t=%.2f s  %s -> %s: %s", now, self.state.value, new_state.value, reason)
        self.state = new_state
        self._state_entered_s = now
        self._frames_in_state = 0
        self._weak_frame_in_state = None
        self._frames_before_altitude = 0

    def _send(self, east: float, north: float, frame: CameraFrame | None, recognised: bool) -> None:
        """Send a velocity command (altitude and north heading held), through the safety caps."""
        if (north != 0.0 or east != 0.0) and not recognised:
            # The invariant of this class; reaching here is a bug, so fail loudly and stop.
            self._stop(frame)
            raise RuntimeError("navigator tried to command motion from an unrecognised frame")
        telemetry = self.vehicle.telemetry()
        down = 0.0
        if math.isfinite(telemetry.altitude_m):
            down = self.config.altitude_gain_per_s * (telemetry.altitude_m - self._altitude_target_m)
            down = max(-self.config.max_vertical_speed_m_s, min(self.config.max_vertical_speed_m_s, down))
        now = self.vehicle.now_s()
        if recognised and self.config.max_accel_m_s2 > 0.0:
            east, north = self._slewed(east, north, now)
        self._last_send_s = now
        limited = limit_command(
            VelocityCommand(north_m_s=north, east_m_s=east, down_m_s=down, yaw_ned_rad=0.0),
            self.safety,
            altitude_m=telemetry.altitude_m,
            estimate=self.estimate,
        )
        self.estimator.advance(self.vehicle.now_s())
        sent_s = self.vehicle.now_s()
        self.estimator.command_sent(limited.command, sent_s)
        self.vehicle.set_velocity_ned(limited.command)
        self.log.commands.append(
            CommandRecord(
                time_s=sent_s,
                north_m_s=limited.command.north_m_s,
                east_m_s=limited.command.east_m_s,
                down_m_s=limited.command.down_m_s,
                yaw_ned_rad=limited.command.yaw_ned_rad,
                state=self.state.value,
                frame_sequence=None if frame is None else frame.sequence,
                frame_recognised=recognised,
                limited_by=limited.reasons,
            )
        )
        if limited.was_limited:
            _log.info("safety: %s", "; ".join(limited.reasons))

    def _slewed(self, east: float, north: float, now: float) -> tuple[float, float]:
        """Limit the change from the last command to ``max_accel_m_s2`` x the time since it."""
        dt = max(now - self._last_send_s, 1e-3)
        last = self.estimator.command
        d_north, d_east = north - last.north_m_s, east - last.east_m_s
        change = math.hypot(d_north, d_east)
        allowed = self.config.max_accel_m_s2 * dt
        if change <= allowed:
            return east, north
        scale = allowed / change
        return last.east_m_s + d_east * scale, last.north_m_s + d_north * scale

    def _stop(self, frame: CameraFrame | None) -> None:
        self._send(0.0, 0.0, frame, recognised=False)

    def _advance_estimate(self) -> None:
        self.estimator.advance(self.vehicle.now_s())

    def _telemetry_of(self, frame: CameraFrame | None) -> Telemetry:
        """The vehicle's attitude and altitude when ``frame`` was taken (as well as known)."""
        if frame is None:
            return self.vehicle.telemetry()
        if frame.vehicle_time_s is not None:
            return self.vehicle.telemetry_at(frame.vehicle_time_s, on_vehicle_clock=True)
        return self.vehicle.telemetry_at(frame.timestamp_s)

    def _frame_position(self, sighting: Sighting, frame: CameraFrame) -> tuple[float, float] | None:
        """Where ``sighting`` places the vehicle at the frame's moment (ENU m, tilt-corrected), or None."""
        offset_east = float(sighting.best.offset_east_m)
        offset_north = float(sighting.best.offset_north_m)
        if not (math.isfinite(offset_east) and math.isfinite(offset_north)):
            return None
        landmark = self.grid.landmark(sighting.best.landmark_id)
        if not self._rectifying:  # a rectified frame's sighting already places the camera
            offset_east, offset_north = self.estimator.tilt_corrected(
                offset_east, offset_north, self._telemetry_of(frame)
            )
        return landmark.center_east_m + offset_east, landmark.center_north_m + offset_north

    def _fix(self, sighting: Sighting, frame: CameraFrame) -> None:
        """The position fix from a sighting the navigator acts on (aged to now by the frame's age)."""
        now = self.vehicle.now_s()
        self.estimator.fix(
            self.grid.landmark(sighting.best.landmark_id),
            float(sighting.best.offset_east_m),
            float(sighting.best.offset_north_m),
            self._telemetry_of(frame),
            frame_age_s=now - frame.timestamp_s,
            now_s=now,
            camera_placed=self._rectifying,
        )

    def _fuse(
        self,
        frame: CameraFrame,
        position_en_m: tuple[float, float] | None,
        landmark_id: str,
        likelihood_ratio: float = math.inf,
    ) -> bool:
        """Step the evidence filter with this frame; whether a frame's position may give a fix.

        Without a fusion, any accepted position may. With one, the position must agree with the
        belief the frames so far built (and the belief be accepted); a position outside the
        filter's area (beyond the grid's outer cells) cannot be judged and is taken as it is when
        the frame was accepted alone. A refused frame's placement (finite ``likelihood_ratio``)
        weighs into the belief by its likelihood ratio, and gives a fix only where the belief agrees.
        """
        weak = math.isfinite(likelihood_ratio)
        fusion = self.fusion
        if fusion is None:
            return position_en_m is not None and not weak
        now = self.vehicle.now_s()
        odometry = self.estimator.odometry_at(now, now - frame.timestamp_s)
        previous = self._fused_frame
        if previous is not None and previous[0] == frame.sequence and self._last_fused is not None:
            fused = self._last_fused  # the same frame again: its evidence is in the belief already
        else:
            dt_s = 0.0 if previous is None else frame.timestamp_s - previous[1]
            if previous is None or not 0.0 <= dt_s <= self.config.fusion_max_gap_s:
                fusion.reset()
                dt_s = 0.0
            velocity = (0.0, 0.0)
            if previous is not None and dt_s > 0.0:
                velocity = ((odometry[0] - previous[2][0]) / dt_s, (odometry[1] - previous[2][1]) / dt_s)
            outside = position_en_m is not None and not fusion.covers(position_en_m)
            fused = fusion.step(
                dt_s,
                velocity,
                None if outside else position_en_m,
                landmark_id,
                likelihood_ratio=likelihood_ratio,
            )
            self._fused_frame = (frame.sequence, frame.timestamp_s, odometry)
            self._last_fused = fused
            if outside:
                return not weak
        if position_en_m is None:
            return False
        agrees = bool(fused.accepted and fused.evidence_agrees)
        if weak:
            sure = fused.probability >= self.config.weak_fix_sure_probability
            return agrees and (
                likelihood_ratio >= self.config.min_weak_likelihood_ratio or (sure and likelihood_ratio > 1.0)
            )
        if not agrees:
            self.log.fusion_rejections += 1
        return agrees

    # --- the loop ------------------------------------------------------------------------------

    def run(self) -> NavigationOutcome:
        start_s = self.vehicle.now_s()
        self._state_entered_s = start_s
        try:
            self._take_off()
            self._transition(
                NavState.CONFIRMING_START, f"at {self.config.altitude_m:.0f} m; confirm {self.start.id}"
            )
            next_tick_s = self.vehicle.now_s()
            while self.state not in TERMINAL_STATES and self.state not in (
                NavState.LANDING,
                NavState.FAILSAFE,
            ):
                try:
                    self._check_vehicle(start_s)
                    frame = self.frames.read(timeout_s=max(1.0, 3.0 * self._period_s))
                    try:
                        self._tick(frame)
                    finally:
                        if frame is not None and self._observer is not None:
                            self._observer.frame_handled(self, frame)
                except _FailsafeNowError:
                    break
                next_tick_s += self._period_s
                self.vehicle.wait(max(0.0, next_tick_s - self.vehicle.now_s()))
                # Never try to catch up a backlog of ticks after a slow frame.
                next_tick_s = max(next_tick_s, self.vehicle.now_s() - self._period_s)
            if self.state is NavState.LANDING:
                self._land()
            elif self.state is NavState.FAILSAFE:
                self._engage_failsafe()
        except _AbortError as abort:
            self._reason = abort.reason
            if self.state is not NavState.ABORTED:
                self._transition(NavState.ABORTED, abort.reason)
        except LinkError as error:
            self._reason = f"link error: {error}"
            self._transition(NavState.ABORTED, self._reason)
        return NavigationOutcome(
            reached_goal=self._reached_goal,
            final_state=self.state,
            reason=self._reason,
            failsafe_engaged=self._failsafe_engaged,
            start_time_s=start_s,
            end_time_s=self.vehicle.now_s(),
            log=self.log,
        )

    def _take_off(self) -> None:
        self._transition(NavState.TAKING_OFF, f"arm and climb to {self.config.altitude_m:.1f} m")
        self.vehicle.takeoff(self.config.altitude_m, timeout_s=self.config.takeoff_timeout_s)
        self.vehicle.start_velocity_control()
        self.estimator.start(self.vehicle.now_s())

    def _check_vehicle(self, start_s: float) -> None:
        telemetry = self.vehicle.telemetry()
        if not telemetry.connected:
            now = self.vehicle.now_s()
            if self._disconnected_since_s is None:
                self._disconnected_since_s = now
                _log.warning("t=%.2f s: no heartbeat from the vehicle", now)
            if now - self._disconnected_since_s >= self.config.link_loss_grace_s:
                raise _AbortError("link to the vehicle lost; the autopilot's own failsafe takes over")
        else:
            self._disconnected_since_s = None
        if (
            telemetry.connected
            and telemetry.flight_mode is not FlightMode.OFFBOARD
            and self.state is not NavState.IDLE
        ):
            raise _AbortError(
                f"autopilot left offboard (now {telemetry.flight_mode.value}); "
                "a failsafe or the pilot took over, the agent stops commanding"
            )
        if self.vehicle.now_s() - start_s > self.config.time_limit_s:
            self._fail(f"time limit {self.config.time_limit_s:.0f} s exceeded")
        if self._stop_requested is not None and self._stop_requested.is_set():
            if self.config.on_stop == "abort":
                raise _AbortError("stop requested by the operator")
            self._fail("stop requested by the operator")

    def _fail(self, reason: str) -> None:
        self._reason = reason
        self._transition(NavState.FAILSAFE, reason)
        raise _FailsafeNowError

    def _tick(self, frame: CameraFrame | None) -> None:
        self._frames_in_state += 1
        if frame is None or is_blank(frame.image_bgr, self.config.blank_std_threshold):
            self._on_blank(frame)
            return
        self._blank_count = 0
        self.log.frames_processed += 1
        handler = {
            NavState.CONFIRMING_START: self._on_confirming_start,
            NavState.DECIDING: self._on_deciding,
            NavState.TRANSIT: self._on_transit,
            NavState.CENTERING: self._on_centering,
            NavState.LOST: self._on_lost,
            NavState.HOLDING_BLIND: self._on_lost,
            NavState.RELOCALISING: self._on_relocalising,
        }[self.state]
        handler(frame)

    # --- per-state handlers ----------------------------------------------------------------------

    def _recognise(self, frame: CameraFrame, candidates: Sequence[Landmark] | None) -> Sighting | None:
        """Recognise ``frame`` against ``candidates`` (None: global relocalisation), fuse it, fix.

        Returns the sighting the navigator acts on, the estimate already fixed from it; None
        when the frame was not recognised, is below ``min_confidence``, gave no position, or was
        outvoted by the fused evidence of the frames before it.
        """
        started, started_cpu = time.perf_counter(), time.thread_time()
        recognizer = self.recognizer
        weak: EvidenceSighting | None = None
        sighting: Sighting | None
        # Rectified by the attitude of the frame's moment (the camera's tilt taken out).
        rectifying = self._rectifying and isinstance(recognizer, RectifyingSightingRecognizer)
        attitude = self._telemetry_of(frame) if rectifying else None
        if candidates is None:
            if rectifying:
                assert isinstance(recognizer, RectifyingSightingRecognizer) and attitude is not None
                sighting = recognizer.relocalise_at(frame.image_bgr, attitude)
            else:
                sighting = recognizer.relocalise(frame.image_bgr)
        elif self.fusion is not None and isinstance(recognizer, EvidenceRecognizer):
            # A frame refused alone still tells where it would place the vehicle, and how strongly.
            evidence = recognizer.recognise_evidence(frame.image_bgr, candidates, attitude)
            sighting = evidence
            if evidence is not None and not evidence.accepted:
                sighting, weak = None, evidence
        elif rectifying:
            assert isinstance(recognizer, RectifyingSightingRecognizer) and attitude is not None
            sighting = recognizer.recognise_at(frame.image_bgr, candidates, attitude)
        else:
            sighting = recognizer.recognise(frame.image_bgr, candidates)
        latency_s = time.perf_counter() - started
        cpu_s = time.thread_time() - started_cpu
        usable = (
            sighting if sighting is not None and sighting.confidence >= self.config.min_confidence else None
        )
        placed = usable if usable is not None else weak
        weight = math.inf if usable is not None or weak is None else float(weak.likelihood_ratio)
        position = None if placed is None else self._frame_position(placed, frame)
        acted = self._fuse(frame, position, "" if placed is None else placed.best.landmark_id, weight)
        fused = self._last_fused if self.fusion is not None else None
        estimate = None
        if acted and placed is not None:
            self._fix(placed, frame)
            estimate = self.estimator.estimate
        self.log.recognitions.append(
            RecognitionRecord(
                time_s=self.vehicle.now_s(),
                frame_sequence=frame.sequence,
                landmark_id=None if sighting is None else sighting.landmark_id,
                offset_east_m=math.nan if sighting is None else float(sighting.best.offset_east_m),
                offset_north_m=math.nan if sighting is None else float(sighting.best.offset_north_m),
                confidence=0.0 if sighting is None else float(sighting.confidence),
                latency_s=latency_s,
                state=self.state.value,
                kind="global" if candidates is None else "candidates",
                estimate_east_m=math.nan if estimate is None else estimate.east_m,
                estimate_north_m=math.nan if estimate is None else estimate.north_m,
                position_east_m=math.nan if position is None else position[0],
                position_north_m=math.nan if position is None else position[1],
                used=acted and placed is not None,
                fused_landmark_id=None if fused is None else fused.landmark_id,
                fused_probability=math.nan if fused is None else float(fused.probability),
                weak_landmark_id=None if weak is None else weak.landmark_id,
                weak_likelihood_ratio=math.nan if weak is None else weight,
                cpu_s=cpu_s,
            )
        )
        return placed if acted else None

    def _candidates(self) -> list[Landmark]:
        # The paper's candidates are the 4 neighbours; the current landmark is added so that a
        # frame still over it gives a fix instead of a miss. "path" keeps only the current
        # landmark and the target: the fix is as good, at 2/5 of the matching cost.
        if self.config.candidates == "path":
            return [self.current] if self.target.index == self.current.index else [self.current, self.target]
        result = [self.current]
        result.extend(self.grid.neighbours(self.current, self.directions).values())
        if self.target.index not in {lm.index for lm in result}:
            result.append(self.target)
        return result

    def _local_candidates(self) -> list[Landmark]:
        """The landmark nearest the dead-reckoned estimate and its 8 neighbours, plus the route's.

        Before the first fix the vehicle has never been moved (no motion without a recognised
        frame): it is where it took off, over the start landmark if the mission is right, so the
        start stands in for the estimate (a start that was wrong is left to global retrieval)."""
        if self.estimate is None:
            centre = self.start
        else:
            centre = self.grid.nearest(self.estimate.east_m, self.estimate.north_m)
        around = [centre, *self.grid.neighbours(centre, ALL_DIRECTIONS).values()]
        return list({lm.index: lm for lm in [*around, self.current, self.target]}.values())

    def _on_confirming_start(self, frame: CameraFrame) -> None:
        sighting = self._recognise(
            frame, [self.start, *self.grid.neighbours(self.start, self.directions).values()]
        )
        if sighting is not None:
            landmark = self.grid.landmark(sighting.landmark_id)
            self.current = self.start
            self.target = self.start
            self._transition(
                NavState.CENTERING, f"start area recognised ({landmark.id}); centre over {self.start.id}"
            )
            self._on_centering(frame, sighting)
            return
        self._stop(frame)
        if self._frames_in_state >= self.config.confirm_start_frames:
            self._go_lost(
                frame, f"start landmark {self.start.id} not recognised in {self._frames_in_state} frames"
            )

    def _on_deciding(self, frame: CameraFrame) -> None:
        if self.current.index == self.goal.index:
            self._reached_goal = True
            self._reason = f"goal {self.goal.id} reached"
            self._stop(frame)
            self._transition(NavState.LANDING, self._reason)
            return
        if len(self.log.actions) >= self.config.max_steps:
            self._fail(
                f"{len(self.log.actions)} steps without reaching the goal (max_steps {self.config.max_steps})"
            )
        direction = self.policy.act(self.current.index, self.goal.index)
        neighbour = self.grid.neighbour(self.current, direction)
        self.log.actions.append(direction.name)
        if neighbour is None:
            self._fail(f"policy chose {direction.name} at {self.current.id}, which leaves the grid")
            return
        self.target = neighbour
        self.estimator.reset_travel()
        self._transition(
            NavState.TRANSIT, f"policy: {direction.name} from {self.current.id} to {neighbour.id}"
        )
        self._on_transit(frame)

    def _expected_travel_m(self) -> float:
        return math.hypot(
            self.target.center_east_m - self.current.center_east_m,
            self.target.center_north_m - self.current.center_north_m,
        )

    def _on_transit(self, frame: CameraFrame) -> None:
        sighting = self._recognise(frame, self._candidates())
        if sighting is None:
            self._advance_estimate()
            expected_m = max(self._expected_travel_m(), 1.0)
            budget_m = self.config.travel_factor * expected_m
            # A time budget too: a vehicle that lost its fix while still accelerating creeps.
            budget_s = budget_m / self.config.cruise_speed_m_s + 2.0
            since_fix_s = self.vehicle.now_s() - max(self.estimator.last_fix_s, self._state_entered_s)
            travel_m = self.estimator.travel_since_fix_m
            if travel_m > budget_m or since_fix_s > budget_s:
                self._go_lost(
                    frame,
                    f"nothing recognised over {travel_m:.1f} m / {since_fix_s:.1f} s "
                    f"({self.config.travel_factor} x the expected {expected_m:.1f} m)",
                )
            # Otherwise keep the transit command decided at the last recognised frame.
            return
        landmark = self.grid.landmark(sighting.landmark_id)
        if self.estimate is None:
            return
        to_target_east = self.estimate.east_m - self.target.center_east_m
        to_target_north = self.estimate.north_m - self.target.center_north_m
        distance_m = math.hypot(to_target_east, to_target_north)
        if distance_m <= self.config.capture_fraction * self._expected_travel_m():
            self._transition(
                NavState.CENTERING, f"{self.target.id} {distance_m:.1f} m away (seen via {landmark.id})"
            )
            self._on_centering(frame, sighting)
            return
        # Cruise toward the target: direction from the fix, speed capped at cruise.
        east, north = centring_velocity(
            to_target_east, to_target_north, gain_per_s=1e6, max_speed_m_s=self.config.cruise_speed_m_s
        )
        self._send(east, north, frame, recognised=True)

    def _on_centering(self, frame: CameraFrame, sighting: Sighting | None = None) -> None:
        if self._frames_in_state == 0:
            self.arrival.start()  # a new centring: forget the last landmark's fixes
        if sighting is None:
            sighting = self._recognise(frame, self._candidates())
        now = self.vehicle.now_s()
        if sighting is None:
            self.arrival.missed()
            if now - self.estimator.last_fix_s > self.config.centring_grace_s:
                self._stop(frame)
            self._advance_estimate()
            if now - max(self.estimator.last_fix_s, self._state_entered_s) > self.config.centring_lost_s:
                self._go_lost(
                    frame,
                    f"{self.target.id} not recognised for {self.config.centring_lost_s:.0f} s while centring",
                )
            return
        if self.estimate is None:
            self._stop(frame)
            return
        offset_east = self.estimate.east_m - self.target.center_east_m
        offset_north = self.estimate.north_m - self.target.center_north_m
        timed_out = now - self._state_entered_s > self.config.centring_timeout_s
        judgement = self.arrival.update(
            offset_east,
            offset_north,
            speed_m_s=self.estimator.command.horizontal_speed_m_s,
            timed_out=timed_out,
        )
        if judgement.arrived:
            self._altitude_target_m = self.config.altitude_m
            self.current = self.target
            self.log.visited.append(self.current.id)
            how = "" if not timed_out else f" after {self.config.centring_timeout_s:.0f} s of centring"
            self._transition(
                NavState.DECIDING,
                f"arrived over {self.current.id} ({judgement.mean_distance_m:.2f} m off centre, mean of "
                f"{judgement.fixes} fixes{how})",
            )
            self._stop(frame)
            return
        if timed_out:
            self._go_lost(
                frame,
                f"centring over {self.target.id} did not converge in {self.config.centring_timeout_s:.0f} s "
                f"({judgement.mean_distance_m:.1f} m off)",
            )
            return
        # Servo on the latest fix: the mean lags a moving vehicle.
        east, north = centring_velocity(
            offset_east,
            offset_north,
            gain_per_s=self.config.centering_gain_per_s,
            max_speed_m_s=self.config.cruise_speed_m_s,
        )
        self._send(east, north, frame, recognised=True)

    def _go_lost(self, frame: CameraFrame | None, reason: str) -> None:
        self._stop(frame)
        self._transition(NavState.LOST, reason)
        self._failures += 1
        if self._failures > self.config.max_relocalisations:
            self._fail(
                f"lost {self._failures} times (max_relocalisations {self.config.max_relocalisations}): {reason}"
            )
        how = "stopped and holding; global relocalisation"
        climb_m = min(
            self.config.relocalise_climb_factor * self.config.altitude_m, self.safety.max_altitude_m - 1.0
        )
        if self._failures >= self.config.relocalise_climb_from_try and climb_m > self.config.altitude_m:
            self._altitude_target_m = climb_m
            how = f"stopped; climbing to {climb_m:.0f} m for a wider view, the landmarks around the estimate"
        self._transition(NavState.RELOCALISING, f"{how} (try {self._failures})")
        self.log.relocalisations += 1

    def _on_lost(self, frame: CameraFrame) -> None:
        self._transition(NavState.RELOCALISING, "frames usable again; global relocalisation")
        self._on_relocalising(frame)

    def _climbing(self) -> bool:
        """Whether the vehicle is still on its way to the altitude it relocalises from."""
        altitude_m = self.vehicle.telemetry().altitude_m
        if not math.isfinite(altitude_m):
            return False
        tolerance_m = max(2.0, 0.05 * self._altitude_target_m)
        # Bounded in time: a vehicle that cannot climb (a ceiling, a weak motor) still tries.
        climb_s = abs(self._altitude_target_m - self.config.altitude_m) / self.config.max_vertical_speed_m_s
        in_state_s = self.vehicle.now_s() - self._state_entered_s
        return abs(altitude_m - self._altitude_target_m) > tolerance_m and in_state_s < 2.0 * climb_s + 5.0

    def _on_relocalising(self, frame: CameraFrame) -> None:
        self._stop(frame)
        climbing = self._climbing()
        if climbing:
            self._frames_before_altitude = self._frames_in_state  # the try counts from the new altitude
        # Where dead reckoning says the vehicle is, the landmarks around it are verified one by
        # one (the same decision as in flight); retrieval over all landmarks is the fallback,
        # on every other frame, for a vehicle whose estimate is wrong or missing. While the local
        # candidates' refused frames are adding up in the fused belief, every frame is local.
        local = self._local_candidates()
        gathering = self._gathering_weak_evidence()
        # Above the mission altitude only the landmarks around the estimate are asked: retrieval over
        # every landmark was tried at the mission altitude, and from higher up it answered a wrong
        # place over snow (a frame of 1.6 x the footprint against every landmark's tile).
        above = self._altitude_target_m > self.config.altitude_m
        use_local = bool(local) and (above or gathering or self._frames_in_state % 2 == 1)
        sighting = self._recognise(frame, local if use_local else None)
        if use_local:
            self._note_weak_evidence()
        if sighting is not None and self.estimate is not None:
            # The landmark nearest the fix, not the tile that matched (tiles overlap their neighbours').
            landmark = self.grid.nearest(self.estimate.east_m, self.estimate.north_m)
            self.current = landmark
            self.target = landmark
            self._transition(NavState.CENTERING, f"relocalised over {landmark.id}; centre, then resume")
            self._on_centering(frame, sighting)
            return
        budget = self.config.relocalise_frames
        if self._gathering_weak_evidence():
            budget = max(budget, self.config.relocalise_gather_frames)
        tried = self._frames_in_state - self._frames_before_altitude
        if not climbing and tried >= budget:
            self._go_lost(frame, f"relocalisation failed over {tried} frames")

    def _note_weak_evidence(self) -> None:
        """Remember this frame if it was refused alone but placed the vehicle strongly enough to fix."""
        record = self.log.recognitions[-1] if self.log.recognitions else None
        if (
            record is not None
            and record.weak_landmark_id is not None
            and record.weak_likelihood_ratio >= self.config.min_weak_likelihood_ratio
        ):
            self._weak_frame_in_state = self._frames_in_state

    def _gathering_weak_evidence(self) -> bool:
        """Whether the fused belief is gathering refused frames' placements (see ``relocalise_gather_frames``)."""
        return (
            self.fusion is not None
            and self.config.relocalise_gather_frames > 0
            and self._weak_frame_in_state is not None
            and self._frames_in_state - self._weak_frame_in_state <= self.config.relocalise_gather_gap_frames
            and self._frames_in_state - self._frames_before_altitude < self.config.relocalise_gather_frames
        )

    def _on_blank(self, frame: CameraFrame | None) -> None:
        self.log.blank_frames += 1
        self._blank_count += 1
        if self.state is NavState.HOLDING_BLIND:
            self._stop(frame)
            if self.vehicle.now_s() - self._state_entered_s > self.config.blind_hold_s:
                self._fail(f"camera blank or missing for {self._blank_count} frames; failsafe")
            return
        if self._blank_count >= self.config.blank_frames_before_hold:
            self._stop(frame)
            what = "no frames" if frame is None else "blank frames"
            self._transition(NavState.HOLDING_BLIND, f"{self._blank_count} consecutive {what}: stop and hold")
            return
        if self.state in (NavState.CENTERING, NavState.CONFIRMING_START, NavState.RELOCALISING):
            self._stop(frame)
        elif self.state is NavState.TRANSIT:
            self._advance_estimate()

    # --- endings -------------------------------------------------------------------------------

    def _land(self) -> None:
        self.vehicle.land()
        self._wait_on_ground(self.config.landing_timeout_s)
        self._transition(NavState.DONE, self._reason or "landed")

    def _engage_failsafe(self) -> None:
        action: AgentFailsafe = self.config.failsafe
        try:
            self.vehicle.hold()
        except LinkError as error:
            _log.warning("hold before the failsafe failed: %s", error)
        if action == "return":
            try:
                self.vehicle.return_to_launch()
            except LinkError as error:
                # A GPS-denied vehicle cannot return home (PX4 refuses): land where it is.
                _log.warning("return refused (%s); landing instead", error)
                action = "land"
        if action == "land":
            self.vehicle.land()
        self._failsafe_engaged = action
        self._transition(NavState.DONE, f"failsafe {action}: {self._reason}")
        self._wait_on_ground(self.config.landing_timeout_s)

    def _wait_on_ground(self, timeout_s: float) -> None:
        deadline_s = self.vehicle.now_s() + timeout_s
        while self.vehicle.now_s() < deadline_s:
            telemetry = self.vehicle.telemetry()
            if not telemetry.armed and not telemetry.in_air:
                return
            if not telemetry.connected:
                _log.warning("link lost while waiting for the landing")
                return
            self.vehicle.wait(0.5)
        _log.warning("vehicle still armed %.0f s after the landing command", timeout_s)


class _FailsafeNowError(Exception):
    """Unwinds a tick once the navigator decided on its failsafe."""


__all__ = [
    "CandidateSet",
    "NavigationObserver",
    "Navigator",
    "NavigatorConfig",
    "StopRequest",
    "centring_velocity",
    "is_blank",
]
