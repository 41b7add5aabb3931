"""The PX4-like commander and navigator: modes, arming, land detector, failsafes, missions.

It turns what the MAVLink endpoint hears (commands, mode changes, offboard setpoints, mission
uploads) into one :class:`~uasnav.sim.state.TrajectorySetpoint` per control cycle for the
cascaded flight controller, the way PX4's commander + navigator + flight tasks do:

* **Modes** (:class:`~uasnav.sim.flight_modes.Px4Mode`): take-off (climb to ``MIS_TAKEOFF_ALT``,
  then Hold), Hold (brake, then hold position), go-to (``DO_REPOSITION``: fly there, then Hold),
  Position/Altitude (no sticks in SITL, so they hold), Offboard (track the client's setpoints,
  admitted only while setpoints stream), Mission, Land (descend on PX4's speed profile, then
  auto-disarm after ``COM_DISARM_LAND``), Return (climb to ``RTL_RETURN_ALT``, fly home, land).
* **Rejections as PX4:** disarm in the air without force, Offboard without a setpoint stream,
  arming in Land/Return/Mission; position-based commands when the vehicle has no GPS; the mode
  requirements of PX4's commander (``mode_requirements.py``): without a global position, armed
  switches to Hold, Return or Mission are refused and so is arming in them; take-off selects
  Takeoff mode armed or not (arming then climbs), and ends in Hold only where Hold can run.
* **Failsafes:** offboard loss (``COM_OF_LOSS_T`` -> ``COM_OBL_RC_ACT``), data-link loss
  (``COM_DL_LOSS_T`` -> ``NAV_DLL_ACT``), geofence (``GF_MAX_HOR_DIST``/``GF_MAX_VER_DIST`` ->
  ``GF_ACTION``), battery (``BAT_CRIT_THR``/``BAT_EMERGEN_THR`` -> ``COM_LOW_BAT_ACT``): decided
  by the pure :func:`~uasnav.sim.failsafes.check_failsafes`, applied here.
* **Land detector** (:class:`~uasnav.sim.land_detector.LandDetector`) and **mission progress**
  (:class:`~uasnav.sim.mission_progress.MissionProgress`) in their own modules; so are the
  modes' own guidance: the sticks (``manual_control.py``: Position, Altitude, Stabilized),
  Orbit (``orbit.py``), Follow target (``follow_target.py``), and failure injection and
  calibration (``failure_injection.py``, ``calibration.py``).
* **Heading in auto modes** (missions, go-to, the return leg): ``MPC_YAW_MODE`` (PX4's default 0
  faces the next waypoint) unless the item or command gives a yaw.

Two clocks: guidance runs on simulation time (``VehicleState.time_s``); the timeouts that
judge the *link* (setpoint stream rate, offboard loss, data-link loss) run on ``link_time_s``,
the clock the MAVLink peers live in (wall time when the simulator runs against real clients,
simulation time in lockstep). A speed factor must not make a 20 Hz MAVSDK setpoint stream look
like a 2 Hz one.

Single-threaded by design: the simulator calls every method from its loop thread.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.errors import SimError
from uasnav.frames import (
    GeoReference,
    enu_from_heading_flu,
    euler_rpy_from_quat_wxyz,
    yaw_enu_from_ned,
)
from uasnav.sim.calibration import CalibrationKind, Calibrations
from uasnav.sim.failsafes import (
    FailsafeAction,
    FailsafeEngage,
    FailsafeLatches,
    FailsafeRegained,
    FailsafeStatus,
    check_failsafes,
    manual_control_present,
    resolve_action,
)
from uasnav.sim.failure_injection import InjectedFailures
from uasnav.sim.flight_modes import CommandResult, LandedState, MissionState, Px4Mode, Severity
from uasnav.sim.follow_target import FollowTarget, TargetFix
from uasnav.sim.guidance import advance_carrot, braking_point_enu_m, landing_descent_m_s
from uasnav.sim.land_detector import LandDetector, LandEvent
from uasnav.sim.manual_control import CENTRED, ManualFlight, StickInput, StickShaping
from uasnav.sim.mission_items import NAV_COMMANDS, MavCmd, MissionItem
from uasnav.sim.mission_progress import MAX_MISSION_ITEMS, MissionCheck, MissionProgress, check_mission
from uasnav.sim.mode_requirements import Estimates, Needs, can_run, describe, missing
from uasnav.sim.orbit import (
    DEFAULT_SPEED_M_S,
    MIN_RADIUS_M,
    ON_CIRCLE_TOLERANCE_M,
    Orbit,
    OrbitYaw,
    limited_speed_m_s,
    orbit_setpoint,
)
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.state import TrajectorySetpoint, VehicleState

logger = logging.getLogger(__name__)

Vec3 = tuple[float, float, float]
NAN = math.nan
NAN3: Vec3 = (NAN, NAN, NAN)

# Guidance.
CARROT_MAX_LEAD_M = 4.0
TAKEOFF_ALT_ACCEPT_M = 0.3
MISSION_MAX_INSTANT_ITEMS = 1000  # bound on "do" items consumed in one cycle
AUTO_YAW_MIN_DISTANCE_M = 2.0  # MPC_YAW_MODE: nearer than this, the heading is kept

# Global targets farther than this from the world origin are refused (a typo, not a flight).
MAX_TARGET_DISTANCE_M = 50_000.0
MAX_TARGET_HEIGHT_M = 10_000.0


@dataclass(frozen=True)
class OffboardSetpoint:
    """A client setpoint already in the simulator's frames (the endpoint converts from NED/FRD).

    NaN components are not controlled. ``velocity_heading_flu_m_s`` (body-frame velocity, as
    ``MAV_FRAME_BODY_NED``) is rotated by the heading when used; it replaces the ENU velocity.
    An attitude or body-rate setpoint (``SET_ATTITUDE_TARGET``) comes with a thrust fraction and
    replaces the rest.
    """

    position_enu_m: Vec3 = NAN3
    velocity_enu_m_s: Vec3 = NAN3
    acceleration_enu_m_s2: Vec3 = NAN3
    velocity_heading_flu_m_s: Vec3 | None = None
    yaw_enu_rad: float = NAN
    yaw_rate_enu_rad_s: float = NAN
    attitude_enu_flu_wxyz: tuple[float, float, float, float] | None = None
    body_rate_flu_rad_s: Vec3 | None = None
    thrust_fraction: float = NAN

    @property
    def has_horizontal_position(self) -> bool:
        return math.isfinite(self.position_enu_m[0]) or math.isfinite(self.position_enu_m[1])


@dataclass(frozen=True)
class CommandOutcome:
    result: CommandResult
    text: str = ""
    #: the text was already sent as a STATUSTEXT (refusals are always told: the endpoint tells the rest)
    said: bool = False

    @property
    def accepted(self) -> bool:
        return self.result is CommandResult.ACCEPTED


ACCEPTED = CommandOutcome(CommandResult.ACCEPTED)


@dataclass(frozen=True)
class StatusText:
    severity: Severity
    text: str


@dataclass(frozen=True)
class MissionItemReached:
    seq: int


@dataclass(frozen=True)
class MissionCurrentChanged:
    seq: int


CommanderEvent = StatusText | MissionItemReached | MissionCurrentChanged


class _RtlPhase(Enum):
    CLIMB = "climb"
    RETURN = "return"
    LOITER = "loiter"
    LAND = "land"


@dataclass
class _Goal:
    """Where an auto mode is flying: ENU target, optional yaw, speed."""

    position_enu_m: Vec3
    yaw_enu_rad: float = NAN
    speed_m_s: float = NAN


@dataclass(frozen=True)
class CommanderStatus:
    """What telemetry reports about the commander (a snapshot)."""

    armed: bool
    mode: Px4Mode
    landed_state: LandedState
    failsafe: str | None
    home_enu_m: Vec3
    mission_current: int
    mission_count: int
    mission_state: MissionState
    gps_enabled: bool
    #: the receiver has a fix (False without GPS, or with GPS failed by failure injection)
    gps_fix: bool = True
    #: the estimator has a global position (GPS, or dead reckoning for a while after losing it)
    global_position_valid: bool = True
    #: the orbit being flown in Orbit mode
    orbit: Orbit | None = None


class Commander:
    """PX4-like mode machine producing trajectory setpoints; see the module docstring.

    ``georef`` is the geodetic origin of the ENU frame (lat/lon commands are converted through
    it); ``initial_state`` gives the pre-arm home. ``gps_enabled=False`` models a GPS-denied
    vehicle with flow-aided velocity: it still holds and flies velocity setpoints but rejects
    anything that needs a horizontal position.
    """

    def __init__(
        self,
        params: ParamStore,
        georef: GeoReference,
        initial_state: VehicleState,
        *,
        gps_enabled: bool = True,
    ) -> None:
        self.params = params
        self.georef = georef
        self.gps_enabled = gps_enabled
        self.failures = InjectedFailures()
        self.calibrations = Calibrations(params)
        self.armed = False
        self.mode = Px4Mode.AUTO_LOITER
        self.land_detector = LandDetector(landed=True)
        self.failsafe: str | None = None
        self._state = initial_state
        self._time_s = initial_state.time_s
        self._link_time_s = 0.0
        self.home_enu_m: Vec3 = initial_state.position_enu_m
        self._events: deque[CommanderEvent] = deque(maxlen=256)
        self._carrot: Vec3 = initial_state.position_enu_m
        self._carrot_velocity: Vec3 = (0.0, 0.0, 0.0)
        self._goal: _Goal | None = None
        self._hold_target: Vec3 = initial_state.position_enu_m
        self._takeoff_xy: tuple[float, ...] = initial_state.position_enu_m[:2]
        self._hold_yaw_enu_rad = self._yaw_enu(initial_state)
        self._takeoff_alt_m = 0.0
        self._takeoff_done = False  # at the take-off altitude, and Hold could not run: holding in Takeoff
        self._rtl_phase = _RtlPhase.CLIMB
        self._rtl_alt_m = 0.0
        self._rtl_loiter_until_s = NAN
        self._offboard: OffboardSetpoint | None = None
        self._offboard_time_s = -math.inf  # link time of the last accepted setpoint
        self._mission = MissionProgress()
        self._global_xy_cache: dict[tuple[int, int], tuple[float, float]] = {}
        self._arm_time_s = NAN
        self._took_off = False
        self._landed_since_s = NAN
        self._gcs_heartbeat_s = NAN
        self._failsafe_latches = FailsafeLatches()
        self._speed_override_m_s = NAN
        self._sticks: StickInput = CENTRED
        self._sticks_time_s = NAN  # link time of the last manual control input
        self._manual_lost_at_arming = True
        self._manual = ManualFlight(initial_state)
        self._orbit: Orbit | None = None
        self._orbit_turned_rad = 0.0
        self._orbit_last_angle_rad = NAN
        self._follow = FollowTarget()
        self._mode_before_hold: Px4Mode | None = None  # while a failsafe holds before acting
        #: told every STATUSTEXT as it is queued (the simulator logs them in its ULog)
        self.on_statustext: Callable[[int, str], None] | None = None

    # --- what the vehicle knows ---------------------------------------------------------------

    @property
    def global_position_valid(self) -> bool:
        """GPS on and a fix, or GPS failed less than ``EKF2_NOAID_TOUT`` ago (dead reckoning)."""
        if not self.gps_enabled:
            return False
        if not self.failures.gps_off:
            return True
        return self._time_s - self.failures.gps_off_since_s < self.params.get("EKF2_NOAID_TOUT") * 1e-6

    @property
    def manual_control_ok(self) -> bool:
        """Manual control input younger than ``COM_RC_LOSS_T`` (PX4's manual_control_signal_lost)."""
        return manual_control_present(self.params, self._failsafe_status())

    @property
    def estimates(self) -> Estimates:
        have_global = self.global_position_valid
        return Estimates(
            local_position=True,
            global_position=have_global,
            home_position=have_global,
            manual_control=self.manual_control_ok,
        )

    # --- read-only views --------------------------------------------------------------------

    @property
    def landed(self) -> bool:
        """The land detector's verdict."""
        return self.land_detector.landed

    @property
    def landed_state(self) -> LandedState:
        if self.landed:
            if self.armed and self.mode is Px4Mode.AUTO_TAKEOFF:
                return LandedState.TAKEOFF
            return LandedState.ON_GROUND
        if self.mode is Px4Mode.AUTO_TAKEOFF and not self._takeoff_done:
            return LandedState.TAKEOFF
        if self.mode is Px4Mode.AUTO_LAND or (
            self.mode is Px4Mode.AUTO_RTL and self._rtl_phase is _RtlPhase.LAND
        ):
            return LandedState.LANDING
        return LandedState.IN_AIR

    def status(self) -> CommanderStatus:
        return CommanderStatus(
            armed=self.armed,
            mode=self.mode,
            landed_state=self.landed_state,
            failsafe=self.failsafe,
            home_enu_m=self.home_enu_m,
            mission_current=self._mission.current,
            mission_count=len(self._mission.items),
            mission_state=self._mission.state,
            gps_enabled=self.gps_enabled,
            gps_fix=self.gps_enabled and not self.failures.gps_off,
            global_position_valid=self.global_position_valid,
            orbit=self._orbit if self.mode is Px4Mode.ORBIT else None,
        )

    @property
    def mission_items(self) -> list[MissionItem]:
        return list(self._mission.items)

    @property
    def home_amsl_m(self) -> float:
        return self.georef.altitude_m + self.home_enu_m[2]

    def drain_events(self) -> list[CommanderEvent]:
        events = list(self._events)
        self._events.clear()
        return events

    # --- helpers ----------------------------------------------------------------------------

    @staticmethod
    def _yaw_enu(state: VehicleState) -> float:
        return euler_rpy_from_quat_wxyz(state.quat_enu_flu_wxyz)[2]

    def _height_m(self, state: VehicleState) -> float:
        return state.position_enu_m[2] - self.home_enu_m[2]

    def _say(self, severity: Severity, text: str) -> None:
        self._events.append(StatusText(severity, text))
        if self.on_statustext is not None:
            self.on_statustext(int(severity), text)
        log = logger.warning if severity <= Severity.WARNING else logger.info
        log("%s", text)

    def notify(self, severity: Severity, text: str) -> None:
        """Queue a STATUSTEXT for the ground station (e.g. a refused parameter value)."""
        self._say(severity, text)

    def _reject(
        self, text: str, result: CommandResult = CommandResult.TEMPORARILY_REJECTED
    ) -> CommandOutcome:
        self._say(Severity.CRITICAL, text)
        return CommandOutcome(result, text, said=True)

    @staticmethod
    def _mode_label(mode: Px4Mode) -> str:
        return {
            Px4Mode.AUTO_LOITER: "Hold",
            Px4Mode.AUTO_RTL: "Return",
            Px4Mode.AUTO_MISSION: "Mission",
            Px4Mode.AUTO_TAKEOFF: "Takeoff",
            Px4Mode.AUTO_LAND: "Land",
            Px4Mode.POSCTL: "Position",
            Px4Mode.ALTCTL: "Altitude",
            Px4Mode.STABILIZED: "Stabilized",
            Px4Mode.MANUAL: "Manual",
            Px4Mode.ORBIT: "Orbit",
            Px4Mode.AUTO_FOLLOW_TARGET: "Follow target",
        }.get(mode, mode.name)

    def _cruise_m_s(self) -> float:
        speed = self._speed_override_m_s
        if not math.isfinite(speed) or speed <= 0:
            speed = self.params.get("MPC_XY_CRUISE")
        return min(speed, self.params.get("MPC_XY_VEL_MAX"))

    def _enu_from_global(self, latitude_deg: float, longitude_deg: float) -> tuple[float, float]:
        enu = self.georef.enu_from_geodetic(latitude_deg, longitude_deg, self.georef.altitude_m)
        return float(enu[0]), float(enu[1])

    def _global_target_ok(self, latitude_deg: float, longitude_deg: float) -> bool:
        """A finite, valid latitude/longitude within :data:`MAX_TARGET_DISTANCE_M` of the origin."""
        if not (-90.0 <= latitude_deg <= 90.0 and -180.0 <= longitude_deg <= 180.0):
            return False  # also False for NaN
        east, north = self._enu_from_global(latitude_deg, longitude_deg)
        return (
            math.isfinite(east) and math.isfinite(north) and math.hypot(east, north) <= MAX_TARGET_DISTANCE_M
        )

    def _enter(self, mode: Px4Mode) -> None:
        """Switch mode and run its entry action (no checks: callers decide admissibility)."""
        previous = self.mode
        self.mode = mode
        state = self._state
        position = state.position_enu_m
        self._carrot = position
        self._carrot_velocity = (0.0, 0.0, 0.0)
        self._goal = None  # reposition() sets its goal after entering Hold
        self._takeoff_done = False
        if mode is Px4Mode.AUTO_LOITER:
            decel = self.params.get("MPC_ACC_HOR_MAX")
            self._hold_target = braking_point_enu_m(position, state.velocity_enu_m_s, decel)
            self._hold_yaw_enu_rad = self._yaw_enu(state)
        elif mode.needs_manual_control:
            self._manual.reset(state)
        elif mode is Px4Mode.AUTO_FOLLOW_TARGET:
            fix = self._follow.fix
            self._follow.reset()
            if fix is not None:
                self._follow.observe(fix)
            self._hold_yaw_enu_rad = self._yaw_enu(state)
        elif mode is Px4Mode.AUTO_LAND:
            self._hold_target = position
            self._hold_yaw_enu_rad = self._yaw_enu(state)
        elif mode is Px4Mode.AUTO_RTL:
            self._rtl_phase = _RtlPhase.CLIMB
            self._rtl_alt_m = max(self._height_m(state), self.params.get("RTL_RETURN_ALT"))
            self._rtl_loiter_until_s = NAN
            self._hold_yaw_enu_rad = self._yaw_enu(state)
        elif mode is Px4Mode.AUTO_MISSION:
            self._mission.start(landed=self.landed)
        if previous is Px4Mode.AUTO_MISSION and mode is not Px4Mode.AUTO_MISSION:
            self._mission.pause()
        if mode is not Px4Mode.AUTO_LOITER:
            self._mode_before_hold = None
        if previous is not mode:
            logger.info("mode %s -> %s", previous.name, mode.name)

    # --- commands (each returns what COMMAND_ACK should say) ---------------------------------

    def arm(self, *, force: bool = False) -> CommandOutcome:
        if self.armed:
            return ACCEPTED
        if not force:
            if self.mode in (Px4Mode.AUTO_LAND, Px4Mode.AUTO_RTL, Px4Mode.AUTO_MISSION):
                return self._reject(f"Arming denied: not possible in {self.mode.name} mode, switch to Hold")
            if self.calibrations.running:
                return self._reject("Arming denied: calibration in progress")
            lacking = missing(self.mode, self.estimates)
            if lacking == Needs.MANUAL_CONTROL:
                return self._reject(
                    f"Arming denied: {self._mode_label(self.mode)} needs manual control input "
                    "(MANUAL_CONTROL, e.g. a joystick); none within COM_RC_LOSS_T"
                )
            if lacking:
                return self._reject(
                    f"Arming denied: {self._mode_label(self.mode)} needs {describe(lacking)} "
                    f"({self._why_no_global()}); arm in Takeoff (NAV_TAKEOFF first) or Offboard"
                )
            if self.mode is Px4Mode.OFFBOARD and not self._offboard_stream_ok():
                return self._reject("Arming denied: no offboard setpoint stream")
            if not self.landed:
                return self._reject("Arming denied: vehicle not landed")
            if self._state.battery_remaining < self.params.get("BAT_CRIT_THR"):
                return self._reject(f"Arming denied: battery critical ({self._state.battery_remaining:.0%})")
            if not self.gps_enabled and self.params.get_int("COM_ARM_WO_GPS") == 0:
                return self._reject("Arming denied: no GPS fix and COM_ARM_WO_GPS=0")
        self.armed = True
        self.failsafe = None
        self._arm_time_s = self._time_s
        self._took_off = not self.landed
        self._landed_since_s = NAN
        self.home_enu_m = self._state.position_enu_m
        self._failsafe_latches = FailsafeLatches()  # a new flight: every failsafe may act again
        # PX4: manual control absent at arming is optional until it first arrives.
        self._manual_lost_at_arming = not self.manual_control_ok
        if self._mission.state is MissionState.COMPLETE:
            self._set_mission_current(0)
            self._mission.state = MissionState.NOT_STARTED
        self._say(Severity.INFO, "Armed by external command")
        return ACCEPTED

    def disarm(self, *, force: bool = False) -> CommandOutcome:
        if not self.armed:
            return ACCEPTED
        if not self.landed and not force:
            return self._reject("Disarming denied: not landed")
        self._disarm("Disarmed by external command")
        return ACCEPTED

    def _disarm(self, text: str) -> None:
        self.armed = False
        self._offboard = None
        self._landed_since_s = NAN
        if self.mode in (Px4Mode.AUTO_LAND, Px4Mode.AUTO_RTL, Px4Mode.AUTO_TAKEOFF, Px4Mode.OFFBOARD):
            self._enter(Px4Mode.AUTO_LOITER)
        self._say(Severity.INFO, text)

    def takeoff(self, altitude_amsl_m: float = NAN) -> CommandOutcome:
        """``NAV_TAKEOFF``: param7 is AMSL (NaN: ``MIS_TAKEOFF_ALT``); never below ``MIS_TAKEOFF_ALT``.

        As PX4 (v1.14 on) it selects Takeoff mode, armed or not: a disarmed vehicle climbs once it
        is armed (the only way a GPS-denied one can arm outside Offboard, mode_requirements.py).
        """
        target = self.params.get("MIS_TAKEOFF_ALT")
        if math.isfinite(altitude_amsl_m):
            target = max(target, altitude_amsl_m - self.home_amsl_m)
            if target > MAX_TARGET_HEIGHT_M:
                return CommandOutcome(
                    CommandResult.DENIED, f"takeoff altitude {altitude_amsl_m} m AMSL out of reach"
                )
        self._takeoff_alt_m = target
        self._enter(Px4Mode.AUTO_TAKEOFF)
        self._hold_yaw_enu_rad = self._yaw_enu(self._state)
        self._takeoff_xy = self._state.position_enu_m[:2]
        return ACCEPTED

    def land(self) -> CommandOutcome:
        self._enter(Px4Mode.AUTO_LAND)
        return ACCEPTED

    def return_to_launch(self) -> CommandOutcome:
        return self.set_mode(Px4Mode.AUTO_RTL)

    def _why_no_global(self) -> str:
        if not self.gps_enabled:
            return "GPS off"
        if self.failures.gps_off:
            return "GPS failed"
        return "no estimate"

    def set_mode(self, mode: Px4Mode) -> CommandOutcome:
        """``DO_SET_MODE``; admissibility as PX4 judges it."""
        if mode is self.mode and mode is not Px4Mode.AUTO_MISSION:
            return ACCEPTED
        if mode is Px4Mode.ACRO:
            return self._reject("Switching to Acro denied: not simulated", CommandResult.UNSUPPORTED)
        if mode is Px4Mode.ORBIT:
            return self._reject(
                "Switching to Orbit denied: start an orbit with MAV_CMD_DO_ORBIT", CommandResult.UNSUPPORTED
            )
        if mode is Px4Mode.AUTO_READY:
            return self._reject("Switching to AUTO_READY denied", CommandResult.UNSUPPORTED)
        if mode is Px4Mode.OFFBOARD:
            if not self._offboard_stream_ok():
                return self._reject(
                    "Switching to Offboard denied: no offboard setpoint within COM_OF_LOSS_T "
                    f"({self.params.get('COM_OF_LOSS_T'):g} s)"
                )
        elif mode is Px4Mode.AUTO_MISSION and not self._mission.items:
            return self._reject("Switching to Mission denied: no valid mission")
        elif mode is Px4Mode.AUTO_TAKEOFF:
            return self.takeoff()
        lacking = missing(mode, self.estimates)
        if lacking and self.armed:  # PX4: any switch while disarmed; arming then checks the mode
            why = "COM_RC_IN_MODE 4" if self.params.get_int("COM_RC_IN_MODE") == 4 else "none received"
            reason = why if lacking == Needs.MANUAL_CONTROL else self._why_no_global()
            return self._reject(
                f"Switching to {self._mode_label(mode)} denied: it needs {describe(lacking)} ({reason})"
            )
        self.failsafe = None
        self._enter(mode)
        return ACCEPTED

    def reposition(
        self,
        latitude_deg: float,
        longitude_deg: float,
        altitude_amsl_m: float,
        *,
        yaw_ned_rad: float = NAN,
        speed_m_s: float = NAN,
        change_mode: bool = True,
    ) -> CommandOutcome:
        """``DO_REPOSITION``: fly to a global point, then hold (NaN keeps that component)."""
        if not self.global_position_valid:
            return self._reject(f"Reposition denied: no global position ({self._why_no_global()})")
        if not change_mode:
            return CommandOutcome(CommandResult.UNSUPPORTED, "DO_REPOSITION needs param2 bit 0 (change mode)")
        if not self.armed or self.landed:
            return self._reject("Reposition denied: vehicle not flying")
        here = self._state.position_enu_m
        east, north = here[0], here[1]
        if not (math.isnan(latitude_deg) and math.isnan(longitude_deg)):
            if not self._global_target_ok(latitude_deg, longitude_deg):
                return self._reject(
                    self._far_target_text("Reposition denied: target", latitude_deg, longitude_deg),
                    CommandResult.DENIED,
                )
            east, north = self._enu_from_global(latitude_deg, longitude_deg)
        up = here[2]
        if math.isfinite(altitude_amsl_m):
            up = self.home_enu_m[2] + (altitude_amsl_m - self.home_amsl_m)
        elif not math.isnan(altitude_amsl_m):
            return CommandOutcome(CommandResult.DENIED, f"reposition altitude {altitude_amsl_m} invalid")
        if abs(up - self.home_enu_m[2]) > MAX_TARGET_HEIGHT_M:
            return CommandOutcome(
                CommandResult.DENIED, f"reposition altitude {altitude_amsl_m} m is out of reach"
            )
        yaw = yaw_enu_from_ned(yaw_ned_rad) if math.isfinite(yaw_ned_rad) else NAN
        self.failsafe = None
        self._enter(Px4Mode.AUTO_LOITER)
        self._goal = _Goal((east, north, up), yaw, speed_m_s if speed_m_s > 0 else NAN)
        return ACCEPTED

    def change_speed(self, speed_m_s: float) -> CommandOutcome:
        """``DO_CHANGE_SPEED`` (ground speed; -1 or NaN restores cruise)."""
        self._speed_override_m_s = speed_m_s if math.isfinite(speed_m_s) and speed_m_s > 0 else NAN
        return ACCEPTED

    def set_home(
        self,
        *,
        use_current: bool,
        latitude_deg: float = NAN,
        longitude_deg: float = NAN,
        altitude_amsl_m: float = NAN,
    ) -> CommandOutcome:
        if use_current:
            self.home_enu_m = self._state.position_enu_m
            return ACCEPTED
        if not self.global_position_valid:
            return self._reject(f"Set home denied: no global position ({self._why_no_global()})")
        if not (
            self._global_target_ok(latitude_deg, longitude_deg)
            and math.isfinite(altitude_amsl_m)
            and abs(altitude_amsl_m - self.georef.altitude_m) <= MAX_TARGET_HEIGHT_M
        ):
            return CommandOutcome(
                CommandResult.DENIED, "DO_SET_HOME needs finite latitude, longitude and altitude"
            )
        east, north = self._enu_from_global(latitude_deg, longitude_deg)
        self.home_enu_m = (east, north, altitude_amsl_m - self.georef.altitude_m)
        return ACCEPTED

    # --- orbit, follow target, failure injection, calibration -------------------------------

    def orbit(
        self,
        *,
        radius_m: float,
        speed_m_s: float,
        yaw_behaviour: float,
        turns: float,
        latitude_deg: float,
        longitude_deg: float,
        altitude_amsl_m: float,
    ) -> CommandOutcome:
        """``MAV_CMD_DO_ORBIT`` (NaN keeps the current value or takes PX4's default; orbit.py)."""
        if not self.global_position_valid:
            return self._reject(f"Orbit denied: no global position ({self._why_no_global()})")
        if not self.armed or self.landed:
            return self._reject("Orbit denied: vehicle not flying")
        here = self._state.position_enu_m
        current = self._orbit if self.mode is Px4Mode.ORBIT else None
        if math.isnan(latitude_deg) and math.isnan(longitude_deg):
            center = current.center_enu_m if current is not None else (here[0], here[1])
        elif self._global_target_ok(latitude_deg, longitude_deg):
            center = self._enu_from_global(latitude_deg, longitude_deg)
        else:
            return self._reject(
                self._far_target_text("Orbit denied: centre", latitude_deg, longitude_deg),
                CommandResult.DENIED,
            )
        if math.isfinite(altitude_amsl_m):
            up = self.home_enu_m[2] + (altitude_amsl_m - self.home_amsl_m)
            if abs(up - self.home_enu_m[2]) > MAX_TARGET_HEIGHT_M:
                return self._reject(
                    f"Orbit denied: altitude {altitude_amsl_m} m is out of reach", CommandResult.DENIED
                )
        elif math.isnan(altitude_amsl_m):
            up = current.up_m if current is not None else here[2]
        else:
            return self._reject(f"Orbit denied: altitude {altitude_amsl_m} invalid", CommandResult.DENIED)
        radius_max = self.params.get("MC_ORBIT_RAD_MAX")
        if math.isfinite(radius_m) and radius_m != 0.0:
            radius, clockwise = abs(radius_m), radius_m > 0
        elif current is not None:
            radius, clockwise = current.radius_m, current.clockwise
        else:  # PX4: the vehicle's distance from the centre, at least the minimum
            radius, clockwise = max(MIN_RADIUS_M, math.hypot(here[0] - center[0], here[1] - center[1])), True
        if not MIN_RADIUS_M <= radius <= radius_max:
            return self._reject(
                f"Orbit denied: radius {radius:g} m outside [{MIN_RADIUS_M:g}, {radius_max:g}] m (MC_ORBIT_RAD_MAX)",
                CommandResult.DENIED,
            )
        if math.isfinite(speed_m_s) and speed_m_s != 0.0:
            speed = abs(speed_m_s)
        else:
            speed = current.speed_m_s if current is not None else DEFAULT_SPEED_M_S
        speed = limited_speed_m_s(
            speed, radius, self.params.get("MPC_ACC_HOR"), self.params.get("MPC_XY_VEL_MAX")
        )
        if math.isfinite(yaw_behaviour):
            try:
                yaw = OrbitYaw(round(yaw_behaviour))
            except ValueError:
                return self._reject(
                    f"Orbit denied: yaw behaviour {yaw_behaviour:g} unknown", CommandResult.DENIED
                )
        else:
            yaw = OrbitYaw(self.params.get_int("MC_ORBIT_YAW_MOD"))
        self._enter(Px4Mode.ORBIT)
        self.failsafe = None
        self._orbit = Orbit(
            center_enu_m=center,
            up_m=up,
            radius_m=radius,
            clockwise=clockwise,
            speed_m_s=speed,
            yaw=yaw,
            initial_yaw_enu_rad=self._yaw_enu(self._state),
            turns=turns if math.isfinite(turns) and turns > 0 else 0.0,
        )
        self._orbit_turned_rad = 0.0
        self._orbit_last_angle_rad = NAN
        return ACCEPTED

    def follow_target_fix(self, fix: TargetFix) -> None:
        """A ``FOLLOW_TARGET`` (already in ENU)."""
        self._follow.observe(fix)
        self._link_time_s = max(self._link_time_s, fix.link_time_s)

    def manual_control(self, sticks: StickInput, *, link_time_s: float) -> bool:
        """A ``MANUAL_CONTROL``; False (ignored) when ``COM_RC_IN_MODE`` takes no MAVLink sticks."""
        if self.params.get_int("COM_RC_IN_MODE") not in (1, 2, 3) or self.failures.rc_signal_off:
            return False
        self._sticks = sticks
        self._sticks_time_s = link_time_s
        self._link_time_s = max(self._link_time_s, link_time_s)
        return True

    def inject_failure(self, unit: int, failure: int, instance: int) -> CommandOutcome:
        """``MAV_CMD_INJECT_FAILURE`` (failure_injection.py); refused unless ``SYS_FAILURE_EN`` is 1."""
        if self.params.get_int("SYS_FAILURE_EN") != 1:
            return self._reject(
                "Failure injection denied: set SYS_FAILURE_EN to 1 first", CommandResult.DENIED
            )
        result = self.failures.inject(unit, failure, instance, time_s=self._time_s)
        if not result.supported:
            return self._reject(result.text, CommandResult.UNSUPPORTED)
        self._say(Severity.WARNING, result.text)
        return ACCEPTED

    @property
    def failed_motors(self) -> frozenset[int]:
        """Motors switched off by failure injection (0-based)."""
        return self.failures.motors_off

    def calibrate(self, kind: CalibrationKind | None, what: str) -> CommandOutcome:
        """``MAV_CMD_PREFLIGHT_CALIBRATION`` of ``kind`` (None: one this vehicle cannot run, named ``what``)."""
        if self.armed:
            return self._reject("[cal] calibration denied: vehicle armed")
        if self.calibrations.running:
            return self._reject("[cal] calibration denied: another calibration is running")
        if kind is None:
            return self._reject(
                f"[cal] calibration failed: {what}, not in simulation",
                CommandResult.DENIED,
            )
        self._say(Severity.INFO, self.calibrations.start(kind, self._time_s))
        return ACCEPTED

    # --- offboard -----------------------------------------------------------------------------

    def offboard_setpoint(self, setpoint: OffboardSetpoint, *, link_time_s: float) -> bool:
        """Take a client setpoint; False (and ignored) when the vehicle cannot use it."""
        if not self.global_position_valid and setpoint.has_horizontal_position:
            return False
        values = (
            *setpoint.position_enu_m,
            *setpoint.velocity_enu_m_s,
            *setpoint.acceleration_enu_m_s2,
            *(setpoint.velocity_heading_flu_m_s or ()),
            setpoint.yaw_enu_rad,
            setpoint.yaw_rate_enu_rad_s,
        )
        if any(math.isinf(v) for v in values):  # NaN means "not controlled"; infinity is garbage
            return False
        attitude = (*(setpoint.attitude_enu_flu_wxyz or ()), *(setpoint.body_rate_flu_rad_s or ()))
        if attitude and not (
            all(math.isfinite(v) for v in attitude) and 0.0 <= setpoint.thrust_fraction <= 1.0
        ):
            return False  # an attitude or rate setpoint needs every component and a thrust in [0, 1]
        self._offboard = setpoint
        self._offboard_time_s = link_time_s
        self._link_time_s = max(self._link_time_s, link_time_s)
        return True

    def _offboard_stream_ok(self) -> bool:
        # As PX4's offboardCheck: admitted while the last setpoint is younger than COM_OF_LOSS_T
        # (the same time-out as the offboard-loss failsafe), not on a tighter stream-rate test.
        return self._offboard is not None and self._link_time_s - self._offboard_time_s < self.params.get(
            "COM_OF_LOSS_T"
        )

    # --- link ---------------------------------------------------------------------------------

    def note_gcs_heartbeat(self, *, link_time_s: float) -> None:
        """A ground station or API client heartbeat arrived (data-link alive)."""
        self._gcs_heartbeat_s = link_time_s
        self._link_time_s = max(self._link_time_s, link_time_s)
        if self._failsafe_latches.link_lost:
            self._failsafe_latches = dataclasses.replace(self._failsafe_latches, link_lost=False)
            self._say(Severity.INFO, "Data link regained")

    # --- missions -----------------------------------------------------------------------------

    def set_mission(self, items: list[MissionItem]) -> int:
        """Store an uploaded mission; returns a MAV_MISSION_RESULT (MAV_MISSION_ACCEPTED: stored)."""
        check = check_mission(items, self._global_target_ok)
        if not check.accepted:
            self._say(Severity.CRITICAL, self._refusal_text(check, len(items)))
            return check.result
        if self.mode is Px4Mode.AUTO_MISSION and self.armed and not self.landed:
            self._enter(Px4Mode.AUTO_LOITER)
        self._mission = MissionProgress.uploaded(items)
        self._events.append(MissionCurrentChanged(0))
        return check.result

    def _refusal_text(self, check: MissionCheck, count: int) -> str:
        """The STATUSTEXT that says why an upload was refused."""
        item = check.item
        if item is None:
            return f"Mission rejected: {count} items, at most {MAX_MISSION_ITEMS}"
        if check.result == mavlink2.MAV_MISSION_UNSUPPORTED_FRAME:
            return f"Mission rejected: item {item.seq}: frame {item.frame} not supported"
        return self._far_item_text(item)

    def _far_item_text(self, item: MissionItem) -> str:
        """Why a waypoint was refused: where it is, and where this vehicle's world is."""
        return self._far_target_text(
            f"Mission rejected: item {item.seq}", item.latitude_deg, item.longitude_deg
        )

    def _far_target_text(self, what: str, lat: float, lon: float) -> str:
        """``what`` at ``lat, lon`` is invalid or too far from the world: say where, and how to fix it."""
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return f"{what}: invalid latitude/longitude {lat}, {lon}"
        from uasnav.sim.home import great_circle_m

        distance_km = great_circle_m(lat, lon, self.georef.latitude_deg, self.georef.longitude_deg) / 1000.0
        return (
            f"{what} ({lat:.6f}, {lon:.6f}) is {distance_km:.0f} km "
            f"from the vehicle's world at {self.georef.latitude_deg:.6f}, {self.georef.longitude_deg:.6f} "
            f"(at most {MAX_TARGET_DISTANCE_M / 1000:.0f} km; place the home with PX4_HOME_LAT/LON or --home)"
        )

    def clear_mission(self) -> None:
        self.set_mission([])

    def set_mission_current(self, seq: int) -> CommandOutcome:
        if not 0 <= seq < max(len(self._mission.items), 1):
            return CommandOutcome(CommandResult.DENIED, f"mission item {seq} does not exist")
        self._set_mission_current(seq)
        if self._mission.state is MissionState.COMPLETE:
            self._mission.state = MissionState.PAUSED
        return ACCEPTED

    def _set_mission_current(self, seq: int) -> None:
        self._mission.set_current(seq)
        self._events.append(MissionCurrentChanged(seq))

    def start_mission(self, first_seq: int | None = None) -> CommandOutcome:
        if first_seq is not None and self._mission.items:
            outcome = self.set_mission_current(first_seq)
            if not outcome.accepted:
                return outcome
        return self.set_mode(Px4Mode.AUTO_MISSION)

    # --- the control cycle --------------------------------------------------------------------

    def update(self, state: VehicleState, *, link_time_s: float) -> TrajectorySetpoint | None:
        """One commander/navigator cycle: returns the setpoint, or None when disarmed."""
        dt_s = max(state.time_s - self._time_s, 0.0)
        self._state = state
        self._time_s = state.time_s
        self._link_time_s = max(self._link_time_s, link_time_s)
        self._update_land_detector(state, dt_s)
        if self.manual_control_ok or not self.armed:
            self._manual_lost_at_arming = not self.manual_control_ok
        for text in self.calibrations.tick(state):
            self._say(Severity.CRITICAL if "failed" in text else Severity.INFO, text)
        if self.armed:
            self._check_auto_disarm()
        if self.armed:
            self._check_failsafes(state)
        if self.armed:
            self._check_mode_can_run()
        if not self.armed:
            return None
        if self.landed and not self._commands_climb():
            return None
        return self._setpoint(state, dt_s)

    def _update_land_detector(self, state: VehicleState, dt_s: float) -> None:
        event = self.land_detector.update(
            self._height_m(state), state.velocity_enu_m_s, state.on_ground, dt_s
        )
        if event is LandEvent.TOOK_OFF and self.armed:
            self._took_off = True
        elif event is LandEvent.LANDED:
            self._landed_since_s = self._time_s
            self._say(Severity.INFO, "Landing detected")

    def _commands_climb(self) -> bool:
        """Whether the active mode wants to leave the ground (otherwise the motors idle)."""
        if self.mode is Px4Mode.AUTO_TAKEOFF or self.mode is Px4Mode.OFFBOARD:
            return True
        if self.mode.needs_manual_control:  # PX4: the throttle stick above centre takes off
            return self.manual_control_ok and self._sticks.throttle > self.params.get("MPC_HOLD_DZ")
        return self.mode is Px4Mode.AUTO_MISSION and self._mission.state is MissionState.ACTIVE

    def _check_auto_disarm(self) -> None:
        if self.landed and self._took_off:
            delay = self.params.get("COM_DISARM_LAND")
            if math.isnan(self._landed_since_s):
                self._landed_since_s = self._time_s
            if delay > 0 and self._time_s - self._landed_since_s >= delay:
                self._disarm("Disarmed by auto-disarm on land")
        elif self.landed and not self._took_off and not self._commands_climb():
            delay = self.params.get("COM_DISARM_PRFLT")
            if delay > 0 and self._time_s - self._arm_time_s >= delay:
                self._disarm("Disarmed by auto preflight disarming")

    def _engage_failsafe(self, action: FailsafeAction, reason: str) -> None:
        """Engage a failsafe ``action`` (already resolved for this vehicle: see failsafes.py)."""
        previous = self.mode
        self.failsafe = reason
        self._say(Severity.CRITICAL, f"Failsafe activated: {reason}, {action.value}")
        if action is FailsafeAction.DISARM:
            self._disarm("Disarmed by failsafe")
        elif action.mode is not None:
            self._enter(action.mode)
            if (
                action is FailsafeAction.HOLD
                and self._failsafe_latches.manual_control_action_at_s is not None
            ):
                self._mode_before_hold = previous  # held before acting: the mode to go back to

    def _failsafe_status(self) -> FailsafeStatus:
        return FailsafeStatus(
            mode=self.mode,
            landed=self.landed,
            gps_enabled=self.global_position_valid,
            link_time_s=self._link_time_s,
            offboard_time_s=self._offboard_time_s,
            gcs_heartbeat_s=self._gcs_heartbeat_s,
            home_enu_m=self.home_enu_m,
            manual_control_time_s=self._sticks_time_s,
            manual_control_lost_at_arming=self._manual_lost_at_arming,
        )

    def _check_failsafes(self, state: VehicleState) -> None:
        check = check_failsafes(self.params, self._failsafe_status(), state, self._failsafe_latches)
        self._failsafe_latches = check.latches
        for decision in check.decisions:
            if isinstance(decision, FailsafeEngage):
                self._engage_failsafe(decision.action, decision.reason)
            elif isinstance(decision, FailsafeRegained):
                self._say(Severity.INFO, decision.text)
                back = self._mode_before_hold
                if back is not None and self.mode is Px4Mode.AUTO_LOITER and can_run(back, self.estimates):
                    self.failsafe = None
                    self._enter(back)
            else:
                self._say(Severity.WARNING, decision.text)

    def _check_mode_can_run(self) -> None:
        """PX4's mode fallback: a mode that can no longer run (a global position lost) is left."""
        mode = self.mode
        if mode is Px4Mode.OFFBOARD or can_run(mode, self.estimates):
            return
        lacking = missing(mode, self.estimates)
        if lacking == Needs.MANUAL_CONTROL:
            return  # the manual-control loss failsafe decides (failsafes.py)
        action = resolve_action(
            FailsafeAction.HOLD, gps_enabled=self.global_position_valid, landed=self.landed
        )
        self._engage_failsafe(action, f"no {describe(lacking).removeprefix('a ')} ({self._why_no_global()})")

    # --- setpoint generation ----------------------------------------------------------------

    def _carrot_to(self, state: VehicleState, target: Vec3, dt_s: float, speed_m_s: float = NAN) -> None:
        p = self.params
        speed = speed_m_s if math.isfinite(speed_m_s) and speed_m_s > 0 else self._cruise_m_s()
        step = advance_carrot(
            self._carrot,
            target,
            state.position_enu_m,
            speed_xy_m_s=min(speed, p.get("MPC_XY_VEL_MAX")),
            climb_m_s=p.get("MPC_Z_VEL_MAX_UP"),
            descent_m_s=p.get("MPC_Z_VEL_MAX_DN"),
            decel_m_s2=p.get("MPC_ACC_HOR_MAX") * 0.5,
            max_lead_m=CARROT_MAX_LEAD_M,
            dt_s=dt_s,
        )
        self._carrot, self._carrot_velocity = step.position_enu_m, step.velocity_enu_m_s

    def _carrot_setpoint(self, yaw_enu_rad: float) -> TrajectorySetpoint:
        return TrajectorySetpoint(
            position_enu_m=self._carrot, velocity_enu_m_s=self._carrot_velocity, yaw_enu_rad=yaw_enu_rad
        )

    @staticmethod
    def _distance(a: Vec3, b: Vec3) -> tuple[float, float]:
        """(horizontal, vertical) distance."""
        return math.hypot(a[0] - b[0], a[1] - b[1]), abs(a[2] - b[2])

    def _setpoint(self, state: VehicleState, dt_s: float) -> TrajectorySetpoint:
        mode = self.mode
        if mode is Px4Mode.OFFBOARD:
            return self._offboard_output(state)
        if mode is Px4Mode.AUTO_TAKEOFF:
            return self._takeoff_output(state, dt_s)
        if mode is Px4Mode.AUTO_LAND:
            return self._land_output(state, self._hold_target[:2])
        if mode is Px4Mode.AUTO_RTL:
            return self._rtl_output(state, dt_s)
        if mode is Px4Mode.AUTO_MISSION:
            return self._mission_output(state, dt_s)
        if mode is Px4Mode.ORBIT:
            return self._orbit_output(state, dt_s)
        if mode is Px4Mode.AUTO_FOLLOW_TARGET:
            return self._follow.setpoint(
                self.params,
                state,
                home_up_m=self.home_enu_m[2],
                link_time_s=self._link_time_s,
                dt_s=dt_s,
                yaw_enu_rad=self._hold_yaw_enu_rad,
            )
        if mode.needs_manual_control:
            sticks = self._sticks if self.manual_control_ok else CENTRED
            return self._manual.setpoint(mode, sticks, state, StickShaping.from_params(self.params), dt_s)
        if mode is Px4Mode.AUTO_LOITER and self._goal is not None:
            goal = self._goal
            self._carrot_to(state, goal.position_enu_m, dt_s, goal.speed_m_s)
            yaw = goal.yaw_enu_rad
            if not math.isfinite(yaw):
                yaw = self._auto_yaw(state, goal.position_enu_m)
            return self._carrot_setpoint(yaw)
        # Hold: hold the braking point.
        self._carrot_to(state, self._hold_target, dt_s)
        return self._carrot_setpoint(self._hold_yaw_enu_rad)

    def _auto_yaw(self, state: VehicleState, target_enu_m: Vec3) -> float:
        """The heading of ``MPC_YAW_MODE`` flying to ``target_enu_m`` (PX4's default 0: face it).

        Within :data:`AUTO_YAW_MIN_DISTANCE_M` of where it should point from, the heading is kept
        (PX4 locks the yaw near a waypoint rather than spin over it).
        """
        pos, home = state.position_enu_m, self.home_enu_m
        mode = self.params.get_int("MPC_YAW_MODE")
        if mode == 1:
            vector = (home[0] - pos[0], home[1] - pos[1])
        elif mode == 2:
            vector = (pos[0] - home[0], pos[1] - home[1])
        elif mode == 3:
            vector = (self._carrot_velocity[0], self._carrot_velocity[1])
        else:  # 0 (and 4, which also turns first): towards the waypoint
            vector = (target_enu_m[0] - pos[0], target_enu_m[1] - pos[1])
        reach = 0.3 if mode == 3 else AUTO_YAW_MIN_DISTANCE_M
        if math.hypot(*vector) > reach:
            self._hold_yaw_enu_rad = math.atan2(vector[1], vector[0])
        return self._hold_yaw_enu_rad

    def _orbit_output(self, state: VehicleState, dt_s: float) -> TrajectorySetpoint:
        orbit = self._orbit
        if orbit is None:  # cannot happen: Orbit is entered through orbit() only
            self._enter(Px4Mode.AUTO_LOITER)
            return self._setpoint(state, dt_s)
        pos = state.position_enu_m
        if orbit.distance_from_circle_m(pos[0], pos[1]) > ON_CIRCLE_TOLERANCE_M:
            # Off the circle: fly to its nearest point first (PX4's approach), facing the centre.
            x, y = orbit.nearest_point_enu_m(pos[0], pos[1])
            self._carrot_to(state, (x, y, orbit.up_m), dt_s)
            self._orbit_last_angle_rad = NAN
            yaw = math.atan2(orbit.center_enu_m[1] - pos[1], orbit.center_enu_m[0] - pos[0])
            return self._carrot_setpoint(
                yaw if orbit.yaw is OrbitYaw.FRONT_TO_CENTER else self._hold_yaw_enu_rad
            )
        angle = orbit.angle_rad(pos[0], pos[1])
        if math.isfinite(self._orbit_last_angle_rad):
            self._orbit_turned_rad += abs(math.remainder(angle - self._orbit_last_angle_rad, 2.0 * math.pi))
        self._orbit_last_angle_rad = angle
        if orbit.turns > 0 and self._orbit_turned_rad >= orbit.turns * 2.0 * math.pi:
            self._say(Severity.INFO, f"Orbit finished after {orbit.turns:g} turns, holding")
            self._enter(Px4Mode.AUTO_LOITER)
            return self._setpoint(state, dt_s)
        setpoint = orbit_setpoint(orbit, pos, self._yaw_enu(state))
        self._carrot = setpoint.position_enu_m
        self._carrot_velocity = setpoint.velocity_enu_m_s
        return setpoint

    def _offboard_output(self, state: VehicleState) -> TrajectorySetpoint:
        sp = self._offboard
        if sp is None:  # cannot happen while admitted; hold in place rather than fail
            return TrajectorySetpoint(position_enu_m=state.position_enu_m, yaw_enu_rad=self._yaw_enu(state))
        if sp.attitude_enu_flu_wxyz is not None or sp.body_rate_flu_rad_s is not None:
            self._hold_yaw_enu_rad = self._yaw_enu(state)
            return TrajectorySetpoint(
                attitude_enu_flu_wxyz=sp.attitude_enu_flu_wxyz,
                body_rate_flu_rad_s=sp.body_rate_flu_rad_s,
                thrust_fraction=sp.thrust_fraction,
            )
        velocity = sp.velocity_enu_m_s
        if sp.velocity_heading_flu_m_s is not None:
            v = enu_from_heading_flu(sp.velocity_heading_flu_m_s, self._yaw_enu(state))
            velocity = (float(v[0]), float(v[1]), float(v[2]))
        velocity = self._limit_velocity(velocity)
        yaw = sp.yaw_enu_rad
        if not math.isfinite(yaw) and not math.isfinite(sp.yaw_rate_enu_rad_s):
            yaw = self._hold_yaw_enu_rad
        else:
            self._hold_yaw_enu_rad = self._yaw_enu(state)
        return TrajectorySetpoint(
            position_enu_m=sp.position_enu_m,
            velocity_enu_m_s=velocity,
            acceleration_enu_m_s2=sp.acceleration_enu_m_s2,
            yaw_enu_rad=yaw,
            yaw_rate_rad_s=sp.yaw_rate_enu_rad_s,
        )

    def _limit_velocity(self, velocity: Vec3) -> Vec3:
        vx, vy, vz = velocity
        p = self.params
        if math.isfinite(vx) and math.isfinite(vy):
            speed = math.hypot(vx, vy)
            vmax = p.get("MPC_XY_VEL_MAX")
            if speed > vmax:
                vx, vy = vx * vmax / speed, vy * vmax / speed
        if math.isfinite(vz):
            vz = min(max(vz, -p.get("MPC_Z_VEL_MAX_DN")), p.get("MPC_Z_VEL_MAX_UP"))
        return (vx, vy, vz)

    def _takeoff_output(self, state: VehicleState, dt_s: float) -> TrajectorySetpoint:
        x, y = self._takeoff_xy
        target = (x, y, self.home_enu_m[2] + self._takeoff_alt_m)
        speed_up = self.params.get("MPC_TKO_SPEED")
        z_err = target[2] - state.position_enu_m[2]
        if self._takeoff_done:
            self._carrot_to(state, self._hold_target, dt_s)
            return self._carrot_setpoint(self._hold_yaw_enu_rad)
        if not self.landed and abs(z_err) < TAKEOFF_ALT_ACCEPT_M:
            self._say(Severity.INFO, "Takeoff complete, holding")
            if can_run(Px4Mode.AUTO_LOITER, self.estimates):
                self._enter(Px4Mode.AUTO_LOITER)
            else:
                # PX4 switches to Hold only where Hold can run; otherwise the navigator keeps
                # holding the take-off point in Takeoff mode (landed state: in air).
                self._takeoff_done = True
                self._carrot, self._carrot_velocity = state.position_enu_m, (0.0, 0.0, 0.0)
            self._hold_target = target
            return self._setpoint(state, dt_s)
        vz = math.copysign(min(speed_up, math.sqrt(2.0 * 1.0 * abs(z_err))), z_err)
        return TrajectorySetpoint(
            position_enu_m=(x, y, NAN), velocity_enu_m_s=(0.0, 0.0, vz), yaw_enu_rad=self._hold_yaw_enu_rad
        )

    def _land_output(self, state: VehicleState, xy: tuple[float, ...]) -> TrajectorySetpoint:
        p = self.params
        descent = landing_descent_m_s(
            self._height_m(state),
            max_descent_m_s=p.get("MPC_Z_VEL_MAX_DN"),
            land_speed_m_s=p.get("MPC_LAND_SPEED"),
            alt1_m=p.get("MPC_LAND_ALT1"),
            alt2_m=p.get("MPC_LAND_ALT2"),
        )
        return TrajectorySetpoint(
            position_enu_m=(xy[0], xy[1], NAN),
            velocity_enu_m_s=(0.0, 0.0, -descent),
            yaw_enu_rad=self._hold_yaw_enu_rad,
        )

    def _rtl_output(self, state: VehicleState, dt_s: float) -> TrajectorySetpoint:
        home = self.home_enu_m
        pos = state.position_enu_m
        rtl_z = home[2] + self._rtl_alt_m
        accept = self.params.get("NAV_ACC_RAD")
        if self._rtl_phase is _RtlPhase.CLIMB:
            near_home = math.hypot(pos[0] - home[0], pos[1] - home[1]) < accept
            if near_home or pos[2] >= rtl_z - self.params.get("NAV_MC_ALT_RAD"):
                self._rtl_phase = _RtlPhase.RETURN
                self._carrot = pos
            else:
                self._carrot_to(state, (self._carrot[0], self._carrot[1], rtl_z), dt_s)
                return self._carrot_setpoint(self._hold_yaw_enu_rad)
        if self._rtl_phase is _RtlPhase.RETURN:
            # Return at the return altitude, or higher if already higher (PX4 never descends first).
            target = (home[0], home[1], max(rtl_z, self._carrot[2]))
            self._carrot_to(state, target, dt_s)
            horizontal, _ = self._distance(pos, target)
            if horizontal < accept and math.hypot(*self._carrot_velocity[:2]) < 1e-3:
                self._rtl_phase = _RtlPhase.LOITER
                delay = self.params.get("RTL_LAND_DELAY")
                self._rtl_loiter_until_s = self._time_s + max(delay, 0.0)
            return self._carrot_setpoint(self._auto_yaw(state, target))
        if self._rtl_phase is _RtlPhase.LOITER:
            if self._time_s >= self._rtl_loiter_until_s:
                self._rtl_phase = _RtlPhase.LAND
            else:
                self._carrot_to(state, (home[0], home[1], self._carrot[2]), dt_s)
                return self._carrot_setpoint(self._hold_yaw_enu_rad)
        return self._land_output(state, home[:2])

    # --- mission execution --------------------------------------------------------------------

    def _item_target(self, item: MissionItem, state: VehicleState) -> Vec3:
        pos = state.position_enu_m
        east, north = pos[0], pos[1]
        if item.has_position:
            # Cached: the geodetic conversion would otherwise run every control cycle.
            key = (item.x, item.y)
            cached = self._global_xy_cache.get(key)
            if cached is None:
                cached = self._enu_from_global(item.latitude_deg, item.longitude_deg)
                if len(self._global_xy_cache) > 4096:
                    self._global_xy_cache.clear()
                self._global_xy_cache[key] = cached
            east, north = cached
        height = item.altitude_above_home_m(self.home_amsl_m)
        up = self.home_enu_m[2] + height if math.isfinite(height) else pos[2]
        return (east, north, up)

    def _mission_reached(self, seq: int) -> None:
        self._events.append(MissionItemReached(seq))

    def _mission_advance(self) -> None:
        mission = self._mission
        self._mission_reached(mission.current)
        if mission.on_last_item:
            mission.state = MissionState.COMPLETE
            self._say(Severity.INFO, "Mission finished, loitering")
            self._enter(Px4Mode.AUTO_LOITER)
        else:
            self._set_mission_current(mission.current + 1)

    def _mission_output(self, state: VehicleState, dt_s: float) -> TrajectorySetpoint:
        mission = self._mission
        p = self.params
        if mission.takeoff_first:
            takeoff_height = p.get("MIS_TAKEOFF_ALT")
            item = mission.items[mission.current] if mission.current < len(mission.items) else None
            if item is not None and item.command == MavCmd.NAV_TAKEOFF:
                mission.takeoff_first = False
            elif self._height_m(state) < takeoff_height - TAKEOFF_ALT_ACCEPT_M:
                self._carrot_to(
                    state, (self._carrot[0], self._carrot[1], self.home_enu_m[2] + takeoff_height), dt_s
                )
                return self._carrot_setpoint(self._hold_yaw_enu_rad)
            else:
                mission.takeoff_first = False
        for _ in range(MISSION_MAX_INSTANT_ITEMS):
            if mission.state is not MissionState.ACTIVE or self.mode is not Px4Mode.AUTO_MISSION:
                return self._setpoint(state, dt_s)
            item = mission.items[mission.current]
            if item.command in NAV_COMMANDS:
                break
            if item.command == MavCmd.DO_CHANGE_SPEED and math.isfinite(item.param2) and item.param2 > 0:
                mission.speed_m_s = item.param2
            self._mission_advance()
        else:
            raise SimError(
                f"mission has more than {MISSION_MAX_INSTANT_ITEMS} consecutive non-navigation items"
            )
        command = item.command
        target = self._item_target(item, state)
        if math.isfinite(item.param4):
            yaw = yaw_enu_from_ned(math.radians(item.param4))
        elif item.command in (MavCmd.NAV_TAKEOFF, MavCmd.NAV_DELAY) or not item.has_position:
            yaw = self._hold_yaw_enu_rad
        else:
            yaw = self._auto_yaw(state, target)
        if command == MavCmd.NAV_RETURN_TO_LAUNCH:
            self._mission_reached(mission.current)
            mission.state = MissionState.COMPLETE
            self._enter(Px4Mode.AUTO_RTL)
            return self._setpoint(state, dt_s)
        if command == MavCmd.NAV_LAND:
            if self.landed:
                self._mission_reached(mission.current)
                mission.state = MissionState.COMPLETE
                self._enter(Px4Mode.AUTO_LAND)
                return self._setpoint(state, dt_s)
            horizontal, _ = self._distance(state.position_enu_m, (target[0], target[1], 0.0))
            if horizontal > p.get("NAV_ACC_RAD"):
                self._carrot_to(
                    state, (target[0], target[1], state.position_enu_m[2]), dt_s, mission.speed_m_s
                )
                return self._carrot_setpoint(yaw)
            return self._land_output(state, target[:2])
        if command == MavCmd.NAV_DELAY:
            if math.isnan(mission.hold_until_s):
                mission.hold_until_s = self._time_s + max(item.param1, 0.0)
            if self._time_s >= mission.hold_until_s:
                self._mission_advance()
            self._carrot_to(state, self._carrot, dt_s)
            return self._carrot_setpoint(self._hold_yaw_enu_rad)
        if command == MavCmd.NAV_TAKEOFF:
            target = (state.position_enu_m[0], state.position_enu_m[1], max(target[2], self.home_enu_m[2]))
            if self.landed or state.position_enu_m[2] < target[2] - TAKEOFF_ALT_ACCEPT_M:
                self._carrot_to(state, (self._carrot[0], self._carrot[1], target[2]), dt_s)
                return self._carrot_setpoint(self._hold_yaw_enu_rad)
            self._mission_advance()
            return self._carrot_setpoint(self._hold_yaw_enu_rad)
        # Waypoint and loiters: fly there (at the mission speed), then hold for param1.
        self._carrot_to(state, target, dt_s, mission.speed_m_s)
        if command == MavCmd.NAV_LOITER_UNLIM:
            return self._carrot_setpoint(yaw)
        accept_m = item.param2 if command == MavCmd.NAV_WAYPOINT and item.param2 > 0 else p.get("NAV_ACC_RAD")
        horizontal, vertical = self._distance(state.position_enu_m, target)
        if math.isnan(mission.hold_until_s):
            if horizontal <= accept_m and vertical <= p.get("NAV_MC_ALT_RAD"):
                hold_s = item.param1 if math.isfinite(item.param1) else 0.0
                mission.hold_until_s = self._time_s + max(hold_s, 0.0)
        elif self._time_s >= mission.hold_until_s:
            self._mission_advance()
        return self._carrot_setpoint(yaw)


__all__ = [
    "CommandOutcome",
    "Commander",
    "CommanderEvent",
    "CommanderStatus",
    "MissionCurrentChanged",
    "MissionItemReached",
    "OffboardSetpoint",
    "StatusText",
]
