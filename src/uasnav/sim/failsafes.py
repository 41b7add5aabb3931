"""PX4's failsafes as one pure function: :func:`check_failsafes` (params, status, state) -> decisions.

Checked in PX4's order, once per control cycle while armed:

* **offboard loss**: in Offboard, no setpoint for ``COM_OF_LOSS_T`` -> ``COM_OBL_RC_ACT``;
* **manual-control loss**: armed with manual control (``MANUAL_CONTROL``; not when it was already
  absent at arming, as PX4's ``_manual_control_lost_at_arming``), none for ``COM_RC_LOSS_T`` ->
  ``NAV_RCL_ACT``, except in the modes ``COM_RCL_EXCEPT`` excepts or with ``COM_RC_IN_MODE`` 4;
  as PX4's framework, the vehicle first holds for ``COM_FAIL_ACT_T`` and goes back to its mode
  if manual control returns in that time;
* **data-link loss**: armed, no ground-station (``MAV_TYPE_GCS``) heartbeat for ``COM_DL_LOSS_T``
  (once one has been seen) -> ``NAV_DLL_ACT``, except while landing or in a mode
  ``COM_DLL_EXCEPT`` excepts;
* **geofence**: in flight, farther than ``GF_MAX_HOR_DIST`` / higher than ``GF_MAX_VER_DIST``
  from home, or outside an uploaded fence's zones (:mod:`uasnav.sim.geofence`) -> ``GF_ACTION``
  (once per breach);
* **battery**: below ``BAT_LOW_THR`` / ``BAT_CRIT_THR`` / ``BAT_EMERGEN_THR`` -> ``COM_LOW_BAT_ACT``
  (once per new level).

Each parameter's values are PX4's own enumerations (:class:`OffboardLossAction`,
:class:`DataLinkLossAction`, :class:`GeofenceAction`, :class:`LowBatteryAction`); battery levels
are MAVLink's ``MAV_BATTERY_CHARGE_STATE``. A later check sees the mode an earlier one engaged
(an offboard-loss land suppresses a data-link-loss return in the same cycle, as in PX4). The
commander applies the decisions: it owns the modes, the function owns the rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum, IntEnum, IntFlag

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.geofence import NO_FENCE, Geofence, inside_fence
from uasnav.sim.mode_requirements import Estimates, can_run
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.state import VehicleState


class FailsafeAction(Enum):
    """What a failsafe makes the vehicle do."""

    HOLD = "hold"
    RETURN = "return"
    LAND = "land"
    DISARM = "disarm"

    @property
    def mode(self) -> Px4Mode | None:
        """The mode it switches to (None: disarm)."""
        return _ACTION_MODES[self]


_ACTION_MODES = {
    FailsafeAction.HOLD: Px4Mode.AUTO_LOITER,
    FailsafeAction.RETURN: Px4Mode.AUTO_RTL,
    FailsafeAction.LAND: Px4Mode.AUTO_LAND,
    FailsafeAction.DISARM: None,
}


class OffboardLossAction(IntEnum):
    """``COM_OBL_RC_ACT``: what PX4 does when the offboard setpoints stop."""

    POSITION = 0
    ALTITUDE = 1
    MANUAL = 2
    RETURN = 3
    LAND = 4
    HOLD = 5
    TERMINATE = 6
    DISARM = 7


class DataLinkLossAction(IntEnum):
    """``NAV_DLL_ACT``: what PX4 does when the ground station goes silent."""

    DISABLED = 0
    HOLD = 1
    RETURN = 2
    LAND = 3
    TERMINATE = 5
    DISARM = 6


class GeofenceAction(IntEnum):
    """``GF_ACTION``: what PX4 does when the geofence is breached."""

    NONE = 0
    WARNING = 1
    HOLD = 2
    RETURN = 3
    TERMINATE = 4
    LAND = 5


class LowBatteryAction(IntEnum):
    """``COM_LOW_BAT_ACT``: what PX4 does as the battery runs down."""

    WARNING = 0
    LAND = 2
    RETURN_OR_LAND = 3  # return at the critical level, land at the emergency level


class BatteryLevel(IntEnum):
    """MAVLink ``MAV_BATTERY_CHARGE_STATE``, the levels the failsafe acts on (ordered)."""

    OK = mavlink2.MAV_BATTERY_CHARGE_STATE_OK
    LOW = mavlink2.MAV_BATTERY_CHARGE_STATE_LOW
    CRITICAL = mavlink2.MAV_BATTERY_CHARGE_STATE_CRITICAL
    EMERGENCY = mavlink2.MAV_BATTERY_CHARGE_STATE_EMERGENCY


# PX4 has no terminate (motor cut) in SITL here: a terminate lands.
_OFFBOARD_LOSS: dict[int, FailsafeAction] = {
    OffboardLossAction.RETURN: FailsafeAction.RETURN,
    OffboardLossAction.LAND: FailsafeAction.LAND,
    OffboardLossAction.TERMINATE: FailsafeAction.LAND,
    OffboardLossAction.DISARM: FailsafeAction.DISARM,
}
_DATA_LINK_LOSS: dict[int, FailsafeAction] = {
    DataLinkLossAction.HOLD: FailsafeAction.HOLD,
    DataLinkLossAction.RETURN: FailsafeAction.RETURN,
    DataLinkLossAction.LAND: FailsafeAction.LAND,
    DataLinkLossAction.TERMINATE: FailsafeAction.LAND,
    DataLinkLossAction.DISARM: FailsafeAction.DISARM,
}
_GEOFENCE: dict[int, FailsafeAction] = {
    GeofenceAction.HOLD: FailsafeAction.HOLD,
    GeofenceAction.RETURN: FailsafeAction.RETURN,
    GeofenceAction.LAND: FailsafeAction.LAND,
}


@dataclass(frozen=True)
class FailsafeLatches:
    """What the checks remember between cycles (each failsafe acts once per event)."""

    link_lost: bool = False
    geofence_breached: bool = False
    #: the worst battery level reported since arming
    battery_level: BatteryLevel = BatteryLevel.OK
    manual_control_lost: bool = False
    #: link time the held manual-control-loss action engages at (None: none pending)
    manual_control_action_at_s: float | None = None


@dataclass(frozen=True)
class FailsafeStatus:
    """The commander's side of the inputs: its mode, clocks and home."""

    mode: Px4Mode
    landed: bool
    gps_enabled: bool
    #: link time now, of the last offboard setpoint and of the last ground-station heartbeat (NaN: none yet)
    link_time_s: float
    offboard_time_s: float
    gcs_heartbeat_s: float
    home_enu_m: tuple[float, float, float]
    #: link time of the last manual control input (NaN: none yet)
    manual_control_time_s: float = math.nan
    #: no manual control when the vehicle armed: its loss is then no failsafe (PX4)
    manual_control_lost_at_arming: bool = True
    #: the uploaded fence list's zones (empty: none uploaded)
    fence: Geofence = NO_FENCE


