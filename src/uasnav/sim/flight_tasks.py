"""What each mode flies: PX4's navigator and flight tasks, one setpoint per control cycle.

The commander (``commander.py``) decides the mode; :class:`FlightTasks` runs the mode's entry
action (:meth:`FlightTasks.enter`) and gives its setpoint (:meth:`FlightTasks.setpoint`) from
the mode's own guidance: Takeoff (``auto_takeoff.py``), Hold and go-to and Land
(``auto_guidance.py``), Return (``return_to_launch.py``), Mission (``mission_execution.py``),
Offboard (``offboard_control.py``), Orbit (``orbit.py``), Follow target (``follow_target.py``)
and the stick modes (``manual_control.py``). Where a mode ends by itself (take-off complete,
the orbit's turns flown, the mission's last item), it asks the commander for the next mode
through ``request_mode`` and gives that mode's setpoint.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from uasnav.frames import euler_rpy_from_quat_wxyz
from uasnav.sim.auto_guidance import AutoGuidance
from uasnav.sim.auto_takeoff import Takeoff
from uasnav.sim.commander_records import CommanderEvent, OffboardSetpoint
from uasnav.sim.flight_modes import Px4Mode, Severity
from uasnav.sim.follow_target import FollowTarget
from uasnav.sim.global_targets import GlobalTargets
from uasnav.sim.guidance import braking_point_enu_m
from uasnav.sim.manual_control import ManualFlight, StickInput, StickShaping
from uasnav.sim.mission_execution import MissionRunner
from uasnav.sim.mode_requirements import Estimates, can_run
from uasnav.sim.offboard_control import offboard_output
from uasnav.sim.orbit import Orbit, OrbitFlight
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.return_to_launch import ReturnToLaunch
from uasnav.sim.state import TrajectorySetpoint, VehicleState

Vec3 = tuple[float, float, float]


def yaw_enu_rad(state: VehicleState) -> float:
    return euler_rpy_from_quat_wxyz(state.quat_enu_flu_wxyz)[2]


@dataclass(frozen=True)
class TaskInputs:
    """What the commander knows this cycle that the modes' setpoints read."""

    home_enu_m: Vec3
    home_amsl_m: float
    landed: bool
    time_s: float
    link_time_s: float
    estimates: Estimates
    #: the sticks (centred when manual control is lost)
    sticks: StickInput
    offboard: OffboardSetpoint | None


