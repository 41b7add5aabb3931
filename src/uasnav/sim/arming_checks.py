"""PX4's pre-arm checks and auto-disarm rules, as pure functions of what the commander knows.

:func:`arming_denial` is the text of the first check that refuses an ``ARM`` (None: it may
arm), in PX4's order: the mode (no arming in Land, Return or Mission), a calibration running,
the mode's requirements (``mode_requirements.py``: a global position, manual control), the
offboard stream, landed, the battery, and ``COM_ARM_WO_GPS``. :func:`auto_disarm_text` is why
an armed vehicle on the ground disarms on its own (``COM_DISARM_LAND`` after a landing,
``COM_DISARM_PRFLT`` when it never took off).
"""

from __future__ import annotations

from dataclasses import dataclass

from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.mode_requirements import Estimates, Needs, describe, missing
from uasnav.sim.px4_params import ParamStore


@dataclass(frozen=True)
class ArmingContext:
    """What the pre-arm checks read."""

    mode: Px4Mode
    estimates: Estimates
    calibrating: bool
    offboard_stream_ok: bool
    landed: bool
    battery_remaining: float
    gps_enabled: bool
    #: why there is no global position ("GPS off", "GPS failed", ...), for the refusal text
    no_global_reason: str


def arming_denial(params: ParamStore, context: ArmingContext) -> str | None:
    """The STATUSTEXT of the first failed pre-arm check, or None when the vehicle may arm."""
    mode = context.mode
    if mode in (Px4Mode.AUTO_LAND, Px4Mode.AUTO_RTL, Px4Mode.AUTO_MISSION):
        return f"Arming denied: not possible in {mode.name} mode, switch to Hold"
    if context.calibrating:
        return "Arming denied: calibration in progress"
    lacking = missing(mode, context.estimates)
    if lacking == Needs.MANUAL_CONTROL:
        return (
            f"Arming denied: {mode.label} needs manual control input "
            "(MANUAL_CONTROL, e.g. a joystick); none within COM_RC_LOSS_T"
        )
    if lacking:
        return (
            f"Arming denied: {mode.label} needs {describe(lacking)} "
            f"({context.no_global_reason}); arm in Takeoff (NAV_TAKEOFF first) or Offboard"
        )
    if mode is Px4Mode.OFFBOARD and not context.offboard_stream_ok:
        return "Arming denied: no offboard setpoint stream"
    if not context.landed:
        return "Arming denied: vehicle not landed"
    if context.battery_remaining < params.get("BAT_CRIT_THR"):
        return f"Arming denied: battery critical ({context.battery_remaining:.0%})"
    if not context.gps_enabled and params.get_int("COM_ARM_WO_GPS") == 0:
        return "Arming denied: no GPS fix and COM_ARM_WO_GPS=0"
    return None


def auto_disarm_text(
    params: ParamStore,
    *,
    took_off: bool,
    wants_to_climb: bool,
    landed_for_s: float,
    armed_for_s: float,
) -> str | None:
    """Why a landed, armed vehicle disarms now (None: it stays armed).

    ``landed_for_s``: since the land detector said landed (after a flight); ``armed_for_s``:
    since arming (a vehicle that never took off and whose mode does not climb).
    """
    if took_off:
        delay = params.get("COM_DISARM_LAND")
        if delay > 0 and landed_for_s >= delay:
            return "Disarmed by auto-disarm on land"
    elif not wants_to_climb:
        delay = params.get("COM_DISARM_PRFLT")
        if delay > 0 and armed_for_s >= delay:
            return "Disarmed by auto preflight disarming"
    return None


__all__ = ["ArmingContext", "arming_denial", "auto_disarm_text"]