@dataclass(frozen=True)
class FailsafeEngage:
    """Engage ``action`` (already resolved for this vehicle) because of ``reason``."""

    action: FailsafeAction
    reason: str


@dataclass(frozen=True)
class FailsafeWarning:
    """Only tell the ground station (a STATUSTEXT warning)."""

    text: str


@dataclass(frozen=True)
class FailsafeRegained:
    """The cause went away while the vehicle held before acting: back to the mode it was in."""

    text: str


FailsafeDecision = FailsafeEngage | FailsafeWarning | FailsafeRegained


@dataclass(frozen=True)
class FailsafeCheck:
    """The decisions of one cycle, in order, and the latches for the next."""

    decisions: tuple[FailsafeDecision, ...]
    latches: FailsafeLatches


_FALLBACK_CHAIN = (FailsafeAction.HOLD, FailsafeAction.RETURN, FailsafeAction.LAND)


def resolve_action(action: FailsafeAction, *, gps_enabled: bool, landed: bool) -> FailsafeAction:
    """What the vehicle can actually do: PX4's Hold -> Return -> Land fallback when a mode cannot
    run (``mode_requirements``: without GPS neither Hold nor Return can), no disarm in the air (land)."""
    if action is FailsafeAction.DISARM:
        return FailsafeAction.LAND if not landed else action
    estimates = Estimates.of_vehicle(gps_enabled=gps_enabled)
    for candidate in _FALLBACK_CHAIN[_FALLBACK_CHAIN.index(action) :]:
        mode = candidate.mode
        if mode is not None and can_run(mode, estimates):
            return candidate
    return FailsafeAction.LAND  # needs only a local position, which every vehicle here has


