"""Flying from the sticks: MAVLink ``MANUAL_CONTROL`` in PX4's Position, Altitude and Stabilized modes.

QGroundControl's virtual joystick, a gamepad through QGroundControl and MAVSDK's ``ManualControl``
send ``MANUAL_CONTROL`` (x pitch, y roll, r yaw in -1000..1000; z throttle in 0..1000). PX4
(``COM_RC_IN_MODE`` 1, SITL's setting) reads them as its manual control setpoint: pitch, roll
and yaw in [-1, 1], throttle mapped from [0, 1000] onto [-1, 1] (mid stick 0). Each mode turns
the sticks into a setpoint as PX4's flight tasks do (``FlightTaskManualAcceleration``,
``FlightTaskManualAltitude``, the Stabilized attitude setpoint), in a simpler form:

* **Position** (``POSCTL``): the pitch/roll sticks ask for a horizontal velocity in the heading
  frame, up to ``MPC_VEL_MANUAL``, approached at ``MPC_ACC_HOR``; sticks centred, the vehicle
  brakes at the same rate and then holds its position. The throttle asks for a climb rate up to ``MPC_Z_VEL_MAX_UP``
  (descent ``MPC_Z_VEL_MAX_DN``), centred it holds the altitude; the yaw stick asks for a yaw
  rate up to ``MPC_MAN_Y_MAX``. Each stick has PX4's dead zone (``MPC_HOLD_DZ``) and expo
  (``MPC_XY_MAN_EXPO``, ``MPC_Z_MAN_EXPO``, ``MPC_YAW_EXPO``).
* **Altitude** (``ALTCTL``): the pitch/roll sticks tilt the vehicle (up to ``MPC_MAN_TILT_MAX``),
  so it accelerates horizontally and drifts with the wind; the height loops give the thrust
  (tilt-compensated), the throttle and yaw sticks act as in Position.
* **Stabilized** (``STABILIZED``, and ``MANUAL``, which a multicopter flies the same way): the
  sticks give the attitude and the throttle the collective thrust (mid stick at ``MPC_THR_HOVER``,
  from ``MPC_MANTHR_MIN`` to ``MPC_THR_MAX``).

The laws are pure functions of (params, sticks, state); :class:`ManualFlight` only holds what a
mode must remember between cycles (the held position, altitude and heading).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uasnav.frames import euler_rpy_from_quat_wxyz, quat_wxyz_from_euler_rpy
from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.state import TrajectorySetpoint, VehicleState

NAN = math.nan
MANUAL_CONTROL_FULL_SCALE = 1000.0
#: below this horizontal speed, stopped with the sticks centred, Position mode locks the position
POSITION_LOCK_SPEED_M_S = 0.3


@dataclass(frozen=True)
class StickInput:
    """One manual control setpoint: pitch (forward +), roll (right +), yaw (clockwise +), throttle.

    All in [-1, 1]; a centred throttle is 0 (PX4's ``manual_control_setpoint``).
    """

    pitch: float
    roll: float
    yaw: float
    throttle: float

    @classmethod
    def from_mavlink(cls, x: float, y: float, z: float, r: float) -> StickInput | None:
        """The sticks of a ``MANUAL_CONTROL`` (x, y, r in -1000..1000, z 0..1000); None if not finite."""
        if not all(math.isfinite(v) for v in (x, y, z, r)):
            return None

        def unit(value: float) -> float:
            return min(1.0, max(-1.0, value / MANUAL_CONTROL_FULL_SCALE))

        return cls(
            pitch=unit(x), roll=unit(y), yaw=unit(r), throttle=unit(2.0 * z - MANUAL_CONTROL_FULL_SCALE)
        )

    @property
    def wants_climb(self) -> bool:
        return self.throttle > 0.0


CENTRED = StickInput(0.0, 0.0, 0.0, 0.0)


def expo(value: float, exponent: float) -> float:
    """PX4's stick expo: ``(1 - e) v + e v^3`` on a value in [-1, 1]."""
    v = min(1.0, max(-1.0, value))
    e = min(1.0, max(0.0, exponent))
    return (1.0 - e) * v + e * v * v * v


def deadzone(value: float, zone: float) -> float:
    """Zero inside ``zone``, rescaled to reach +-1 at full stick outside it."""
    v = min(1.0, max(-1.0, value))
    z = min(0.99, max(0.0, zone))
    if abs(v) <= z:
        return 0.0
    return math.copysign((abs(v) - z) / (1.0 - z), v)


def expo_deadzone(value: float, exponent: float, zone: float) -> float:
    return expo(deadzone(value, zone), exponent)


@dataclass(frozen=True)
class StickShaping:
    """The parameters that scale the sticks (PX4's names in the field comments)."""

    velocity_max_m_s: float  # MPC_VEL_MANUAL
    acceleration_m_s2: float  # MPC_ACC_HOR
    climb_max_m_s: float  # MPC_Z_VEL_MAX_UP
    descent_max_m_s: float  # MPC_Z_VEL_MAX_DN
    yaw_rate_max_rad_s: float  # MPC_MAN_Y_MAX
    tilt_max_rad: float  # MPC_MAN_TILT_MAX
    deadzone: float  # MPC_HOLD_DZ
    xy_expo: float  # MPC_XY_MAN_EXPO
    z_expo: float  # MPC_Z_MAN_EXPO
    yaw_expo: float  # MPC_YAW_EXPO
    hover_thrust: float  # MPC_THR_HOVER
    thrust_min: float  # MPC_MANTHR_MIN
    thrust_max: float  # MPC_THR_MAX

    @classmethod
    def from_params(cls, p: ParamStore) -> StickShaping:
        return cls(
            velocity_max_m_s=min(p.get("MPC_VEL_MANUAL"), p.get("MPC_XY_VEL_MAX")),
            acceleration_m_s2=p.get("MPC_ACC_HOR"),
            climb_max_m_s=p.get("MPC_Z_VEL_MAX_UP"),
            descent_max_m_s=p.get("MPC_Z_VEL_MAX_DN"),
            yaw_rate_max_rad_s=math.radians(p.get("MPC_MAN_Y_MAX")),
            tilt_max_rad=math.radians(min(p.get("MPC_MAN_TILT_MAX"), p.get("MPC_TILTMAX_AIR"))),
            deadzone=p.get("MPC_HOLD_DZ"),
            xy_expo=p.get("MPC_XY_MAN_EXPO"),
            z_expo=p.get("MPC_Z_MAN_EXPO"),
            yaw_expo=p.get("MPC_YAW_EXPO"),
            hover_thrust=p.get("MPC_THR_HOVER"),
            thrust_min=p.get("MPC_MANTHR_MIN"),
            thrust_max=p.get("MPC_THR_MAX"),
        )


def climb_rate_m_s(shaping: StickShaping, throttle: float) -> float:
    """Climb rate (ENU up, m/s) the throttle stick asks for; 0 in the dead zone."""
    shaped = expo_deadzone(throttle, shaping.z_expo, shaping.deadzone)
    return shaped * (shaping.climb_max_m_s if shaped > 0 else shaping.descent_max_m_s)


def yaw_rate_enu_rad_s(shaping: StickShaping, yaw_stick: float) -> float:
    """Yaw rate the yaw stick asks for, ENU (counter-clockwise +: the stick's clockwise is negative)."""
    return -expo_deadzone(yaw_stick, shaping.yaw_expo, shaping.deadzone) * shaping.yaw_rate_max_rad_s


def stick_velocity_heading_m_s(shaping: StickShaping, sticks: StickInput) -> tuple[float, float]:
    """(forward, right) velocity the pitch/roll sticks ask for, limited to a circle of ``velocity_max``."""
    forward = expo_deadzone(sticks.pitch, shaping.xy_expo, shaping.deadzone)
    right = expo_deadzone(sticks.roll, shaping.xy_expo, shaping.deadzone)
    norm = math.hypot(forward, right)
    if norm > 1.0:
        forward, right = forward / norm, right / norm
    return forward * shaping.velocity_max_m_s, right * shaping.velocity_max_m_s


def stabilized_thrust(shaping: StickShaping, throttle: float) -> float:
    """Collective thrust fraction of a Stabilized throttle stick: mid stick hovers (``MPC_THR_HOVER``)."""
    t = min(1.0, max(-1.0, throttle))
    if t >= 0.0:
        return shaping.hover_thrust + t * (shaping.thrust_max - shaping.hover_thrust)
    return shaping.hover_thrust + t * (shaping.hover_thrust - shaping.thrust_min)


def _heading_to_enu(forward: float, right: float, yaw_enu_rad: float) -> tuple[float, float]:
    """A (forward, right) vector of the heading frame in ENU (x east, y north)."""
    c, s = math.cos(yaw_enu_rad), math.sin(yaw_enu_rad)
    return forward * c + right * s, forward * s - right * c


class ManualFlight:
    """What the manual modes remember between cycles; :meth:`setpoint` is one cycle.

    ``reset`` on entering a manual mode: the vehicle holds where it is until the sticks move.
    """

    def __init__(self, state: VehicleState) -> None:
        self.reset(state)

    def reset(self, state: VehicleState) -> None:
        z = state.position_enu_m[2]
        self.velocity_sp_enu_m_s: tuple[float, float] = (state.velocity_enu_m_s[0], state.velocity_enu_m_s[1])
        self.position_lock_enu_m: tuple[float, float] | None = None
        self.altitude_lock_m: float | None = z
        self.yaw_enu_rad = euler_rpy_from_quat_wxyz(state.quat_enu_flu_wxyz)[2]

    def setpoint(
        self, mode: Px4Mode, sticks: StickInput, state: VehicleState, shaping: StickShaping, dt_s: float
    ) -> TrajectorySetpoint:
        yaw_rate = yaw_rate_enu_rad_s(shaping, sticks.yaw)
        self.yaw_enu_rad = math.remainder(self.yaw_enu_rad + yaw_rate * dt_s, 2.0 * math.pi)
        if mode in (Px4Mode.STABILIZED, Px4Mode.MANUAL):
            return self._stabilized(sticks, shaping)
        z_position, z_velocity = self._vertical(sticks, state, shaping)
        if mode is Px4Mode.ALTCTL:
            # The sticks tilt the vehicle; the thrust (NaN here) comes from the height loops.
            roll = sticks.roll * shaping.tilt_max_rad
            pitch = sticks.pitch * shaping.tilt_max_rad
            w, x, y, z = (float(v) for v in quat_wxyz_from_euler_rpy(roll, pitch, self.yaw_enu_rad))
            return TrajectorySetpoint(
                position_enu_m=(NAN, NAN, z_position),
                velocity_enu_m_s=(NAN, NAN, z_velocity),
                attitude_enu_flu_wxyz=(w, x, y, z),
            )
        return self._position(sticks, state, shaping, dt_s, z_position, z_velocity, yaw_rate)

    def _vertical(
        self, sticks: StickInput, state: VehicleState, shaping: StickShaping
    ) -> tuple[float, float]:
        """(position up, velocity up) of the vertical axis: climb from the throttle, else hold height."""
        climb = climb_rate_m_s(shaping, sticks.throttle)
        if climb != 0.0:
            self.altitude_lock_m = None
            return NAN, climb
        if self.altitude_lock_m is None:
            self.altitude_lock_m = state.position_enu_m[2]
        return self.altitude_lock_m, 0.0

    def _position(
        self,
        sticks: StickInput,
        state: VehicleState,
        shaping: StickShaping,
        dt_s: float,
        z_position: float,
        z_velocity: float,
        yaw_rate: float,
    ) -> TrajectorySetpoint:
        forward, right = stick_velocity_heading_m_s(shaping, sticks)
        goal = _heading_to_enu(forward, right, self.yaw_enu_rad)
        vx, vy = self.velocity_sp_enu_m_s
        dx, dy = goal[0] - vx, goal[1] - vy
        step = shaping.acceleration_m_s2 * dt_s
        gap = math.hypot(dx, dy)
        if gap > step:
            dx, dy = dx * step / gap, dy * step / gap
        vx, vy = vx + dx, vy + dy
        self.velocity_sp_enu_m_s = (vx, vy)
        # Released sticks brake at the same acceleration; once stopped, the position is held.
        stopped = (vx, vy) == (0.0, 0.0) and math.hypot(*state.velocity_enu_m_s[:2]) < POSITION_LOCK_SPEED_M_S
        if goal == (0.0, 0.0) and stopped:
            if self.position_lock_enu_m is None:
                self.position_lock_enu_m = (state.position_enu_m[0], state.position_enu_m[1])
            self.velocity_sp_enu_m_s = (0.0, 0.0)
            px, py = self.position_lock_enu_m
            return TrajectorySetpoint(
                position_enu_m=(px, py, z_position),
                velocity_enu_m_s=(0.0, 0.0, z_velocity),
                yaw_enu_rad=self.yaw_enu_rad,
                yaw_rate_rad_s=yaw_rate,
            )
        self.position_lock_enu_m = None
        return TrajectorySetpoint(
            position_enu_m=(NAN, NAN, z_position),
            velocity_enu_m_s=(vx, vy, z_velocity),
            yaw_enu_rad=self.yaw_enu_rad,
            yaw_rate_rad_s=yaw_rate,
        )

    def _stabilized(self, sticks: StickInput, shaping: StickShaping) -> TrajectorySetpoint:
        roll = sticks.roll * shaping.tilt_max_rad
        pitch = sticks.pitch * shaping.tilt_max_rad
        # Stick forward tips the nose down: a positive pitch about FLU's y axis (which points left).
        quat = quat_wxyz_from_euler_rpy(roll, pitch, self.yaw_enu_rad)
        w, x, y, z = (float(v) for v in quat)
        return TrajectorySetpoint(
            attitude_enu_flu_wxyz=(w, x, y, z),
            thrust_fraction=stabilized_thrust(shaping, sticks.throttle),
        )


__all__ = [
    "CENTRED",
    "ManualFlight",
    "StickInput",
    "StickShaping",
    "climb_rate_m_s",
    "deadzone",
    "expo",
    "expo_deadzone",
    "stabilized_thrust",
    "stick_velocity_heading_m_s",
    "yaw_rate_enu_rad_s",
]
