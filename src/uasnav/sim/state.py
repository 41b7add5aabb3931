"""Typed records exchanged inside the simulator: true vehicle state, setpoints, control limits.

All in the world ENU frame and body FLU frame (PyBullet's), SI units. The MAVLink endpoint
converts to NED/FRD through :mod:`uasnav.frames` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

NAN = math.nan


@dataclass(frozen=True)
class VehicleState:
    """Ground truth of the vehicle at ``time_s`` (simulation time)."""

    time_s: float
    position_enu_m: Vec3
    velocity_enu_m_s: Vec3
    quat_enu_flu_wxyz: Quat
    angular_velocity_flu_rad_s: Vec3
    acceleration_enu_m_s2: Vec3 = (0.0, 0.0, 0.0)
    motor_speeds_rad_s: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    on_ground: bool = True
    battery_voltage_v: float = NAN
    battery_remaining: float = 1.0  # fraction 0..1
    battery_current_a: float = NAN
    #: finite difference of the body rates over the last physics tick (what a gyro-derivative sees)
    angular_acceleration_flu_rad_s2: Vec3 = (0.0, 0.0, 0.0)

    @property
    def altitude_m(self) -> float:
        """Height above the home point (ENU up)."""
        return self.position_enu_m[2]


@dataclass(frozen=True)
class TrajectorySetpoint:
    """What the flight controller should track, like PX4's ``trajectory_setpoint``.

    NaN in a component means "not controlled" for that component (PX4's convention): e.g. a
    velocity-only setpoint has NaN positions. ``yaw_enu_rad`` NaN holds the current heading.

    An attitude or body-rate setpoint with a collective thrust (PX4's ``vehicle_attitude_setpoint``
    / ``vehicle_rates_setpoint``: offboard ``SET_ATTITUDE_TARGET``, Stabilized) bypasses the
    position and velocity loops; the trajectory fields are then ignored.
    """

    position_enu_m: Vec3 = (NAN, NAN, NAN)
    velocity_enu_m_s: Vec3 = (NAN, NAN, NAN)
    acceleration_enu_m_s2: Vec3 = (NAN, NAN, NAN)
    yaw_enu_rad: float = NAN
    yaw_rate_rad_s: float = NAN
    #: attitude to hold (ENU <- FLU, wxyz), with ``thrust_fraction``
    attitude_enu_flu_wxyz: Quat | None = None
    #: body rates to hold (FLU, rad/s), with ``thrust_fraction`` (wins over an attitude)
    body_rate_flu_rad_s: Vec3 | None = None
    #: collective thrust as a fraction of the rotors' maximum (PX4's normalised thrust, 0..1)
    thrust_fraction: float = NAN

    @property
    def is_attitude(self) -> bool:
        """An attitude or body-rate setpoint (the inner loops only)."""
        return self.attitude_enu_flu_wxyz is not None or self.body_rate_flu_rad_s is not None


@dataclass(frozen=True)
class ControlLimits:
    """PX4-like limits of the cascaded controller (names follow the MPC_* parameters)."""

    cruise_speed_m_s: float = 5.0  # MPC_XY_CRUISE
    max_speed_xy_m_s: float = 12.0  # MPC_XY_VEL_MAX
    max_climb_m_s: float = 3.0  # MPC_Z_VEL_MAX_UP
    max_descent_m_s: float = 1.5  # MPC_Z_VEL_MAX_DN
    max_tilt_rad: float = math.radians(45.0)  # MPC_TILTMAX_AIR
    max_accel_xy_m_s2: float = 5.0  # MPC_ACC_HOR_MAX
    max_accel_up_m_s2: float = 4.0  # MPC_ACC_UP_MAX
    max_accel_down_m_s2: float = 3.0  # MPC_ACC_DOWN_MAX
    max_yaw_rate_rad_s: float = math.radians(60.0)  # MPC_YAWRAUTO_MAX
    land_speed_m_s: float = 0.7  # MPC_LAND_SPEED
    takeoff_speed_m_s: float = 1.5  # MPC_TKO_SPEED


@dataclass(frozen=True)
class Frame:
    """A camera frame: simulation timestamp and a BGR uint8 image (OpenCV order)."""

    timestamp_s: float
    image_bgr: object = field(repr=False)  # np.ndarray [H, W, 3] uint8


__all__ = ["ControlLimits", "Frame", "TrajectorySetpoint", "VehicleState"]
