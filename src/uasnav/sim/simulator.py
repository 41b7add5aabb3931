"""The simulator: one PyBullet client, the quadrotor, the commander, the MAVLink endpoint, the
camera and its stream, logs and a clock, composed and sequenced.

Per control cycle (``control_rate_hz``, 60 Hz by default, a divisor of the physics rate): the
endpoint reads what clients sent and sends what is due, the commander turns it into a
trajectory setpoint, and the vehicle integrates ``physics_rate_hz / control_rate_hz`` physics
ticks with it. Camera frames (at the camera rate, simulation time) and ground-truth rows follow.

Two ways to run:

* **lockstep** (in-process): :meth:`Simulator.step` / :meth:`Simulator.advance` /
  :meth:`Simulator.render_frame`, as fast as the CPU allows and deterministic for a seed
  (``render_on_demand``: the camera renders only in :meth:`Simulator.render_frame`);
* **real time**: :meth:`Simulator.run` (blocking) or :meth:`Simulator.start` (a background
  thread), paced at ``speed_factor`` x real time for MAVLink clients.

:meth:`Simulator.close` stops the loop, closes sockets and the HTTP server, flushes logs and
disconnects PyBullet; the simulator is a context manager.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import Field

from uasnav.config import FrozenModel
from uasnav.errors import ConfigError, SimError
from uasnav.frames import GeoReference, yaw_enu_from_ned
from uasnav.sim.clock import LockstepClock, RealTimeClock
from uasnav.sim.commander import Commander
from uasnav.sim.flight_ulog import FlightULog
from uasnav.sim.home import Home, place_vehicle
from uasnav.sim.mavlink_endpoint import MavlinkConfig, VehicleEndpoint
from uasnav.sim.mavlink_link import read_signing_key
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.sensor_noise import TelemetryNoise, TelemetryNoiseModel
from uasnav.sim.state import ControlLimits, Frame, TrajectorySetpoint, VehicleState
from uasnav.sim.telemetry_log import GroundTruthWriter, TlogWriter
from uasnav.world.spec import DEFAULT_ORIGIN_ALTITUDE_M, DEFAULT_ORIGIN_DEG

if TYPE_CHECKING:
    from uasnav.sim.camera import DownwardCamera
    from uasnav.sim.camera_stream import CameraStreamServer

logger = logging.getLogger(__name__)

RendererChoice = Literal["auto", "egl", "tiny", "warp"]
# In real time, the camera may use at most this share of the wall time; a slower renderer gets
# a lower frame rate instead of slowing physics and MAVLink down.
CAMERA_WALL_SHARE = 0.5
# Default origin when no world is given: the paper's area in Columbus, Ohio, at its ground's
# altitude (the default world's origin too, so a bare-ground run and the default world share one
# home: tests/sim/test_home.py).
DEFAULT_ORIGIN = (DEFAULT_ORIGIN_DEG[0], DEFAULT_ORIGIN_DEG[1], DEFAULT_ORIGIN_ALTITUDE_M)


class SimConfig(FrozenModel):
    """Everything that defines a simulator run. Frozen and validated."""

    world: str | None = Field(
        default=None, description="world folder or preset name; None: bare ground, no camera"
    )
    condition: str | None = Field(
        default=None, description="flight condition of the world (default: reference)"
    )
    airframe: str = "x500"
    physics_rate_hz: float = Field(default=240.0, gt=0.0)
    control_rate_hz: float = Field(default=60.0, gt=0.0)
    speed_factor: float = Field(default=1.0, gt=0.0, description="real-time factor of run(); inf = unpaced")
    gps: bool = True
    renderer: RendererChoice = "auto"
    scene: Literal["auto", "flat", "3d"] = Field(
        default="auto",
        description="flat: the ground mosaic; 3d: houses, trees and cars as geometry; auto: 3d for a "
        "procedural world unless the renderer is warp, else flat (uasnav.sim.world_scene.flown_scene)",
    )
    camera: bool = True
    camera_rate_hz: float = Field(
        default=20.0, gt=0.0, le=240.0, description="frames rendered per simulated second"
    )
    camera_pitch_deg: float = Field(
        default=-90.0,
        ge=-90.0,
        le=0.0,
        description="the camera's mount pitch: -90 straight down (nadir), -70 tilted 20 deg toward the nose",
    )
    render_on_demand: bool = Field(
        default=False,
        description="the camera renders only when asked (render_frame), never on its own clock; "
        "lockstep runs, where the agent asks for each frame it processes",
    )
    stream_port: int | None = Field(
        default=None, ge=0, le=65535, description="MJPEG server port; None: no server"
    )
    stream_host: str = "127.0.0.1"
    mavlink: MavlinkConfig | None = MavlinkConfig()
    signing_key_file: str | None = None
    log_dir: str | None = None
    ground_truth_rate_hz: float = Field(default=50.0, gt=0.0)
    seed: int = Field(default=0, ge=0)
    params: dict[str, float] = Field(default_factory=dict, description="PX4 parameter overrides")
    origin_latitude_deg: float = DEFAULT_ORIGIN[0]
    origin_longitude_deg: float = DEFAULT_ORIGIN[1]
    origin_altitude_m: float = DEFAULT_ORIGIN[2]
    # PX4 SITL's home (PX4_HOME_LAT/LON/ALT, `uasnav sim --home`); None: the world's or the
    # origin above. See uasnav.sim.home for how a world moves with it or refuses it.
    home_latitude_deg: float | None = Field(default=None, ge=-90.0, le=90.0)
    home_longitude_deg: float | None = Field(default=None, ge=-180.0, le=180.0)
    home_altitude_m: float | None = Field(default=None, ge=-10_000.0, le=10_000.0)
    start_position_enu_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_heading_deg: float = Field(default=0.0, description="initial compass heading (0 = north)")
    wind_steady_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wind_gust_std_m_s: float = Field(default=0.0, ge=0.0, description="horizontal gust standard deviation")
    battery_initial_charge: float | None = Field(default=None, gt=0.0, le=1.0, description="None: full")
    telemetry_noise: TelemetryNoise | None = Field(
        default=None, description="seeded noise on reported position/velocity/attitude; None: truth"
    )

    def model_post_init(self, __context: Any) -> None:
        if (self.home_latitude_deg is None) != (self.home_longitude_deg is None):
            raise ConfigError("home_latitude_deg and home_longitude_deg go together (give both or neither)")
        ratio = self.physics_rate_hz / self.control_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(
                f"control_rate_hz {self.control_rate_hz:g} must divide physics_rate_hz {self.physics_rate_hz:g} "
                "(e.g. 60 Hz control with 240 Hz physics)"
            )
        if self.scene == "3d" and self.renderer == "warp":
            raise ConfigError(
                "renderer 'warp' draws flat ground only (the exact ground homography) and ignores 3D geometry; "
                "use renderer egl, tiny or auto with scene '3d', or scene 'flat' with warp"
            )


def control_limits_from_params(params: ParamStore) -> ControlLimits:
    """The controller limits that the MPC_* parameters set."""
    return ControlLimits(
        cruise_speed_m_s=params.get("MPC_XY_CRUISE"),
        max_speed_xy_m_s=params.get("MPC_XY_VEL_MAX"),
        max_climb_m_s=params.get("MPC_Z_VEL_MAX_UP"),
        max_descent_m_s=params.get("MPC_Z_VEL_MAX_DN"),
        max_tilt_rad=math.radians(params.get("MPC_TILTMAX_AIR")),
        max_accel_xy_m_s2=params.get("MPC_ACC_HOR_MAX"),
        max_yaw_rate_rad_s=math.radians(params.get("MPC_YAWRAUTO_MAX")),
        land_speed_m_s=params.get("MPC_LAND_SPEED"),
        takeoff_speed_m_s=params.get("MPC_TKO_SPEED"),
    )


class Simulator:
    """See the module docstring. ``world`` may be passed already loaded (tests, sweeps)."""

    def __init__(self, config: SimConfig | None = None, *, world: Any = None) -> None:
        from uasnav.sim import pybullet_scene
        from uasnav.sim.airframe import airframe_preset
        from uasnav.sim.environment import WindParams
        from uasnav.sim.pybullet_vehicle import PyBulletQuadrotor, add_ground_plane

        self.config = config = config if config is not None else SimConfig()
        self._closed = False
        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._error: BaseException | None = None
        seeds = np.random.SeedSequence(config.seed).spawn(3)  # vehicle, camera, telemetry noise

        if world is None and config.world is not None:
            from uasnav.world.cache import resolve_world
            from uasnav.world.folder import load_world

            world = load_world(resolve_world(config.world, progress=True))
        self.world = world
        default_origin = (
            world.georef
            if world is not None
            else GeoReference(
                config.origin_latitude_deg, config.origin_longitude_deg, config.origin_altitude_m
            )
        )
        home = (
            Home(config.home_latitude_deg, config.home_longitude_deg, config.home_altitude_m)
            if config.home_latitude_deg is not None or config.home_altitude_m is not None
            else None
        )
        self.georef, start_enu_m = place_vehicle(
            home, default_origin=default_origin, start_enu_m=config.start_position_enu_m, world=world
        )
        overrides = dict(config.params)
        if not config.gps:
            overrides.setdefault("SENS_EN_GPSSIM", 0)
            overrides.setdefault("EKF2_GPS_CTRL", 0)
        self.params = ParamStore(overrides)

        wants_camera = config.camera and world is not None
        renderer = config.renderer if wants_camera else "tiny"
        self.scene = pybullet_scene.connect(renderer)
        self.tlog: TlogWriter | None = None
        self.ground_truth: GroundTruthWriter | None = None
        self.ulog: FlightULog | None = None
        self.endpoint: VehicleEndpoint | None = None
        self.camera: DownwardCamera | None = None
        self.prepared_scene: Any = None  # what the camera draws (uasnav.sim.world_scene.PreparedScene)
        self.stream: CameraStreamServer | None = None
        try:
            add_ground_plane(self.scene.client_id)
            ground_texture = self._load_ground(world) if wants_camera else None
            airframe = airframe_preset(config.airframe)
            battery = airframe.battery
            if config.battery_initial_charge is not None:
                battery = dataclasses.replace(battery, initial_charge_fraction=config.battery_initial_charge)
            wind = WindParams(
                steady_enu_m_s=config.wind_steady_enu_m_s,
                gust_std_horizontal_m_s=config.wind_gust_std_m_s,
                gust_std_vertical_m_s=config.wind_gust_std_m_s * 0.3,
            )
            self.vehicle = PyBulletQuadrotor(
                self.scene.client_id,
                airframe,
                physics_rate_hz=config.physics_rate_hz,
                limits=control_limits_from_params(self.params),
                wind=wind,
                battery=battery,
                seed=seeds[0],
                initial_position_enu_m=start_enu_m,
                initial_yaw_enu_rad=yaw_enu_from_ned(math.radians(config.start_heading_deg)),
            )
            self.commander = Commander(self.params, self.georef, self.vehicle.state, gps_enabled=config.gps)
            self.commander.on_statustext = self._log_statustext
            log_origin = time.time()
            log_dir = Path(config.log_dir) if config.log_dir is not None else None
            if log_dir is not None:
                self.tlog = TlogWriter(log_dir / "flight.tlog")
                self.ground_truth = GroundTruthWriter(log_dir / "ground_truth.csv")
                from uasnav.sim.mavlink_telemetry import FLIGHT_SW_VERSION

                self.ulog = FlightULog(
                    log_dir / "flight.ulg",
                    self.params,
                    self.georef,
                    max_rotor_speed_rad_s=airframe.max_rotor_speed_rad_s,
                    battery_capacity_mah=battery.capacity_ah * 1000.0,
                    cell_count=battery.cell_count,
                    software_version=f"{FLIGHT_SW_VERSION:08x}",
                )
            if config.mavlink is not None:
                key = read_signing_key(config.signing_key_file) if config.signing_key_file else None
                self.endpoint = VehicleEndpoint(
                    config.mavlink,
                    self.commander,
                    self.params,
                    self.georef,
                    signing_key=key,
                    tlog=self.tlog,
                    log_time_origin_s=log_origin,
                    telemetry_noise=(
                        TelemetryNoiseModel(config.telemetry_noise, seeds[2])
                        if config.telemetry_noise is not None
                        else None
                    ),
                    log_dir=log_dir,
                    flush_logs=self._flush_logs,
                    max_stream_rate_hz=config.physics_rate_hz,
                )
            if wants_camera:
                from uasnav.sim.camera import CameraConfig, DownwardCamera

                effects = world.resolve_condition(config.condition).image if world is not None else None
                self.camera = DownwardCamera(
                    self.scene,
                    CameraConfig(rate_hz=config.camera_rate_hz, pitch_deg=config.camera_pitch_deg),
                    ground=ground_texture,
                    effects=effects,
                    seed=seeds[1],
                    ground_by_warp=self.prepared_scene is not None and self.prepared_scene.ground_by_warp,
                )
            if config.stream_port is not None and self.camera is not None:
                from uasnav.sim.camera_stream import CameraStreamServer

                self.stream = CameraStreamServer(config.stream_host, config.stream_port).start()
        except BaseException:
            self._teardown()
            raise

        self.control_every = round(config.physics_rate_hz / config.control_rate_hz)
        self._clock: LockstepClock | RealTimeClock = LockstepClock()
        self._setpoint: TrajectorySetpoint | None = None
        self._state: VehicleState = self.vehicle.state
        self._tick_states: list[VehicleState] = [self._state]  # every physics tick of the last cycle
        self._next_frame_s = 0.0
        self._next_truth_s = 0.0
        self._latest_frame: Frame | None = None
        self.cycles = 0
        self.frames_rendered = 0
        self.frames_dropped = 0  # real time only: frames skipped to keep pace
        self._render_cost_s: float | None = None  # smoothed wall seconds per rendered frame
        self._camera_rest_until_s = 0.0  # real time: no frame before this (simulation time)
        self._link_left_s: float | None = None  # wall seconds of this cycle's link budget left

    def _load_ground(self, world: Any) -> Any:
        from uasnav.sim import world_scene

        prepared = world_scene.prepare_scene(
            world, self.config.condition, scene=self.config.scene, renderer=self.scene.renderer
        )
        world_scene.load_scene(self.scene, prepared)
        self.prepared_scene = prepared
        return prepared.ground_texture

    # --- state -------------------------------------------------------------------------------

    @property
    def state(self) -> VehicleState:
        """The latest true state (an immutable snapshot, safe to read from any thread)."""
        return self._state

    @property
    def time_s(self) -> float:
        return self._state.time_s

    @property
    def latest_frame(self) -> Frame | None:
        return self._latest_frame

    def urls(self) -> dict[str, str]:
        """Connection strings a client needs."""
        out: dict[str, str] = {}
        if self.endpoint is not None:
            cfg = self.endpoint.config
            out["mavsdk"] = f"udpin://{cfg.remote_host}:{cfg.api_remote_port}"
            out["api_link"] = (
                f"udp {cfg.bind_host}:{self.endpoint.api_port} -> {cfg.remote_host}:{cfg.api_remote_port}"
            )
            if self.endpoint.gcs_port is not None:
                out["gcs"] = f"udpin:{cfg.remote_host}:{cfg.gcs_remote_port}"
                out["gcs_link"] = (
                    f"udp {cfg.bind_host}:{self.endpoint.gcs_port} -> {cfg.remote_host}:{cfg.gcs_remote_port}"
                )
        if self.stream is not None:
            out["camera_stream"] = self.stream.stream_url
            out["camera_frame"] = self.stream.frame_url
        return out

    # --- lockstep ----------------------------------------------------------------------------

    def step(self) -> VehicleState:
        """One control cycle (``physics_rate / control_rate`` physics ticks)."""
        with self._lock:
            self._check_open()
            state = self._state
            link_time = self._clock.link_time_s()
            if self.endpoint is not None:
                budget_s = self._link_budget_s()
                self.endpoint.service(
                    state, link_time_s=link_time, budget_s=budget_s, tick_states=self._tick_states
                )
                self._link_left_s = (
                    None if budget_s is None else budget_s - self.endpoint.last_incoming_wall_s
                )
            self._setpoint = self.commander.update(state, link_time_s=link_time)
            self.vehicle.failed_motors = self.commander.failed_motors
            if self.ulog is not None:
                self.ulog.record(state, self.commander.status(), self._setpoint)
            ticks: list[VehicleState] = []
            state = self.vehicle.advance(
                self._setpoint, armed=self.commander.armed, ticks=self.control_every, tick_states=ticks
            )
            self._state = state
            self._tick_states = ticks
            self.cycles += 1
            if isinstance(self._clock, LockstepClock):
                self._clock.pace(state.time_s)  # lockstep: link time is simulation time
            if (
                self.camera is not None
                and not self.config.render_on_demand
                and state.time_s + 1e-9 >= self._next_frame_s
            ):
                period_s = 1.0 / self.camera.config.rate_hz
                self._next_frame_s = state.time_s + period_s
                clock = self._clock
                # In real time, a renderer slower than the camera rate drops frames instead of
                # slowing physics and MAVLink (clients time out after 3 s without heartbeats).
                paced = isinstance(clock, RealTimeClock) and math.isfinite(clock.speed_factor)
                late_s = -clock.time_until(state.time_s) if isinstance(clock, RealTimeClock) else 0.0
                resting = paced and state.time_s + 1e-9 < self._camera_rest_until_s
                if resting or late_s > 0.5 * period_s / clock.speed_factor:
                    self.frames_dropped += 1
                else:
                    started = time.perf_counter()
                    self._latest_frame = self.camera.render(state)
                    cost_s = time.perf_counter() - started
                    self.frames_rendered += 1
                    if self.stream is not None:
                        self.stream.publish(self._latest_frame)
                    ema = self._render_cost_s
                    self._render_cost_s = cost_s if ema is None else 0.8 * ema + 0.2 * cost_s
                    if paced:
                        # Keep the renderer to CAMERA_WALL_SHARE of the wall time: a frame slower
                        # than the clock's lag limit would otherwise rebase the clock on every
                        # render and slow the whole simulation down (TinyRenderer: 0.3x, measured).
                        gap_s = self._render_cost_s * clock.speed_factor / CAMERA_WALL_SHARE
                        self._camera_rest_until_s = state.time_s + gap_s
            if self.ground_truth is not None:
                self._write_ground_truth(ticks)
            return state

    def _write_ground_truth(self, ticks: list[VehicleState]) -> None:
        """Rows at ``ground_truth_rate_hz`` of simulated time: the first physics tick at or after
        each due time (a grid, so 50 Hz is 50 rows a second whatever the control rate; each row
        is the true state at its own tick, within one physics tick of the grid)."""
        writer = self.ground_truth
        if writer is None:
            return
        rate_hz = self.config.ground_truth_rate_hz
        mode, landed_state = self.commander.mode.name, self.commander.landed_state.name
        for tick in ticks:
            if tick.time_s + 1e-9 < self._next_truth_s:
                continue
            writer.write(tick, armed=self.commander.armed, mode=mode, landed_state=landed_state)
            self._next_truth_s = (math.floor(tick.time_s * rate_hz + 1e-6) + 1) / rate_hz

    def _flush_logs(self) -> None:
        """Make the log files current on disk (before a log download or an FTP read)."""
        for log in (self.ulog, self.tlog, self.ground_truth):
            if log is not None:
                log.flush()

    def _log_statustext(self, severity: int, text: str) -> None:
        if self.ulog is not None:
            self.ulog.log_text(severity, self._state.time_s, text)

    def _link_budget_s(self) -> float | None:
        """Wall seconds incoming MAVLink may take in this control cycle (paced runs only).

        A share (``MavlinkConfig.link_wall_share``) of the cycle's wall period, so that a
        MAVLink flood cannot starve the physics (issue 11: simulated time advanced 15 s in 61 s
        of wall time under a flood). Lockstep and unpaced runs are not budgeted: their
        simulated time does not depend on the wall clock.
        """
        clock, mavlink = self._clock, self.config.mavlink
        if mavlink is None or mavlink.link_wall_share is None or not isinstance(clock, RealTimeClock):
            return None
        if not math.isfinite(clock.speed_factor):
            return None
        return mavlink.link_wall_share / (self.config.control_rate_hz * clock.speed_factor)

    def advance(self, duration_s: float) -> VehicleState:
        """Run ``duration_s`` of simulation time in lockstep (rounded to control cycles)."""
        if not (duration_s >= 0 and math.isfinite(duration_s)):
            raise SimError(f"duration_s must be finite and >= 0, got {duration_s!r}")
        cycles = round(duration_s * self.config.control_rate_hz)
        for _ in range(cycles):
            self.step()
        return self._state

    def render_frame(self) -> Frame:
        """A camera frame of the current state, rendered now (lockstep use)."""
        with self._lock:
            self._check_open()
            if self.camera is None:
                raise SimError(
                    "this simulator has no camera: give it a world (SimConfig.world) and camera=True"
                )
            frame = self.camera.render(self._state)
            self._latest_frame = frame
            return frame

    # --- real time ---------------------------------------------------------------------------

    def run(self, duration_s: float | None = None, *, stop: threading.Event | None = None) -> None:
        """Run paced at ``speed_factor`` x real time until ``duration_s`` (sim) or ``stop`` is set."""
        stop_event = stop if stop is not None else self._stop
        # A stall up to 1 s (a slow frame, a loaded machine) is caught up in a burst of physics
        # (about 50x real time); a longer one rebases the clock instead.
        clock = RealTimeClock(self.config.speed_factor, max_lag_s=1.0)
        self._clock = clock
        clock.start(self._state.time_s)
        end_s = math.inf if duration_s is None else self._state.time_s + duration_s
        try:
            while not stop_event.is_set() and not self._stop.is_set() and self._state.time_s < end_s:
                self.step()
                self._wait_for(clock, self._state.time_s)
        finally:
            self._clock = LockstepClock()
            self._clock.start(self._state.time_s)

    def _wait_for(self, clock: RealTimeClock, sim_time_s: float) -> None:
        """Wait until ``sim_time_s`` is due, handling MAVLink traffic the moment it arrives.

        Commands are then ACKed within a fraction of a millisecond instead of waiting for the
        next control cycle (which a client in lock-step with our replies would always hit).
        """
        endpoint = self.endpoint
        for _ in range(10_000):  # bounded: each pass either handles traffic or times out
            wait = clock.time_until(sim_time_s)
            if wait <= 0:
                return
            if endpoint is None:
                time.sleep(wait)
                return
            left_s = self._link_left_s
            if left_s is not None and left_s <= 0:
                # This cycle's link budget is spent: what arrives waits for the next cycle.
                time.sleep(wait)
                return
            if endpoint.wait_readable(wait):
                with self._lock:
                    if self._closed:
                        return
                    budget_s = None if left_s is None else min(left_s, max(clock.time_until(sim_time_s), 0.0))
                    endpoint.handle_incoming(link_time_s=clock.link_time_s(), budget_s=budget_s)
                    if left_s is not None:
                        self._link_left_s = left_s - endpoint.last_incoming_wall_s

    def start(self) -> Simulator:
        """Run in real time on a background thread until :meth:`stop` / :meth:`close`."""
        if self._thread is not None:
            return self
        self._stop.clear()

        def target() -> None:
            try:
                self.run()
            except BaseException as error:  # surfaced by stop()/close()
                self._error = error
                logger.exception("simulator loop died")

        self._thread = threading.Thread(target=target, name="uasnav-sim", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the background loop (bounded wait); re-raises an error of the loop as SimError."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout_s)
            if thread.is_alive():
                logger.warning("simulator loop did not stop within %.1f s", timeout_s)
        if self._error is not None:
            error, self._error = self._error, None
            raise SimError(f"the simulator loop failed: {error!r}") from error

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # --- shutdown ----------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise SimError("the simulator is closed")

    def _teardown(self) -> None:
        from uasnav.sim import pybullet_scene

        if self.stream is not None:
            self.stream.close()
        if self.endpoint is not None:
            self.endpoint.close()
        if self.tlog is not None:
            self.tlog.close()
        if self.ground_truth is not None:
            self.ground_truth.close()
        if self.ulog is not None:
            self.ulog.close()
        pybullet_scene.disconnect(self.scene)

    def close(self) -> None:
        """Stop, close sockets and the stream server, flush logs, disconnect PyBullet (idempotent)."""
        if self._closed:
            return
        try:
            self.stop()
        finally:
            with self._lock:
                self._closed = True
                self._teardown()

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["SimConfig", "Simulator", "control_limits_from_params"]
