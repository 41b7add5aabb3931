"""The `Vehicle` protocol: what the agent may ask of a multirotor, and what it may read back.

Two adapters implement it: :class:`~uasnav.link.mavsdk_vehicle.MavsdkVehicle` (MAVSDK over any
MAVLink link: the simulator's UDP port or a real PX4 drone) and
:class:`~uasnav.missions.sim_vehicle.SimVehicle` (in-process, lockstep with the simulator).

The telemetry deliberately has **no horizontal position**: the navigator flies by the camera
alone, as in the paper. Commands are velocities in the local NED frame with a compass yaw
(``yaw_ned_rad``, from north clockwise); degrees appear only inside the MAVSDK adapter.

Every blocking call takes a ``timeout_s`` and raises :class:`~uasnav.errors.LinkError` (with the
adapter's result code in ``.result``) when it cannot complete in time.

The protocol also owns the agent's clock (:meth:`Vehicle.now_s`, :meth:`Vehicle.wait`): in a real
flight that is the wall clock; in lockstep it is simulated time, and ``wait`` advances the
simulator. The navigator never calls ``time.sleep`` itself, which is what makes lockstep runs
deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Protocol, runtime_checkable


class FlightMode(Enum):
    """PX4 flight modes as the agent sees them (names follow MAVSDK's ``FlightMode``)."""

    UNKNOWN = "unknown"
    READY = "ready"
    TAKEOFF = "takeoff"
    HOLD = "hold"
    MISSION = "mission"
    RETURN = "return"
    LAND = "land"
    OFFBOARD = "offboard"
    FOLLOW_ME = "follow_me"
    MANUAL = "manual"
    ALTCTL = "altctl"
    POSCTL = "posctl"
    ACRO = "acro"
    STABILIZED = "stabilized"


class LandedState(Enum):
    """MAVLink ``MAV_LANDED_STATE`` (EXTENDED_SYS_STATE)."""

    UNKNOWN = "unknown"
    ON_GROUND = "on_ground"
    IN_AIR = "in_air"
    TAKING_OFF = "taking_off"
    LANDING = "landing"


@dataclass(frozen=True)
class Telemetry:
    """A snapshot of what the vehicle reports; NaN where nothing has arrived yet.

    ``altitude_m`` is height above the home point (positive up); ``heading_ned_rad`` and
    ``yaw_ned_rad`` are compass angles in [-pi, pi); roll/pitch follow the FRD body convention.
    """

    time_s: float
    connected: bool
    armed: bool
    flight_mode: FlightMode
    landed_state: LandedState
    altitude_m: float = math.nan
    heading_ned_rad: float = math.nan
    roll_rad: float = math.nan
    pitch_rad: float = math.nan
    yaw_ned_rad: float = math.nan
    battery_remaining: float = math.nan  # fraction 0..1

    @property
    def in_air(self) -> bool:
        return self.landed_state in (LandedState.IN_AIR, LandedState.TAKING_OFF, LandedState.LANDING)


@dataclass(frozen=True)
class VelocityCommand:
    """A velocity setpoint in local NED with a compass yaw; what the agent sends (and logs)."""

    north_m_s: float
    east_m_s: float
    down_m_s: float
    yaw_ned_rad: float

    @property
    def horizontal_speed_m_s(self) -> float:
        return math.hypot(self.north_m_s, self.east_m_s)

    @property
    def is_stop(self) -> bool:
        return self.north_m_s == 0.0 and self.east_m_s == 0.0 and self.down_m_s == 0.0


def holding_after_takeoff(telemetry: Telemetry) -> bool:
    """At the top of a take-off: in Hold, or (no global position: PX4 cannot hold in Hold) still
    in Takeoff mode and in the air."""
    if telemetry.flight_mode is FlightMode.HOLD:
        return True
    return telemetry.flight_mode is FlightMode.TAKEOFF and telemetry.landed_state is LandedState.IN_AIR


@runtime_checkable
class Vehicle(Protocol):
    """What the agent needs from a multirotor. All blocking calls are bounded by ``timeout_s``."""

    def connect(self, *, timeout_s: float = 20.0) -> None:
        """Open the link and wait for the autopilot's heartbeat."""
        ...

    def close(self) -> None:
        """Release the link (idempotent, never raises)."""
        ...

    def telemetry(self) -> Telemetry:
        """The latest snapshot (never blocks)."""
        ...

    def telemetry_at(self, time_s: float, *, on_vehicle_clock: bool = False) -> Telemetry:
        """The latest snapshot with attitude and altitude as they were at ``time_s`` (never blocks).

        A frame is recognised some 100 ms after it was taken; the tilt correction of its fix needs
        the attitude of that moment. ``time_s`` is on the agent's clock (:meth:`now_s`), or on the
        vehicle's own clock with ``on_vehicle_clock`` (a camera that stamps frames with it, as the
        simulator's stream does). An adapter without history returns :meth:`telemetry`.
        """
        ...

    def now_s(self) -> float:
        """The agent's clock: wall time for a real link, simulated time in lockstep."""
        ...

    def wait(self, duration_s: float) -> None:
        """Let ``duration_s`` pass (sleep, or advance the simulator in lockstep)."""
        ...

    def arm(self, *, timeout_s: float = 5.0) -> None: ...

    def takeoff(self, altitude_m: float, *, timeout_s: float = 60.0) -> None:
        """Take off to ``altitude_m`` above home and hold there; returns once it is reached.

        PX4's order: select Takeoff mode, then arm (if not armed yet). A vehicle without a global
        position cannot arm in Hold (PX4's mode requirements), only in Takeoff or Offboard; it then
        holds in Takeoff mode at the top, where one with GPS switches to Hold.
        """
        ...

    def start_velocity_control(self, *, timeout_s: float = 5.0) -> None:
        """Enter offboard velocity control holding the current position (zero velocity)."""
        ...

    def set_velocity_ned(self, command: VelocityCommand) -> None:
        """Stream a velocity setpoint (non-blocking; the adapter keeps it streaming)."""
        ...

    def hold(self, *, timeout_s: float = 5.0) -> None:
        """Leave velocity control and hold position (PX4 AUTO_LOITER)."""
        ...

    def land(self, *, timeout_s: float = 5.0) -> None:
        """Start landing where the vehicle is (returns once the mode is accepted)."""
        ...

    def return_to_launch(self, *, timeout_s: float = 5.0) -> None:
        """Start the return to the launch point (returns once the mode is accepted)."""
        ...


__all__ = ["FlightMode", "LandedState", "Telemetry", "Vehicle", "VelocityCommand", "holding_after_takeoff"]
