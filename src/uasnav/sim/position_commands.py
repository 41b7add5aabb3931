"""The commands that name a place: ``DO_REPOSITION``, ``DO_ORBIT`` and ``DO_SET_HOME``, resolved.

Each resolver turns the command's parameters (geodetic, AMSL; NaN keeps the vehicle's current
value, as PX4's ``handle_command`` does) into ENU metres of the vehicle's world, or into a
:class:`Refused` saying why not. Pure: the commander checks the vehicle (armed, flying, a global
position) and applies the result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uasnav.sim.flight_modes import CommandResult
from uasnav.sim.global_targets import MAX_TARGET_HEIGHT_M, GlobalTargets
from uasnav.sim.orbit import Orbit, plan_orbit
from uasnav.sim.px4_params import ParamStore

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Refused:
    """A refused command: its ``COMMAND_ACK`` result and text; ``tell``: also as a STATUSTEXT now."""

    text: str
    result: CommandResult = CommandResult.DENIED
    tell: bool = True


@dataclass(frozen=True)
class Whereabouts:
    """Where the vehicle and its home are (ENU; the home also AMSL)."""

    here_enu_m: Vec3
    home_enu_m: Vec3
    home_amsl_m: float

    def up_m(self, altitude_amsl_m: float) -> float:
        """ENU up of an AMSL altitude."""
        return self.home_enu_m[2] + (altitude_amsl_m - self.home_amsl_m)


def resolve_reposition(
    targets: GlobalTargets,
    where: Whereabouts,
    latitude_deg: float,
    longitude_deg: float,
    altitude_amsl_m: float,
) -> Vec3 | Refused:
    """The ENU point a ``DO_REPOSITION`` flies to."""
    here = where.here_enu_m
    east, north = here[0], here[1]
    if not (math.isnan(latitude_deg) and math.isnan(longitude_deg)):
        if not targets.target_ok(latitude_deg, longitude_deg):
            return Refused(targets.far_target_text("Reposition denied: target", latitude_deg, longitude_deg))
        east, north = targets.enu_from_global(latitude_deg, longitude_deg)
    up = here[2]
    if math.isfinite(altitude_amsl_m):
        up = where.up_m(altitude_amsl_m)
    elif not math.isnan(altitude_amsl_m):
        return Refused(f"reposition altitude {altitude_amsl_m} invalid", tell=False)
    if abs(up - where.home_enu_m[2]) > MAX_TARGET_HEIGHT_M:
        return Refused(f"reposition altitude {altitude_amsl_m} m is out of reach", tell=False)
    return (east, north, up)


def resolve_home(
    targets: GlobalTargets, latitude_deg: float, longitude_deg: float, altitude_amsl_m: float
) -> Vec3 | Refused:
    """The ENU home a ``DO_SET_HOME`` with a given location sets."""
    origin_amsl_m = targets.georef.altitude_m
    if not (
        targets.target_ok(latitude_deg, longitude_deg)
        and math.isfinite(altitude_amsl_m)
        and abs(altitude_amsl_m - origin_amsl_m) <= MAX_TARGET_HEIGHT_M
    ):
        return Refused("DO_SET_HOME needs finite latitude, longitude and altitude", tell=False)
    east, north = targets.enu_from_global(latitude_deg, longitude_deg)
    return (east, north, altitude_amsl_m - origin_amsl_m)


def resolve_orbit(
    params: ParamStore,
    targets: GlobalTargets,
    where: Whereabouts,
    *,
    current: Orbit | None,
    yaw_enu_rad: float,
    radius_m: float,
    speed_m_s: float,
    yaw_behaviour: float,
    turns: float,
    latitude_deg: float,
    longitude_deg: float,
    altitude_amsl_m: float,
) -> Orbit | Refused:
    """The orbit a ``DO_ORBIT`` flies (``current``: the one being flown, whose values NaN keeps)."""
    here = where.here_enu_m
    if math.isnan(latitude_deg) and math.isnan(longitude_deg):
        center = current.center_enu_m if current is not None else (here[0], here[1])
    elif targets.target_ok(latitude_deg, longitude_deg):
        center = targets.enu_from_global(latitude_deg, longitude_deg)
    else:
        return Refused(targets.far_target_text("Orbit denied: centre", latitude_deg, longitude_deg))
    if math.isfinite(altitude_amsl_m):
        up = where.up_m(altitude_amsl_m)
        if abs(up - where.home_enu_m[2]) > MAX_TARGET_HEIGHT_M:
            return Refused(f"Orbit denied: altitude {altitude_amsl_m} m is out of reach")
    elif math.isnan(altitude_amsl_m):
        up = current.up_m if current is not None else here[2]
    else:
        return Refused(f"Orbit denied: altitude {altitude_amsl_m} invalid")
    planned = plan_orbit(
        params,
        center_enu_m=center,
        up_m=up,
        here_enu_m=here,
        current=current,
        radius_m=radius_m,
        speed_m_s=speed_m_s,
        yaw_behaviour=yaw_behaviour,
        turns=turns,
        yaw_enu_rad=yaw_enu_rad,
    )
    return Refused(planned) if isinstance(planned, str) else planned


__all__ = ["Refused", "Whereabouts", "resolve_home", "resolve_orbit", "resolve_reposition"]