def mode_after(action: FailsafeAction, mode: Px4Mode) -> Px4Mode:
    """The mode once a (resolved) ``action`` is applied in ``mode``."""
    target = action.mode
    if target is not None:
        return target
    # Disarming leaves the auto modes that need a flying vehicle (see Commander._disarm).
    if mode in (Px4Mode.AUTO_LAND, Px4Mode.AUTO_RTL, Px4Mode.AUTO_TAKEOFF, Px4Mode.OFFBOARD):
        return Px4Mode.AUTO_LOITER
    return mode


class LinkLossException(IntFlag):
    """``COM_DLL_EXCEPT`` bits: modes in which a data-link loss is ignored (PX4)."""

    MISSION = 1
    AUTO_MODES = 2  # Hold, Takeoff, Land, Return
    OFFBOARD = 4


_AUTO_MODES = (
    Px4Mode.AUTO_LOITER,
    Px4Mode.AUTO_TAKEOFF,
    Px4Mode.AUTO_LAND,
    Px4Mode.AUTO_RTL,
    Px4Mode.AUTO_FOLLOW_TARGET,
    Px4Mode.ORBIT,
)


def _dll_excepted(mode: Px4Mode, mask: int) -> bool:
    """Whether ``COM_DLL_EXCEPT`` / ``COM_RCL_EXCEPT`` (same bits) excepts ``mode`` (PX4's isFailsafeIgnored)."""
    if mode is Px4Mode.AUTO_MISSION:
        return bool(mask & LinkLossException.MISSION)
    if mode is Px4Mode.OFFBOARD:
        return bool(mask & LinkLossException.OFFBOARD)
    if mode in _AUTO_MODES:
        return bool(mask & LinkLossException.AUTO_MODES)
    return False


def manual_control_present(params: ParamStore, status: FailsafeStatus) -> bool:
    """Manual control input younger than ``COM_RC_LOSS_T`` (and not disabled by ``COM_RC_IN_MODE`` 4)."""
    if params.get_int("COM_RC_IN_MODE") == 4 or not math.isfinite(status.manual_control_time_s):
        return False
    return status.link_time_s - status.manual_control_time_s <= params.get("COM_RC_LOSS_T")


def battery_level(params: ParamStore, remaining: float) -> BatteryLevel:
    """The level a remaining charge fraction is at, by ``BAT_*_THR``."""
    if remaining < params.get("BAT_EMERGEN_THR"):
        return BatteryLevel.EMERGENCY
    if remaining < params.get("BAT_CRIT_THR"):
        return BatteryLevel.CRITICAL
    if remaining < params.get("BAT_LOW_THR"):
        return BatteryLevel.LOW
    return BatteryLevel.OK


