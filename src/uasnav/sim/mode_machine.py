"""PX4's commander core: arming, the mode machine, the control cycle and the failsafes.

:class:`ModeMachine` holds what PX4's commander knows (armed, the mode, home, the land
detector's verdict, the inputs' ages: offboard setpoints, sticks, ground-station heartbeats)
and runs one control cycle per physics step (:meth:`ModeMachine.update`): the land detector,
auto-disarm (``arming_checks.py``), the failsafes (decided by the pure
:func:`~uasnav.sim.failsafes.check_failsafes`: offboard, data-link and manual-control loss,
geofence, battery; applied here), PX4's mode fallback when a mode can no longer run (a global
position lost), and the setpoint of the mode (:class:`~uasnav.sim.flight_tasks.FlightTasks`,
PX4's navigator and flight tasks). Mode changes go through :meth:`ModeMachine._enter` (no
checks: the callers decide); the commands that request them, with PX4's admission rules, are
:class:`~uasnav.sim.commander.Commander`'s.

Two clocks: guidance runs on simulation time (``VehicleState.time_s``); the timeouts that
judge the *link* (offboard loss, data-link loss, manual control) run on ``link_time_s``, the
clock the MAVLink peers live in (wall time against real clients, simulation time in lockstep).
A speed factor must not make a 20 Hz MAVSDK setpoint stream look like a 2 Hz one.

Single-threaded by design: the simulator calls every method from its loop thread.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections import deque
from collections.abc import Callable

from uasnav.frames import GeoReference
from uasnav.sim.arming_checks import ArmingContext, arming_denial, auto_disarm_text
from uasnav.sim.calibration import Calibrations
from uasnav.sim.commander_records import (
    ACCEPTED,
    CommanderEvent,
    CommanderStatus,
    CommandOutcome,
    OffboardSetpoint,
    StatusText,
)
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
from uasnav.sim.flight_tasks import FlightTasks, TaskInputs
from uasnav.sim.follow_target import TargetFix
from uasnav.sim.geofence import NO_FENCE
from uasnav.sim.global_targets import GlobalTargets
from uasnav.sim.land_detector import LandDetector, LandEvent
from uasnav.sim.manual_control import CENTRED, StickInput
from uasnav.sim.mission_items import MissionItem
from uasnav.sim.mode_requirements import Estimates, Needs, can_run, describe, missing
from uasnav.sim.offboard_control import OffboardStream, setpoint_usable
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.state import TrajectorySetpoint, VehicleState

logger = logging.getLogger(__name__)

Vec3 = tuple[float, float, float]
NAN = math.nan


class ModeMachine:
    """PX4's commander core producing trajectory setpoints; see the module docstring.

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
        self._targets = GlobalTargets(georef)
        self._tasks = FlightTasks(
            params,
            self._targets,
            initial_state,
            request_mode=self._enter,
            say=self._say,
            emit=self._events.append,
        )
        self._offboard = OffboardStream()
        self._arm_time_s = NAN
        self._took_off = False
        self._landed_since_s = NAN
        self._gcs_heartbeat_s = NAN
        self._failsafe_latches = FailsafeLatches()
        self._fence = NO_FENCE  # an uploaded fence list (none: GF_MAX_HOR_DIST / GF_MAX_VER_DIST only)
        self._sticks: StickInput = CENTRED
        self._sticks_time_s = NAN  # link time of the last manual control input
        self._manual_lost_at_arming = True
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
        if self.mode is Px4Mode.AUTO_TAKEOFF and not self._tasks.takeoff.done:
            return LandedState.TAKEOFF
        if self.mode is Px4Mode.AUTO_LAND or (self.mode is Px4Mode.AUTO_RTL and self._tasks.rtl.landing):
            return LandedState.LANDING
        return LandedState.IN_AIR

    def status(self) -> CommanderStatus:
        progress = self._tasks.mission.progress
        return CommanderStatus(
            armed=self.armed,
            mode=self.mode,
            landed_state=self.landed_state,
            failsafe=self.failsafe,
            home_enu_m=self.home_enu_m,
            mission_current=progress.current,
            mission_count=len(progress.items),
            mission_state=progress.state,
            gps_enabled=self.gps_enabled,
            gps_fix=self.gps_enabled and not self.failures.gps_off,
            global_position_valid=self.global_position_valid,
            orbit=self._tasks.orbit,
        )

    @property
    def mission_items(self) -> list[MissionItem]:
        return list(self._tasks.mission.progress.items)

    @property
    def home_amsl_m(self) -> float:
        return self.georef.altitude_m + self.home_enu_m[2]

    @property
    def failed_motors(self) -> frozenset[int]:
        """Motors switched off by failure injection (0-based)."""
        return self.failures.motors_off

    def drain_events(self) -> list[CommanderEvent]:
        events = list(self._events)
        self._events.clear()
        return events

    # --- telling, and switching modes -------------------------------------------------------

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

    def _why_no_global(self) -> str:
        if not self.gps_enabled:
            return "GPS off"
        if self.failures.gps_off:
            return "GPS failed"
        return "no estimate"

    def _enter(self, mode: Px4Mode) -> None:
        """Switch mode and run its entry action (no checks: callers decide admissibility)."""
        previous = self.mode
        self.mode = mode
        self._tasks.enter(
            mode, self._state, previous=previous, landed=self.landed, home_enu_m=self.home_enu_m
        )
        if mode is not Px4Mode.AUTO_LOITER:
            self._mode_before_hold = None
        if previous is not mode:
            logger.info("mode %s -> %s", previous.name, mode.name)

    # --- arming -----------------------------------------------------------------------------

    def arm(self, *, force: bool = False) -> CommandOutcome:
        if self.armed:
            return ACCEPTED
        if not force:
            context = ArmingContext(
                mode=self.mode,
                estimates=self.estimates,
                calibrating=self.calibrations.running,
                offboard_stream_ok=self._offboard.alive(self.params, self._link_time_s),
                landed=self.landed,
                battery_remaining=self._state.battery_remaining,
                gps_enabled=self.gps_enabled,
                no_global_reason=self._why_no_global(),
            )
            denial = arming_denial(self.params, context)
            if denial is not None:
                return self._reject(denial)
        self.armed = True
        self.failsafe = None
        self._arm_time_s = self._time_s
        self._took_off = not self.landed
        self._landed_since_s = NAN
        self.home_enu_m = self._state.position_enu_m
        self._failsafe_latches = FailsafeLatches()  # a new flight: every failsafe may act again
        # PX4: manual control absent at arming is optional until it first arrives.
        self._manual_lost_at_arming = not self.manual_control_ok
        mission = self._tasks.mission
        if mission.progress.state is MissionState.COMPLETE:
            mission.set_current(0)
            mission.progress.state = MissionState.NOT_STARTED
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
        self._offboard.setpoint = None
        self._landed_since_s = NAN
        if self.mode in (Px4Mode.AUTO_LAND, Px4Mode.AUTO_RTL, Px4Mode.AUTO_TAKEOFF, Px4Mode.OFFBOARD):
            self._enter(Px4Mode.AUTO_LOITER)
        self._say(Severity.INFO, text)

    # --- inputs: follow target, sticks, offboard setpoints, heartbeats ----------------------

    def follow_target_fix(self, fix: TargetFix) -> None:
        """A ``FOLLOW_TARGET`` (already in ENU)."""
        self._tasks.follow.observe(fix)
        self._link_time_s = max(self._link_time_s, fix.link_time_s)

    def manual_control(self, sticks: StickInput, *, link_time_s: float) -> bool:
        """A ``MANUAL_CONTROL``; False (ignored) when ``COM_RC_IN_MODE`` takes no MAVLink sticks."""
        if self.params.get_int("COM_RC_IN_MODE") not in (1, 2, 3) or self.failures.rc_signal_off:
            return False
        self._sticks = sticks
        self._sticks_time_s = link_time_s
        self._link_time_s = max(self._link_time_s, link_time_s)
        return True

    def offboard_setpoint(self, setpoint: OffboardSetpoint, *, link_time_s: float) -> bool:
        """Take a client setpoint; False (and ignored) when the vehicle cannot use it."""
        if not setpoint_usable(setpoint, global_position_valid=self.global_position_valid):
            return False
        self._offboard.take(setpoint, link_time_s)
        self._link_time_s = max(self._link_time_s, link_time_s)
        return True

    def note_gcs_heartbeat(self, *, link_time_s: float) -> None:
        """A ground station or API client heartbeat arrived (data-link alive)."""
        self._gcs_heartbeat_s = link_time_s
        self._link_time_s = max(self._link_time_s, link_time_s)
        if self._failsafe_latches.link_lost:
            self._failsafe_latches = dataclasses.replace(self._failsafe_latches, link_lost=False)
            self._say(Severity.INFO, "Data link regained")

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
        inputs = TaskInputs(
            home_enu_m=self.home_enu_m,
            home_amsl_m=self.home_amsl_m,
            landed=self.landed,
            time_s=self._time_s,
            link_time_s=self._link_time_s,
            estimates=self.estimates,
            sticks=self._sticks if self.manual_control_ok else CENTRED,
            offboard=self._offboard.setpoint,
        )
        return self._tasks.setpoint(state, dt_s, inputs)

    def _update_land_detector(self, state: VehicleState, dt_s: float) -> None:
        height_m = state.position_enu_m[2] - self.home_enu_m[2]
        event = self.land_detector.update(height_m, state.velocity_enu_m_s, state.on_ground, dt_s)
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
        return self.mode is Px4Mode.AUTO_MISSION and self._tasks.mission.progress.state is MissionState.ACTIVE

    def _check_auto_disarm(self) -> None:
        if not self.landed:
            return
        if self._took_off and math.isnan(self._landed_since_s):
            self._landed_since_s = self._time_s
        text = auto_disarm_text(
            self.params,
            took_off=self._took_off,
            wants_to_climb=self._commands_climb(),
            landed_for_s=self._time_s - self._landed_since_s,
            armed_for_s=self._time_s - self._arm_time_s,
        )
        if text is not None:
            self._disarm(text)

    # --- failsafes --------------------------------------------------------------------------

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
            offboard_time_s=self._offboard.time_s,
            gcs_heartbeat_s=self._gcs_heartbeat_s,
            home_enu_m=self.home_enu_m,
            manual_control_time_s=self._sticks_time_s,
            manual_control_lost_at_arming=self._manual_lost_at_arming,
            fence=self._fence,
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


__all__ = ["ModeMachine"]
