"""PX4's modes and landed states as the agent's link reports them: one table, for every adapter.

MAVSDK decodes the same HEARTBEAT ``custom_mode`` into the same :class:`~uasnav.link.vehicle.FlightMode`;
the in-process :class:`~uasnav.missions.sim_vehicle.SimVehicle` and the relay's tap use this table
so that all three name a mode alike (``land``, ``return``, ``hold`` ...).
"""

from __future__ import annotations

from uasnav.link.vehicle import FlightMode, LandedState
from uasnav.sim.flight_modes import LandedState as Px4LandedState
from uasnav.sim.flight_modes import Px4Mode

#: PX4 modes as the agent's link reports them (what MAVSDK decodes from the same custom_mode).
FLIGHT_MODES: dict[Px4Mode, FlightMode] = {
    Px4Mode.MANUAL: FlightMode.MANUAL,
    Px4Mode.ALTCTL: FlightMode.ALTCTL,
    Px4Mode.POSCTL: FlightMode.POSCTL,
    Px4Mode.ORBIT: FlightMode.POSCTL,  # MAVSDK reads PX4's Orbit (a Position sub-mode) as Position
    Px4Mode.AUTO_READY: FlightMode.READY,
    Px4Mode.AUTO_TAKEOFF: FlightMode.TAKEOFF,
    Px4Mode.AUTO_LOITER: FlightMode.HOLD,
    Px4Mode.AUTO_MISSION: FlightMode.MISSION,
    Px4Mode.AUTO_RTL: FlightMode.RETURN,
    Px4Mode.AUTO_LAND: FlightMode.LAND,
    Px4Mode.AUTO_FOLLOW_TARGET: FlightMode.FOLLOW_ME,
    Px4Mode.ACRO: FlightMode.ACRO,
    Px4Mode.OFFBOARD: FlightMode.OFFBOARD,
    Px4Mode.STABILIZED: FlightMode.STABILIZED,
}
LANDED_STATES: dict[Px4LandedState, LandedState] = {
    Px4LandedState.UNDEFINED: LandedState.UNKNOWN,
    Px4LandedState.ON_GROUND: LandedState.ON_GROUND,
    Px4LandedState.IN_AIR: LandedState.IN_AIR,
    Px4LandedState.TAKEOFF: LandedState.TAKING_OFF,
    Px4LandedState.LANDING: LandedState.LANDING,
}


__all__ = ["FLIGHT_MODES", "LANDED_STATES"]