class FlightTasks:
    """Each mode's guidance state, its entry action and its setpoint; see the module docstring."""

    def __init__(
        self,
        params: ParamStore,
        targets: GlobalTargets,
        initial_state: VehicleState,
        *,
        request_mode: Callable[[Px4Mode], None],
        say: Callable[[Severity, str], None],
        emit: Callable[[CommanderEvent], None],
    ) -> None:
        position = initial_state.position_enu_m
        self.params = params
        self.mode = Px4Mode.AUTO_LOITER
        self.guidance = AutoGuidance(params, position, yaw_enu_rad(initial_state))
        self.takeoff = Takeoff(position[:2])
        self.rtl = ReturnToLaunch()
        self.mission = MissionRunner(self.guidance, targets, request_mode=request_mode, say=say, emit=emit)
        self.follow = FollowTarget()
        self.manual = ManualFlight(initial_state)
        self._orbit: OrbitFlight | None = None
        self._request_mode = request_mode
        self._say = say

    @property
    def orbit(self) -> Orbit | None:
        """The orbit being flown (None outside Orbit mode)."""
        return self._orbit.orbit if self._orbit is not None and self.mode is Px4Mode.ORBIT else None

    # --- entry actions ---------------------------------------------------------------------

    def enter(
        self, mode: Px4Mode, state: VehicleState, *, previous: Px4Mode, landed: bool, home_enu_m: Vec3
    ) -> None:
        """The entry action of ``mode`` (the commander has decided it may run)."""
        self.mode = mode
        guide = self.guidance
        position = state.position_enu_m
        guide.restart(position)
        self.takeoff.done = False
        if mode is Px4Mode.AUTO_LOITER:
            guide.hold_target = braking_point_enu_m(
                position, state.velocity_enu_m_s, self.params.get("MPC_ACC_HOR_MAX")
            )
            guide.hold_yaw_enu_rad = yaw_enu_rad(state)
        elif mode.needs_manual_control:
            self.manual.reset(state)
        elif mode is Px4Mode.AUTO_FOLLOW_TARGET:
            fix = self.follow.fix
            self.follow.reset()
            if fix is not None:
                self.follow.observe(fix)
            guide.hold_yaw_enu_rad = yaw_enu_rad(state)
        elif mode is Px4Mode.AUTO_LAND:
            guide.hold_target = position
            guide.hold_yaw_enu_rad = yaw_enu_rad(state)
        elif mode is Px4Mode.AUTO_RTL:
            self.rtl.start(position[2] - home_enu_m[2], self.params)
            guide.hold_yaw_enu_rad = yaw_enu_rad(state)
        elif mode is Px4Mode.AUTO_MISSION:
            self.mission.progress.start(landed=landed)
        if previous is Px4Mode.AUTO_MISSION and mode is not Px4Mode.AUTO_MISSION:
            self.mission.progress.pause()

    def start_takeoff(self, altitude_m: float, state: VehicleState) -> None:
        """Takeoff mode was entered for a climb to ``altitude_m`` above home over here."""
        self.takeoff = Takeoff(state.position_enu_m[:2], altitude_m)
        self.guidance.hold_yaw_enu_rad = yaw_enu_rad(state)

    def start_orbit(self, orbit: Orbit) -> None:
        """Orbit mode was entered for ``orbit``."""
        self._orbit = OrbitFlight(orbit)

    # --- setpoints -------------------------------------------------------------------------

    def setpoint(self, state: VehicleState, dt_s: float, inputs: TaskInputs) -> TrajectorySetpoint:
        """The active mode's setpoint of this cycle."""
        mode, guide, home = self.mode, self.guidance, inputs.home_enu_m
        if mode is Px4Mode.OFFBOARD:
            flown, guide.hold_yaw_enu_rad = offboard_output(
                self.params,
                inputs.offboard,
                state,
                yaw_enu_rad=yaw_enu_rad(state),
                hold_yaw_enu_rad=guide.hold_yaw_enu_rad,
            )
            return flown
        if mode is Px4Mode.AUTO_TAKEOFF:
            return self._takeoff_output(state, dt_s, inputs)
        if mode is Px4Mode.AUTO_LAND:
            return guide.land_output(guide.hold_target[:2], state.position_enu_m[2] - home[2])
        if mode is Px4Mode.AUTO_RTL:
            return self.rtl.output(guide, state, home_enu_m=home, time_s=inputs.time_s, dt_s=dt_s)
        if mode is Px4Mode.AUTO_MISSION:
            out = self.mission.output(
                state,
                dt_s,
                home_enu_m=home,
                home_amsl_m=inputs.home_amsl_m,
                landed=inputs.landed,
                time_s=inputs.time_s,
            )
            return out if out is not None else self.setpoint(state, dt_s, inputs)
        if mode is Px4Mode.ORBIT:
            return self._orbit_output(state, dt_s, inputs)
        if mode is Px4Mode.AUTO_FOLLOW_TARGET:
            return self.follow.setpoint(
                self.params,
                state,
                home_up_m=home[2],
                link_time_s=inputs.link_time_s,
                dt_s=dt_s,
                yaw_enu_rad=guide.hold_yaw_enu_rad,
            )
        if mode.needs_manual_control:
            shaping = StickShaping.from_params(self.params)
            return self.manual.setpoint(mode, inputs.sticks, state, shaping, dt_s)
        return guide.hold_output(state, dt_s, home)

    def _takeoff_output(self, state: VehicleState, dt_s: float, inputs: TaskInputs) -> TrajectorySetpoint:
        out = self.takeoff.output(
            self.guidance,
            state,
            home_up_m=inputs.home_enu_m[2],
            climb_m_s=self.params.get("MPC_TKO_SPEED"),
            landed=inputs.landed,
            dt_s=dt_s,
        )
        if out is not None:
            return out
        self._say(Severity.INFO, "Takeoff complete, holding")
        if can_run(Px4Mode.AUTO_LOITER, inputs.estimates):
            self._request_mode(Px4Mode.AUTO_LOITER)
        else:
            # PX4 switches to Hold only where Hold can run; otherwise the navigator keeps
            # holding the take-off point in Takeoff mode (landed state: in air).
            self.takeoff.done = True
            self.guidance.carrot, self.guidance.carrot_velocity = state.position_enu_m, (0.0, 0.0, 0.0)
        self.guidance.hold_target = self.takeoff.target_enu_m(inputs.home_enu_m[2])
        return self.setpoint(state, dt_s, inputs)

    def _orbit_output(self, state: VehicleState, dt_s: float, inputs: TaskInputs) -> TrajectorySetpoint:
        flight = self._orbit
        if flight is None:  # cannot happen: Orbit is entered through the DO_ORBIT command only
            self._request_mode(Px4Mode.AUTO_LOITER)
            return self.setpoint(state, dt_s, inputs)
        out = flight.output(self.guidance, state, yaw_enu_rad=yaw_enu_rad(state), dt_s=dt_s)
        if out is not None:
            return out
        self._say(Severity.INFO, f"Orbit finished after {flight.orbit.turns:g} turns, holding")
        self._request_mode(Px4Mode.AUTO_LOITER)
        return self.setpoint(state, dt_s, inputs)


__all__ = ["FlightTasks", "TaskInputs", "yaw_enu_rad"]
