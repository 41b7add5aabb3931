"""Small fakes of the vehicle, camera, recognizer and policy for navigator unit tests.

The fake vehicle is a kinematic point with a first-order velocity response (time constant
``tau_s``) on a simulated clock; the fake recognizer sees the *true* position through the fake
camera (which stamps each frame with it) and reports the vehicle offset from the closest
candidate whose 96 m x 72 m footprint contains it, like the real one. Nothing here is used by the
library.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from uasnav.agent.navigator import Navigator, NavigatorConfig
from uasnav.agent.safety import Geofence, SafetyLimits
from uasnav.agent.vision_link import FrameFusion
from uasnav.link.frame_source import CameraFrame
from uasnav.link.vehicle import FlightMode, LandedState, Telemetry, VelocityCommand
from uasnav.world.grid import Direction, Landmark, LandmarkGrid

#: the navigator tests' grid: 3 x 3 landmarks, 40 m x 30 m apart
GRID = LandmarkGrid(rows=3, cols=3, spacing_east_m=40.0, spacing_north_m=30.0)


@dataclass
class FakeVehicle:
    dt_s: float = 0.02
    tau_s: float = 0.4
    climb_m_s: float = 3.0
    time_s: float = 0.0
    east_m: float = 0.0
    north_m: float = 0.0
    up_m: float = 0.0
    v_east: float = 0.0
    v_north: float = 0.0
    v_up: float = 0.0
    armed: bool = False
    mode: FlightMode = FlightMode.READY
    connected: bool = True
    command: VelocityCommand | None = None
    sent: list[tuple[float, VelocityCommand]] = field(default_factory=list)
    calls: list[str] = field(default_factory=list)
    trace: list[tuple[float, float, float, float]] = field(default_factory=list)
    link_lost_at_s: float | None = None

    def connect(self, *, timeout_s: float = 20.0) -> None:
        self.calls.append("connect")

    def close(self) -> None:
        self.calls.append("close")

    def telemetry(self) -> Telemetry:
        landed = LandedState.ON_GROUND if self.up_m < 0.05 else LandedState.IN_AIR
        return Telemetry(
            time_s=self.time_s,
            connected=self.connected,
            armed=self.armed,
            flight_mode=self.mode,
            landed_state=landed,
            altitude_m=self.up_m,
            heading_ned_rad=0.0,
            roll_rad=0.0,
            pitch_rad=0.0,
            yaw_ned_rad=0.0,
            battery_remaining=0.9,
        )

    def telemetry_at(self, time_s: float, *, on_vehicle_clock: bool = False) -> Telemetry:
        return self.telemetry()

    def now_s(self) -> float:
        return self.time_s

    def _step(self) -> None:
        if self.link_lost_at_s is not None and self.time_s >= self.link_lost_at_s and self.connected:
            self.connected = False
            self.mode = FlightMode.RETURN  # what the autopilot's offboard-loss failsafe does
            self.command = None
        target = (0.0, 0.0, 0.0)
        if self.mode is FlightMode.OFFBOARD and self.command is not None:
            target = (self.command.east_m_s, self.command.north_m_s, -self.command.down_m_s)
        elif self.mode is FlightMode.LAND or self.mode is FlightMode.RETURN:
            target = (0.0, 0.0, -1.0 if self.up_m > 0 else 0.0)
        a = self.dt_s / self.tau_s
        self.v_east += a * (target[0] - self.v_east)
        self.v_north += a * (target[1] - self.v_north)
        self.v_up += a * (target[2] - self.v_up)
        self.east_m += self.v_east * self.dt_s
        self.north_m += self.v_north * self.dt_s
        self.up_m = max(0.0, self.up_m + self.v_up * self.dt_s)
        if self.mode in (FlightMode.LAND, FlightMode.RETURN) and self.up_m <= 0.0:
            self.armed = False
        self.time_s += self.dt_s
        self.trace.append((self.time_s, self.east_m, self.north_m, self.up_m))

    def wait(self, duration_s: float) -> None:
        steps = max(1, round(duration_s / self.dt_s))
        for _ in range(steps):
            self._step()

    def arm(self, *, timeout_s: float = 5.0) -> None:
        self.calls.append("arm")
        self.armed = True

    def takeoff(self, altitude_m: float, *, timeout_s: float = 60.0) -> None:
        self.calls.append("takeoff")
        self.mode = FlightMode.TAKEOFF
        if not self.armed:
            self.arm()
        while self.up_m < altitude_m - 0.05:
            self.up_m = min(altitude_m, self.up_m + self.climb_m_s * self.dt_s)
            self.time_s += self.dt_s
        self.mode = FlightMode.HOLD

    def start_velocity_control(self, *, timeout_s: float = 5.0) -> None:
        self.calls.append("offboard")
        self.command = VelocityCommand(0.0, 0.0, 0.0, 0.0)
        self.mode = FlightMode.OFFBOARD

    def set_velocity_ned(self, command: VelocityCommand) -> None:
        self.command = command
        self.sent.append((self.time_s, command))

    def hold(self, *, timeout_s: float = 5.0) -> None:
        self.calls.append("hold")
        self.mode = FlightMode.HOLD

    def land(self, *, timeout_s: float = 5.0) -> None:
        self.calls.append("land")
        self.mode = FlightMode.LAND

    def return_to_launch(self, *, timeout_s: float = 5.0) -> None:
        self.calls.append("return")
        self.mode = FlightMode.RETURN


@dataclass
class FakeCamera:
    """Frames textured with noise; the true position rides along for the fake recognizer."""

    vehicle: FakeVehicle
    blank_after_s: float | None = None
    missing_after_s: float | None = None
    sequence: int = 0
    positions: dict[int, tuple[float, float]] = field(default_factory=dict)

    def read(self, *, timeout_s: float = 1.0) -> CameraFrame | None:
        t = self.vehicle.time_s
        if self.missing_after_s is not None and t >= self.missing_after_s:
            self.vehicle.wait(timeout_s)
            return None
        rng = np.random.default_rng(self.sequence)
        if self.blank_after_s is not None and t >= self.blank_after_s:
            image = np.zeros((48, 64, 3), dtype=np.uint8)
        else:
            image = rng.integers(0, 255, size=(48, 64, 3), dtype=np.uint8)
        frame = CameraFrame(t, image, self.sequence)
        self.positions[self.sequence] = (self.vehicle.east_m, self.vehicle.north_m)
        self.sequence += 1
        return frame

    def close(self) -> None:
        return None


@dataclass(frozen=True)
class FakeMatch:
    landmark_id: str
    offset_east_m: float
    offset_north_m: float
    confidence: float = 0.9


@dataclass(frozen=True)
class FakeRecognition:
    best: FakeMatch
    confidence: float
    #: False for a frame refused alone whose placement is evidence only (EvidenceRecognizer)
    accepted: bool = True
    likelihood_ratio: float = math.inf

    @property
    def landmark_id(self) -> str:
        return self.best.landmark_id

    @property
    def results(self) -> tuple[FakeMatch, ...]:
        return (self.best,)


#: a wrong answer to inject: (the call number, the candidates or None for relocalisation) -> a
#: recognition to return instead of the true one, or None to answer truly
WrongAnswer = Callable[[int, Sequence[Landmark] | None], "FakeRecognition | None"]


@dataclass
class FakeRecognizer:
    camera: FakeCamera
    grid: LandmarkGrid
    half_footprint_m: tuple[float, float] = (48.0, 36.0)
    blind_after_s: float | None = None
    blind_until_s: float = math.inf
    relocalise_works: bool = True
    noise_m: float = 0.2
    wrong: WrongAnswer | None = None
    calls: int = 0
    candidate_counts: list[int] = field(default_factory=list)

    def _truth(self, image: np.ndarray) -> tuple[float, float]:
        # The newest frame is the one being asked about (frames are read one at a time).
        return self.camera.positions[self.camera.sequence - 1]

    def _blind(self) -> bool:
        t = self.camera.vehicle.time_s
        return self.blind_after_s is not None and self.blind_after_s <= t < self.blind_until_s

    def _match(self, east: float, north: float, candidates: Sequence[Landmark]) -> FakeRecognition | None:
        best: tuple[float, Landmark] | None = None
        for lm in candidates:
            dx, dy = east - lm.center_east_m, north - lm.center_north_m
            if abs(dx) < self.half_footprint_m[0] and abs(dy) < self.half_footprint_m[1]:
                d = math.hypot(dx, dy)
                if best is None or d < best[0]:
                    best = (d, lm)
        if best is None:
            return None
        lm = best[1]
        rng = np.random.default_rng(self.calls)
        ne = rng.normal(0.0, self.noise_m, size=2)
        return FakeRecognition(
            FakeMatch(lm.id, east - lm.center_east_m + ne[0], north - lm.center_north_m + ne[1]), 0.9
        )

    def recognise(self, image_bgr: np.ndarray, candidates: Sequence[Landmark]) -> FakeRecognition | None:
        self.calls += 1
        self.candidate_counts.append(len(candidates))
        injected = None if self.wrong is None else self.wrong(self.calls, candidates)
        if injected is not None:
            return injected
        if self._blind():
            return None
        return self._match(*self._truth(image_bgr), candidates)

    def relocalise(self, image_bgr: np.ndarray) -> FakeRecognition | None:
        self.calls += 1
        injected = None if self.wrong is None else self.wrong(self.calls, None)
        if injected is not None:
            return injected
        if not self.relocalise_works:
            return None
        return self._match(*self._truth(image_bgr), self.grid.landmarks)


@dataclass
class OraclePolicy:
    """Shortest path on a grid with no obstacles: close the row gap first, then the column gap."""

    grid: LandmarkGrid
    force: Direction | None = None

    def act(self, landmark_index: int, goal_index: int) -> Direction:
        current, goal = self.grid.landmark(landmark_index), self.grid.landmark(goal_index)
        if self.force is not None:
            return self.force
        if goal.row < current.row:
            return Direction.NORTH
        if goal.row > current.row:
            return Direction.SOUTH
        if goal.col > current.col:
            return Direction.EAST
        return Direction.WEST


def setup_navigator(
    *,
    start: str = "r2c0",
    goal: str = "r0c2",
    blank_after_s: float | None = None,
    missing_after_s: float | None = None,
    blind_after_s: float | None = None,
    blind_until_s: float = math.inf,
    relocalise_works: bool = True,
    link_lost_at_s: float | None = None,
    force: Direction | None = None,
    noise_m: float = 0.2,
    wrong: WrongAnswer | None = None,
    fused: bool = False,
    changed_ground: bool = False,
    recognizer_type: type[FakeRecognizer] | None = None,
    **config_changes: object,
) -> tuple[Navigator, FakeVehicle]:
    """A navigator over the fakes on :data:`GRID`, starting 3 m east and 2 m south of ``start``
    (``recognizer_type``: the fake recognizer's class, by default as ``changed_ground`` says)."""
    vehicle = FakeVehicle(link_lost_at_s=link_lost_at_s)
    start_lm = GRID.landmark(start)
    vehicle.east_m, vehicle.north_m = start_lm.center_east_m + 3.0, start_lm.center_north_m - 2.0
    camera = FakeCamera(vehicle, blank_after_s=blank_after_s, missing_after_s=missing_after_s)
    if recognizer_type is None:
        recognizer_type = FakeEvidenceRecognizer if changed_ground else FakeRecognizer
    recognizer = recognizer_type(
        camera,
        GRID,
        blind_after_s=blind_after_s,
        blind_until_s=blind_until_s,
        relocalise_works=relocalise_works,
        noise_m=noise_m,
        wrong=wrong,
    )
    config = NavigatorConfig(start_id=start, goal_id=goal, altitude_m=30.0, **config_changes)  # type: ignore[arg-type]
    safety = SafetyLimits(
        geofence=Geofence.around_grid(GRID, 30.0), max_speed_m_s=8.0, max_altitude_m=120.0, min_altitude_m=5.0
    )
    navigator = Navigator(
        config,
        vehicle=vehicle,
        frames=camera,
        recognizer=recognizer,
        policy=OraclePolicy(GRID, force=force),
        grid=GRID,
        safety=safety,
        fusion=FrameFusion(GRID) if fused else None,
    )
    return navigator, vehicle


@dataclass
class FakeEvidenceRecognizer(FakeRecognizer):
    """Over changed ground: only every ``accept_every``-th frame is accepted alone; the others are
    refused but still place the vehicle truly with likelihood ratio ``weak_ratio``, and every
    ``chance_every``-th of those is a chance placement at a random candidate (ratio 1.5)."""

    accept_every: int = 20
    weak_ratio: float = 30.0
    chance_every: int = 4

    def recognise(self, image_bgr: np.ndarray, candidates: Sequence[Landmark]) -> FakeRecognition | None:
        evidence = self.recognise_evidence(image_bgr, candidates)
        return evidence if evidence is not None and evidence.accepted else None

    def recognise_evidence(
        self, image_bgr: np.ndarray, candidates: Sequence[Landmark], attitude: object = None
    ) -> FakeRecognition | None:
        found = super().recognise(image_bgr, candidates)
        if found is None or self.calls % self.accept_every == 0:
            return found
        if self.calls % self.chance_every == 0:
            rng = np.random.default_rng(1000 + self.calls)
            lm = candidates[int(rng.integers(len(candidates)))]
            offset = rng.uniform(-15.0, 15.0, 2)
            return FakeRecognition(FakeMatch(lm.id, float(offset[0]), float(offset[1])), 0.2, False, 1.5)
        return FakeRecognition(found.best, 0.5, False, self.weak_ratio)


@dataclass
class FakeLapsingGroundRecognizer(FakeEvidenceRecognizer):
    """Frames are accepted alone until ``lapse_after_s``; then nothing is placed until the navigator
    relocalises (``relocalising``, set by the test); from then on every frame is refused alone:
    the true placement with likelihood ratio ``weak_ratio``, or (a seeded ``chance_fraction`` of the
    frames) a chance placement at a random candidate (ratio 1.5). Global retrieval finds nothing,
    as over ground changed since the map."""

    lapse_after_s: float = 13.0
    chance_fraction: float = 0.5
    relocalising: Callable[[], bool] = lambda: False
    _relocalised_once: bool = False

    def relocalise(self, image_bgr: np.ndarray) -> FakeRecognition | None:
        self.calls += 1
        return None

    def recognise_evidence(
        self, image_bgr: np.ndarray, candidates: Sequence[Landmark], attitude: object = None
    ) -> FakeRecognition | None:
        self.calls += 1
        self.candidate_counts.append(len(candidates))
        self._relocalised_once = self._relocalised_once or self.relocalising()
        truth = self._match(*self._truth(image_bgr), candidates)
        if self.camera.vehicle.time_s < self.lapse_after_s:
            return truth
        if not self._relocalised_once:
            return None
        rng = np.random.default_rng(10_000 + self.camera.sequence)
        if truth is None or rng.random() < self.chance_fraction:
            lm = candidates[int(rng.integers(len(candidates)))]
            offset = rng.uniform(-15.0, 15.0, 2)
            return FakeRecognition(FakeMatch(lm.id, float(offset[0]), float(offset[1])), 0.2, False, 1.5)
        return FakeRecognition(truth.best, 0.5, False, self.weak_ratio)


@dataclass
class FakeUnrecognisablePatchRecognizer(FakeRecognizer):
    """Ground the map no longer shows around ``patch_landmark`` (snow over a lawn, bare crowns): a
    frame whose centre is within ``patch_half_m`` of its centre is recognised (locally or by
    retrieval) only from ``clear_above_m`` up, where the frame sees the ground around the patch."""

    patch_landmark: str = "r0c1"
    patch_half_m: tuple[float, float] = (14.0, 11.0)
    clear_above_m: float = 40.0

    def _unrecognisable(self, east: float, north: float) -> bool:
        lm = self.grid.landmark(self.patch_landmark)
        over = (
            abs(east - lm.center_east_m) < self.patch_half_m[0]
            and abs(north - lm.center_north_m) < self.patch_half_m[1]
        )
        return over and self.camera.vehicle.up_m < self.clear_above_m

    def recognise(self, image_bgr: np.ndarray, candidates: Sequence[Landmark]) -> FakeRecognition | None:
        if self._unrecognisable(*self._truth(image_bgr)):
            self.calls += 1
            return None
        return super().recognise(image_bgr, candidates)

    def relocalise(self, image_bgr: np.ndarray) -> FakeRecognition | None:
        if self._unrecognisable(*self._truth(image_bgr)):
            self.calls += 1
            return None
        return super().relocalise(image_bgr)
