"""PX4's mission executor: the uploaded items flown one after another in Mission mode.

Navigation items (``NAV_WAYPOINT``, loiters, ``NAV_TAKEOFF``, ``NAV_LAND``, ``NAV_DELAY``,
``NAV_RETURN_TO_LAUNCH``) are flown; "do" items between them take effect at once
(``DO_CHANGE_SPEED`` sets the mission speed). A waypoint is reached within its acceptance radius
(param2, else ``NAV_ACC_RAD``) and ``NAV_MC_ALT_RAD``, then held for param1 seconds. A mission
started on the ground climbs to ``MIS_TAKEOFF_ALT`` first unless it begins with a take-off. The
last item reached, the vehicle holds ("Mission finished, loitering"); a return or a landing item
hands over to Return or Land. Headings: the item's yaw (param4), else ``MPC_YAW_MODE``.

The executor asks the commander to change mode through ``request_mode`` and tells what happens
through ``say`` (STATUSTEXT) and ``emit`` (``MISSION_ITEM_REACHED``, ``MISSION_CURRENT``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.errors import SimError
from uasnav.frames import yaw_enu_from_ned
from uasnav.sim.auto_guidance import AutoGuidance, distance_m
from uasnav.sim.auto_takeoff import TAKEOFF_ALT_ACCEPT_M
from uasnav.sim.commander_records import CommanderEvent, MissionCurrentChanged, MissionItemReached
from uasnav.sim.flight_modes import MissionState, Px4Mode, Severity
from uasnav.sim.global_targets import GlobalTargets
from uasnav.sim.mission_items import NAV_COMMANDS, MavCmd, MissionItem
from uasnav.sim.mission_progress import MAX_MISSION_ITEMS, MissionCheck, MissionProgress, check_mission
from uasnav.sim.state import TrajectorySetpoint, VehicleState

Vec3 = tuple[float, float, float]

MISSION_MAX_INSTANT_ITEMS = 1000  # bound on "do" items consumed in one cycle


class MissionRunner:
    """The mission the vehicle holds (:attr:`progress`) and its execution."""

    def __init__(
        self,
        guidance: AutoGuidance,
        targets: GlobalTargets,
        *,
        request_mode: Callable[[Px4Mode], None],
        say: Callable[[Severity, str], None],
        emit: Callable[[CommanderEvent], None],
    ) -> None:
        self.guidance = guidance
        self.targets = targets
        self.progress = MissionProgress()
        self._request_mode = request_mode
        self._say = say
        self._emit = emit

    # --- the upload and the current item ---------------------------------------------------

    def check(self, items: list[MissionItem]) -> MissionCheck:
        return check_mission(items, self.targets.target_ok)

    def refusal_text(self, check: MissionCheck, count: int) -> str:
        """The STATUSTEXT that says why an upload was refused."""
        item = check.item
        if item is None:
            return f"Mission rejected: {count} items, at most {MAX_MISSION_ITEMS}"
        if check.result == mavlink2.MAV_MISSION_UNSUPPORTED_FRAME:
            return f"Mission rejected: item {item.seq}: frame {item.frame} not supported"
        return self.targets.far_target_text(
            f"Mission rejected: item {item.seq}", item.latitude_deg, item.longitude_deg
        )

    def replace(self, items: list[MissionItem]) -> None:
        """Hold ``items`` (an accepted upload) as a fresh mission."""
        self.progress = MissionProgress.uploaded(items)
        self._emit(MissionCurrentChanged(0))

    def set_current(self, seq: int) -> None:
        self.progress.set_current(seq)
        self._emit(MissionCurrentChanged(seq))

    # --- execution -------------------------------------------------------------------------

    def _item_target(
        self, item: MissionItem, state: VehicleState, home_enu_m: Vec3, home_amsl_m: float
    ) -> Vec3:
        pos = state.position_enu_m
        east, north = pos[0], pos[1]
        if item.has_position:
            east, north = self.targets.cached_enu((item.x, item.y), item.latitude_deg, item.longitude_deg)
        height = item.altitude_above_home_m(home_amsl_m)
        up = home_enu_m[2] + height if math.isfinite(height) else pos[2]
        return (east, north, up)

    def _advance(self) -> None:
        mission = self.progress
        self._emit(MissionItemReached(mission.current))
        if mission.on_last_item:
            mission.state = MissionState.COMPLETE
            self._say(Severity.INFO, "Mission finished, loitering")
            self._request_mode(Px4Mode.AUTO_LOITER)
        else:
            self.set_current(mission.current + 1)

    def _hand_over(self, mode: Px4Mode) -> None:
        """The current item hands the vehicle to ``mode`` (Return, Land): the mission is complete."""
        self._emit(MissionItemReached(self.progress.current))
        self.progress.state = MissionState.COMPLETE
        self._request_mode(mode)

    def output(
        self,
        state: VehicleState,
        dt_s: float,
        *,
        home_enu_m: Vec3,
        home_amsl_m: float,
        landed: bool,
        time_s: float,
    ) -> TrajectorySetpoint | None:
        """This cycle's setpoint; None when the mission left Mission mode (ask the mode's setpoint)."""
        mission = self.progress
        guide = self.guidance
        p = guide.params
        hold_yaw = guide.hold_yaw_enu_rad
        if mission.takeoff_first:
            takeoff_height = p.get("MIS_TAKEOFF_ALT")
            item = mission.items[mission.current] if mission.current < len(mission.items) else None
            if item is not None and item.command == MavCmd.NAV_TAKEOFF:
                mission.takeoff_first = False
            elif state.position_enu_m[2] - home_enu_m[2] < takeoff_height - TAKEOFF_ALT_ACCEPT_M:
                guide.carrot_to(
                    state, (guide.carrot[0], guide.carrot[1], home_enu_m[2] + takeoff_height), dt_s
                )
                return guide.carrot_setpoint(hold_yaw)
            else:
                mission.takeoff_first = False
        for _ in range(MISSION_MAX_INSTANT_ITEMS):
            if mission.state is not MissionState.ACTIVE:
                return None
            item = mission.items[mission.current]
            if item.command in NAV_COMMANDS:
                break
            if item.command == MavCmd.DO_CHANGE_SPEED and math.isfinite(item.param2) and item.param2 > 0:
                mission.speed_m_s = item.param2
            self._advance()
        else:
            raise SimError(
                f"mission has more than {MISSION_MAX_INSTANT_ITEMS} consecutive non-navigation items"
            )
        command = item.command
        target = self._item_target(item, state, home_enu_m, home_amsl_m)
        if math.isfinite(item.param4):
            yaw = yaw_enu_from_ned(math.radians(item.param4))
        elif item.command in (MavCmd.NAV_TAKEOFF, MavCmd.NAV_DELAY) or not item.has_position:
            yaw = guide.hold_yaw_enu_rad
        else:
            yaw = guide.auto_yaw(state, target, home_enu_m)
        if command == MavCmd.NAV_RETURN_TO_LAUNCH:
            self._hand_over(Px4Mode.AUTO_RTL)
            return None
        if command == MavCmd.NAV_LAND:
            if landed:
                self._hand_over(Px4Mode.AUTO_LAND)
                return None
            horizontal, _ = distance_m(state.position_enu_m, (target[0], target[1], 0.0))
            if horizontal > p.get("NAV_ACC_RAD"):
                guide.carrot_to(
                    state, (target[0], target[1], state.position_enu_m[2]), dt_s, mission.speed_m_s
                )
                return guide.carrot_setpoint(yaw)
            return guide.land_output(target[:2], state.position_enu_m[2] - home_enu_m[2])
        if command == MavCmd.NAV_DELAY:
            if math.isnan(mission.hold_until_s):
                mission.hold_until_s = time_s + max(item.param1, 0.0)
            if time_s >= mission.hold_until_s:
                self._advance()
            guide.carrot_to(state, guide.carrot, dt_s)
            return guide.carrot_setpoint(guide.hold_yaw_enu_rad)
        if command == MavCmd.NAV_TAKEOFF:
            target = (state.position_enu_m[0], state.position_enu_m[1], max(target[2], home_enu_m[2]))
            if landed or state.position_enu_m[2] < target[2] - TAKEOFF_ALT_ACCEPT_M:
                guide.carrot_to(state, (guide.carrot[0], guide.carrot[1], target[2]), dt_s)
                return guide.carrot_setpoint(guide.hold_yaw_enu_rad)
            self._advance()
            return guide.carrot_setpoint(guide.hold_yaw_enu_rad)
        # Waypoint and loiters: fly there (at the mission speed), then hold for param1.
        guide.carrot_to(state, target, dt_s, mission.speed_m_s)
        if command == MavCmd.NAV_LOITER_UNLIM:
            return guide.carrot_setpoint(yaw)
        accept_m = item.param2 if command == MavCmd.NAV_WAYPOINT and item.param2 > 0 else p.get("NAV_ACC_RAD")
        horizontal, vertical = distance_m(state.position_enu_m, target)
        if math.isnan(mission.hold_until_s):
            if horizontal <= accept_m and vertical <= p.get("NAV_MC_ALT_RAD"):
                hold_s = item.param1 if math.isfinite(item.param1) else 0.0
                mission.hold_until_s = time_s + max(hold_s, 0.0)
        elif time_s >= mission.hold_until_s:
            self._advance()
        return guide.carrot_setpoint(yaw)


__all__ = ["MISSION_MAX_INSTANT_ITEMS", "MissionRunner"]
