"""The PX4-like commander: the commands that arm, switch modes, fly places and run missions.

:class:`Commander` is what the MAVLink endpoint (and the in-process ``SimVehicle``) call: each
command returns what ``COMMAND_ACK`` says (:class:`~uasnav.sim.commander_records.CommandOutcome`),
and every refusal is told as a STATUSTEXT, as PX4's commander does. The state it drives, the
control cycle and the failsafes are :class:`~uasnav.sim.mode_machine.ModeMachine`'s:

* **Modes** (:class:`~uasnav.sim.flight_modes.Px4Mode`): take-off (climb to ``MIS_TAKEOFF_ALT``,
  then Hold), Hold (brake, then hold position), go-to (``DO_REPOSITION``: fly there, then Hold),
  the stick modes, Offboard (admitted only while setpoints stream), Mission, Orbit
  (``DO_ORBIT``), Follow target, Land (then auto-disarm after ``COM_DISARM_LAND``), Return.
* **Rejections as PX4:** the pre-arm checks (``arming_checks.py``), disarm in the air without
  force, Offboard without a setpoint stream, position-based commands without a global position
  (``position_commands.py`` resolves them, ``global_targets.py`` explains far targets), the mode
  requirements of PX4's commander (``mode_requirements.py``): an armed switch to a mode that
  cannot run is refused; take-off selects Takeoff mode armed or not (arming then climbs).
* **Failure injection and calibration** (``failure_injection.py``, ``calibration.py``).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.errors import SimError
from uasnav.frames import yaw_enu_from_ned
from uasnav.sim.auto_guidance import Goal
from uasnav.sim.calibration import CalibrationKind
from uasnav.sim.commander_records import (
    ACCEPTED,
    CommanderEvent,
    CommanderStatus,
    CommandOutcome,
    MissionCurrentChanged,
    MissionItemReached,
    OffboardSetpoint,
    StatusText,
)
from uasnav.sim.flight_modes import CommandResult, MissionState, Px4Mode, Severity
from uasnav.sim.flight_tasks import yaw_enu_rad
from uasnav.sim.geofence import fence_from_items
from uasnav.sim.global_targets import MAX_TARGET_DISTANCE_M, MAX_TARGET_HEIGHT_M
from uasnav.sim.mission_items import MissionItem
from uasnav.sim.mode_machine import ModeMachine
from uasnav.sim.mode_requirements import Needs, describe, missing
from uasnav.sim.position_commands import Refused, Whereabouts, resolve_home, resolve_orbit, resolve_reposition

NAN = math.nan


class Commander(ModeMachine):
    """The commands of a PX4-like vehicle over :class:`ModeMachine`; see the module docstring.

    ``Commander(params, georef, initial_state, gps_enabled=...)``: ``georef`` is the geodetic
    origin of the ENU frame (lat/lon commands are converted through it); ``initial_state`` gives
    the pre-arm home. ``gps_enabled=False`` models a GPS-denied vehicle with flow-aided velocity:
    it still holds and flies velocity setpoints but rejects anything that needs a horizontal
    position.
    """

    # --- mode commands ----------------------------------------------------------------------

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
        self._enter(Px4Mode.AUTO_TAKEOFF)
        self._tasks.start_takeoff(target, self._state)
        return ACCEPTED

    def land(self) -> CommandOutcome:
        self._enter(Px4Mode.AUTO_LAND)
        return ACCEPTED

    def return_to_launch(self) -> CommandOutcome:
        return self.set_mode(Px4Mode.AUTO_RTL)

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
            if not self._offboard.alive(self.params, self._link_time_s):
                return self._reject(
                    "Switching to Offboard denied: no offboard setpoint within COM_OF_LOSS_T "
                    f"({self.params.get('COM_OF_LOSS_T'):g} s)"
                )
        elif mode is Px4Mode.AUTO_MISSION and not self._tasks.mission.progress.items:
            return self._reject("Switching to Mission denied: no valid mission")
        elif mode is Px4Mode.AUTO_TAKEOFF:
            return self.takeoff()
        lacking = missing(mode, self.estimates)
        if lacking and self.armed:  # PX4: any switch while disarmed; arming then checks the mode
            why = "COM_RC_IN_MODE 4" if self.params.get_int("COM_RC_IN_MODE") == 4 else "none received"
            reason = why if lacking == Needs.MANUAL_CONTROL else self._why_no_global()
            return self._reject(f"Switching to {mode.label} denied: it needs {describe(lacking)} ({reason})")
        self.failsafe = None
        self._enter(mode)
        return ACCEPTED

    # --- position commands ------------------------------------------------------------------

    def _whereabouts(self) -> Whereabouts:
        return Whereabouts(self._state.position_enu_m, self.home_enu_m, self.home_amsl_m)

    def _refused(self, refused: Refused) -> CommandOutcome:
        if refused.tell:
            return self._reject(refused.text, refused.result)
        return CommandOutcome(refused.result, refused.text)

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
        target = resolve_reposition(
            self._targets, self._whereabouts(), latitude_deg, longitude_deg, altitude_amsl_m
        )
        if isinstance(target, Refused):
            return self._refused(target)
        yaw = yaw_enu_from_ned(yaw_ned_rad) if math.isfinite(yaw_ned_rad) else NAN
        self.failsafe = None
        self._enter(Px4Mode.AUTO_LOITER)
        self._tasks.guidance.goal = Goal(target, yaw, speed_m_s if speed_m_s > 0 else NAN)
        return ACCEPTED

    def change_speed(self, speed_m_s: float) -> CommandOutcome:
        """``DO_CHANGE_SPEED`` (ground speed; -1 or NaN restores cruise)."""
        override = speed_m_s if math.isfinite(speed_m_s) and speed_m_s > 0 else NAN
        self._tasks.guidance.speed_override_m_s = override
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
        home = resolve_home(self._targets, latitude_deg, longitude_deg, altitude_amsl_m)
        if isinstance(home, Refused):
            return self._refused(home)
        self.home_enu_m = home
        return ACCEPTED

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
        orbit = resolve_orbit(
            self.params,
            self._targets,
            self._whereabouts(),
            current=self._tasks.orbit,
            yaw_enu_rad=yaw_enu_rad(self._state),
            radius_m=radius_m,
            speed_m_s=speed_m_s,
            yaw_behaviour=yaw_behaviour,
            turns=turns,
            latitude_deg=latitude_deg,
            longitude_deg=longitude_deg,
            altitude_amsl_m=altitude_amsl_m,
        )
        if isinstance(orbit, Refused):
            return self._refused(orbit)
        self._enter(Px4Mode.ORBIT)
        self.failsafe = None
        self._tasks.start_orbit(orbit)
        return ACCEPTED

    # --- failure injection, calibration -----------------------------------------------------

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

    def calibrate(self, kind: CalibrationKind | None, what: str) -> CommandOutcome:
        """``MAV_CMD_PREFLIGHT_CALIBRATION`` of ``kind`` (None: one this vehicle cannot run, named ``what``)."""
        if self.armed:
            return self._reject("[cal] calibration denied: vehicle armed")
        if self.calibrations.running:
            return self._reject("[cal] calibration denied: another calibration is running")
        if kind is None:
            return self._reject(f"[cal] calibration failed: {what}, not in simulation", CommandResult.DENIED)
        self._say(Severity.INFO, self.calibrations.start(kind, self._time_s))
        return ACCEPTED

    # --- missions ---------------------------------------------------------------------------

    def set_mission(self, items: list[MissionItem]) -> int:
        """Store an uploaded mission; returns a MAV_MISSION_RESULT (MAV_MISSION_ACCEPTED: stored)."""
        mission = self._tasks.mission
        check = mission.check(items)
        if not check.accepted:
            self._say(Severity.CRITICAL, mission.refusal_text(check, len(items)))
            return check.result
        if self.mode is Px4Mode.AUTO_MISSION and self.armed and not self.landed:
            self._enter(Px4Mode.AUTO_LOITER)
        mission.replace(items)
        return check.result

    def clear_mission(self) -> None:
        self.set_mission([])

    def set_fence(self, items: list[MissionItem]) -> int:
        """Store an uploaded fence list (polygons, circles); a MAV_MISSION_RESULT, as PX4 answers it.

        From now on a breach in flight (outside every inclusion zone, or inside an exclusion
        zone) is ``GF_ACTION``'s, as a breach of ``GF_MAX_HOR_DIST`` is.
        """
        try:
            fence = fence_from_items(items, self.georef)
        except SimError as error:
            self._say(Severity.CRITICAL, f"Geofence upload rejected: {error}")
            return int(mavlink2.MAV_MISSION_ERROR)
        self._fence = fence
        return int(mavlink2.MAV_MISSION_ACCEPTED)

    def set_mission_current(self, seq: int) -> CommandOutcome:
        mission = self._tasks.mission
        if not 0 <= seq < max(len(mission.progress.items), 1):
            return CommandOutcome(CommandResult.DENIED, f"mission item {seq} does not exist")
        mission.set_current(seq)
        if mission.progress.state is MissionState.COMPLETE:
            mission.progress.state = MissionState.PAUSED
        return ACCEPTED

    def start_mission(self, first_seq: int | None = None) -> CommandOutcome:
        if first_seq is not None and self._tasks.mission.progress.items:
            outcome = self.set_mission_current(first_seq)
            if not outcome.accepted:
                return outcome
        return self.set_mode(Px4Mode.AUTO_MISSION)


__all__ = [
    "ACCEPTED",
    "MAX_TARGET_DISTANCE_M",
    "CommandOutcome",
    "Commander",
    "CommanderEvent",
    "CommanderStatus",
    "MissionCurrentChanged",
    "MissionItemReached",
    "OffboardSetpoint",
    "StatusText",
]