def check_failsafes(
    params: ParamStore, status: FailsafeStatus, state: VehicleState, latches: FailsafeLatches
) -> FailsafeCheck:
    """The failsafe decisions of one control cycle (see the module docstring). Pure."""
    decisions: list[FailsafeDecision] = []
    mode = status.mode

    def engage(action: FailsafeAction, reason: str) -> None:
        nonlocal mode
        resolved = resolve_action(action, gps_enabled=status.gps_enabled, landed=status.landed)
        decisions.append(FailsafeEngage(resolved, reason))
        mode = mode_after(resolved, mode)

    p = params
    # Offboard setpoint loss.
    if mode is Px4Mode.OFFBOARD and status.link_time_s - status.offboard_time_s > p.get("COM_OF_LOSS_T"):
        engage(
            _OFFBOARD_LOSS.get(p.get_int("COM_OBL_RC_ACT"), FailsafeAction.HOLD), "offboard setpoints lost"
        )
    in_flight = not status.landed
    # Manual control loss (PX4: "Manual control lost").
    mc_lost, mc_action_at = latches.manual_control_lost, latches.manual_control_action_at_s
    rc_action = _DATA_LINK_LOSS.get(p.get_int("NAV_RCL_ACT"))
    present = manual_control_present(p, status)
    watched = p.get_int("COM_RC_IN_MODE") != 4 and not status.manual_control_lost_at_arming
    if not watched:
        mc_lost, mc_action_at = False, None
    elif not present and not mc_lost:
        mc_lost = True
        excepted = _dll_excepted(mode, p.get_int("COM_RCL_EXCEPT"))
        if rc_action is None or excepted or not in_flight:
            decisions.append(FailsafeWarning("Manual control lost"))
        else:
            resolved = resolve_action(rc_action, gps_enabled=status.gps_enabled, landed=status.landed)
            delay_s = p.get("COM_FAIL_ACT_T")
            if (
                delay_s > 0.1
                and resolved is not FailsafeAction.HOLD
                and can_run(Px4Mode.AUTO_LOITER, Estimates.of_vehicle(gps_enabled=status.gps_enabled))
            ):
                mc_action_at = status.link_time_s + delay_s
                engage(
                    FailsafeAction.HOLD, f"manual control lost, holding; {resolved.value} in {delay_s:g} s"
                )
            else:
                engage(rc_action, "manual control lost")
    elif not present and mc_action_at is not None and status.link_time_s >= mc_action_at:
        mc_action_at = None
        if rc_action is not None:
            engage(rc_action, "manual control lost")
    elif present and mc_lost:
        mc_lost = False
        if mc_action_at is not None:
            mc_action_at = None
            decisions.append(FailsafeRegained("Manual control regained"))
        else:
            decisions.append(FailsafeWarning("Manual control regained"))
    # Data-link loss: once a ground station has been heard, armed (landed or not), unless the
    # vehicle is landing or COM_DLL_EXCEPT excepts its mode (PX4's Failsafe::checkStateAndMode).
    link_lost = latches.link_lost
    dll = _DATA_LINK_LOSS.get(p.get_int("NAV_DLL_ACT"))
    if (
        dll is not None
        and not link_lost
        and math.isfinite(status.gcs_heartbeat_s)
        and status.link_time_s - status.gcs_heartbeat_s > p.get("COM_DL_LOSS_T")
    ):
        link_lost = True
        excepted = _dll_excepted(mode, p.get_int("COM_DLL_EXCEPT"))
        flies = resolve_action(dll, gps_enabled=status.gps_enabled, landed=status.landed)
        if mode is not Px4Mode.AUTO_LAND and not excepted and flies.mode is not mode:
            engage(dll, "data link lost")
    # Geofence.
    max_hor, max_ver = p.get("GF_MAX_HOR_DIST"), p.get("GF_MAX_VER_DIST")
    pos, home = state.position_enu_m, status.home_enu_m
    outside = (
        (max_hor > 0 and math.hypot(pos[0] - home[0], pos[1] - home[1]) > max_hor)
        or (max_ver > 0 and pos[2] - home[2] > max_ver)
        or (not status.fence.empty and not inside_fence(status.fence, pos[0], pos[1]))
    )
    breached = latches.geofence_breached
    if outside and in_flight and not breached:
        breached = True
        fence = p.get_int("GF_ACTION")
        fence_action = _GEOFENCE.get(fence)
        if fence_action is None:
            if fence == GeofenceAction.WARNING:
                decisions.append(FailsafeWarning("Geofence violated"))
        elif mode not in (Px4Mode.AUTO_LAND, Px4Mode.AUTO_RTL):
            engage(fence_action, "geofence violated")
    elif not outside:
        breached = False
    # Battery.
    remaining = state.battery_remaining
    level = battery_level(p, remaining)
    worst = latches.battery_level
    if level > worst:
        worst = level
        name = level.name.lower()
        act = p.get_int("COM_LOW_BAT_ACT")
        action: FailsafeAction | None = None
        if in_flight and act == LowBatteryAction.LAND and level >= BatteryLevel.CRITICAL:
            action = FailsafeAction.LAND
        elif in_flight and act == LowBatteryAction.RETURN_OR_LAND:
            action = {
                BatteryLevel.CRITICAL: FailsafeAction.RETURN,
                BatteryLevel.EMERGENCY: FailsafeAction.LAND,
            }.get(level)
        if action is None or (action is FailsafeAction.RETURN and mode is Px4Mode.AUTO_RTL):
            decisions.append(FailsafeWarning(f"Battery {name}: {remaining:.0%} remaining"))
        elif mode is not Px4Mode.AUTO_LAND:
            engage(action, f"battery {name} ({remaining:.0%})")
    return FailsafeCheck(tuple(decisions), FailsafeLatches(link_lost, breached, worst, mc_lost, mc_action_at))


__all__ = [
    "BatteryLevel",
    "DataLinkLossAction",
    "FailsafeAction",
    "FailsafeCheck",
    "FailsafeDecision",
    "FailsafeEngage",
    "FailsafeLatches",
    "FailsafeRegained",
    "FailsafeStatus",
    "FailsafeWarning",
    "GeofenceAction",
    "LinkLossException",
    "LowBatteryAction",
    "OffboardLossAction",
    "battery_level",
    "check_failsafes",
    "manual_control_present",
    "mode_after",
    "resolve_action",
]
