"""Telemetry messages built from the true state and the commander, and their stream rates.

Truth is ENU/FLU (PyBullet); MAVLink is NED/FRD relative to the world origin (PX4's EKF
origin), geodetic through the world's :class:`~uasnav.frames.GeoReference` (its altitude is
taken as AMSL). Conversions go through :mod:`uasnav.frames` once per cycle
(:class:`TelemetrySnapshot`).

**GPS-denied mode** (``gps_enabled=False``) — what leaves the vehicle, precisely:

* never: GLOBAL_POSITION_INT, HOME_POSITION, ODOMETRY, GPS_GLOBAL_ORIGIN (all carry a position);
* LOCAL_POSITION_NED with ``x = y = NaN`` and valid ``z``, ``vx``, ``vy``, ``vz`` (a flow +
  range-finder estimator knows velocity and height, not where it is);
* GPS_RAW_INT with ``fix_type = 0`` (NO_GPS), ``lat = lon = alt = 0``, unknown accuracies;
* SYS_STATUS with the GPS sensor present but unhealthy and OPTICAL_FLOW present, enabled and
  healthy: MAVSDK then reports ``is_global_position_ok = False``, ``is_local_position_ok =
  True`` (it ORs GPS, flow and vision), ``is_home_position_ok = False``; ``health_all_ok`` is
  False, which does not stop ``arm()``;
* unchanged: HEARTBEAT, ATTITUDE, ATTITUDE_QUATERNION, EXTENDED_SYS_STATE, ALTITUDE (relative,
  local and AMSL from the barometer), VFR_HUD (heading, ground speed, climb), BATTERY_STATUS,
  MISSION_CURRENT, SYSTEM_TIME, STATUSTEXT.

So with MAVSDK a GPS-denied client reads altitude from ``telemetry.altitude()``, heading from
``attitude_euler().yaw_deg`` or ``fixedwing_metrics().heading_deg``, velocity from
``position_velocity_ned().velocity`` (its ``position.north_m/east_m`` are NaN), and MAVSDK's
``position()`` never fires. :func:`carries_horizontal_position` is the one definition of a
"position-bearing" message; the endpoint counts every one it sends.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from uasnav.frames import (
    GeoReference,
    euler_rpy_from_quat_wxyz,
    frd_from_flu,
    ned_from_enu,
    quat_ned_frd_from_enu_flu,
    rotation_matrix_from_quat_wxyz,
)
from uasnav.sim.commander import CommanderStatus
from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.sensor_model import (
    gyro_frd_rad_s,
    magnetic_field_frd_gauss,
    pressure_hpa,
    specific_force_frd_m_s2,
    temperature_degc,
)
from uasnav.sim.state import VehicleState

M = mavlink2
UINT16_MAX = 65535
INT16_MAX = 32767

# PX4 ONBOARD-mode rates on the API link, trimmed to what a Python simulator can afford.
API_LINK_RATES_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 5.0,
    "EXTENDED_SYS_STATE": 5.0,
    "ATTITUDE": 50.0,
    "ATTITUDE_QUATERNION": 50.0,
    "GLOBAL_POSITION_INT": 50.0,
    "LOCAL_POSITION_NED": 30.0,
    "ODOMETRY": 30.0,
    "ALTITUDE": 10.0,
    "VFR_HUD": 4.0,
    "GPS_RAW_INT": 5.0,
    "HOME_POSITION": 0.5,
    "BATTERY_STATUS": 0.5,
    "MISSION_CURRENT": 1.0,
    "SYSTEM_TIME": 1.0,
    "ORBIT_EXECUTION_STATUS": 2.0,
}
# PX4 NORMAL-mode (ground station) rates.
GCS_LINK_RATES_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "ATTITUDE": 15.0,
    "ATTITUDE_QUATERNION": 5.0,
    "GLOBAL_POSITION_INT": 5.0,
    "LOCAL_POSITION_NED": 1.0,
    "ALTITUDE": 1.0,
    "VFR_HUD": 4.0,
    "GPS_RAW_INT": 1.0,
    "HOME_POSITION": 0.5,
    "BATTERY_STATUS": 0.5,
    "MISSION_CURRENT": 1.0,
    "SYSTEM_TIME": 1.0,
    "ORBIT_EXECUTION_STATUS": 2.0,
}

# Messages that would reveal a horizontal position: never built without GPS.
GPS_ONLY_MESSAGES = frozenset(
    {"GLOBAL_POSITION_INT", "HOME_POSITION", "ODOMETRY", "GPS_GLOBAL_ORIGIN", "ORBIT_EXECUTION_STATUS"}
)
# Streamed only in some state (Orbit mode): absent from a stream count of a vehicle that is not in it.
CONDITIONAL_MESSAGES = frozenset({"ORBIT_EXECUTION_STATUS"})
# The fastest stream an endpoint without a physics rate streams (the simulator gives its
# physics rate: a stream faster than the control cycle samples the cycle's physics ticks).
MAX_STREAM_RATE_HZ = 240.0

_GPS = M.MAV_SYS_STATUS_SENSOR_GPS
_FLOW = M.MAV_SYS_STATUS_SENSOR_OPTICAL_FLOW
_SENSORS_BASE = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_PREARM_CHECK
)

# AUTOPILOT_VERSION: what the vehicle implements (no FTP: GCSs would use it for parameters).
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE  # INT32 params travel bytewise, as PX4's
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
# PX4 encoding major<<24 | minor<<16 | patch<<8 | type (0xFF: release): report v1.15.0.
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 0xFF


def carries_horizontal_position(msg: mavlink2.MAVLink_message) -> bool:
    """Whether a message tells a horizontal position (the GPS-denied proof counts these)."""
    kind = msg.get_type()
    if kind in ("GLOBAL_POSITION_INT", "HOME_POSITION", "GPS_GLOBAL_ORIGIN", "HIL_STATE_QUATERNION"):
        return True
    if kind in ("GLOBAL_POSITION_INT_COV", "HIL_GPS", "ORBIT_EXECUTION_STATUS"):
        return True
    if kind in ("LOCAL_POSITION_NED", "ODOMETRY", "LOCAL_POSITION_NED_COV"):
        return math.isfinite(msg.x) or math.isfinite(msg.y)
    if kind in ("GPS_RAW_INT", "GPS2_RAW"):
        return int(msg.fix_type) >= 2
    return False


@dataclass(frozen=True)
class TelemetryContext:
    state: VehicleState
    status: CommanderStatus
    georef: GeoReference


class TelemetrySnapshot:
    """Everything the messages need from one state, converted once (lazily)."""

    def __init__(self, ctx: TelemetryContext) -> None:
        self.ctx = ctx
        self.state = ctx.state
        self.status = ctx.status
        self.time_boot_ms = int(ctx.state.time_s * 1000.0) & 0xFFFFFFFF
        self.time_usec = int(ctx.state.time_s * 1e6)

    @cached_property
    def position_ned_m(self) -> np.ndarray:
        return ned_from_enu(self.state.position_enu_m)

    @cached_property
    def velocity_ned_m_s(self) -> np.ndarray:
        return ned_from_enu(self.state.velocity_enu_m_s)

    @cached_property
    def quat_ned_frd_wxyz(self) -> np.ndarray:
        return quat_ned_frd_from_enu_flu(self.state.quat_enu_flu_wxyz)

    @cached_property
    def euler_rpy_rad(self) -> tuple[float, float, float]:
        return euler_rpy_from_quat_wxyz(self.quat_ned_frd_wxyz)

    @cached_property
    def rates_frd_rad_s(self) -> np.ndarray:
        return frd_from_flu(self.state.angular_velocity_flu_rad_s)

    @cached_property
    def geodetic(self) -> tuple[float, float, float]:
        return self.ctx.georef.geodetic_from_enu_point(*self.state.position_enu_m)

    @cached_property
    def home_geodetic(self) -> tuple[float, float, float]:
        return self.ctx.georef.geodetic_from_enu_point(*self.status.home_enu_m)

    @property
    def altitude_amsl_m(self) -> float:
        return self.ctx.georef.altitude_m + self.state.position_enu_m[2]

    @property
    def relative_altitude_m(self) -> float:
        return self.state.position_enu_m[2] - self.status.home_enu_m[2]

    @property
    def heading_ned_rad(self) -> float:
        return self.euler_rpy_rad[2] % (2.0 * math.pi)


def _base_mode(status: CommanderStatus) -> int:
    mode = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if status.armed:
        mode |= M.MAV_MODE_FLAG_SAFETY_ARMED
    if status.mode.is_auto or status.mode is Px4Mode.OFFBOARD:
        mode |= (
            M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        )
    elif status.mode in (Px4Mode.POSCTL, Px4Mode.ALTCTL):
        mode |= M.MAV_MODE_FLAG_STABILIZE_ENABLED
    return mode


def heartbeat(mav: mavlink2.MAVLink, status: CommanderStatus) -> mavlink2.MAVLink_message:
    if status.failsafe is not None and status.armed:
        system_status = M.MAV_STATE_CRITICAL
    else:
        system_status = M.MAV_STATE_ACTIVE if status.armed else M.MAV_STATE_STANDBY
    return mav.heartbeat_encode(
        M.MAV_TYPE_QUADROTOR,
        M.MAV_AUTOPILOT_PX4,
        _base_mode(status),
        status.mode.custom_mode,
        system_status,
        3,
    )


def autopilot_version(mav: mavlink2.MAVLink) -> mavlink2.MAVLink_message:
    return mav.autopilot_version_encode(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x26AC, 0x0011, 0x5541534E4156
    )


def build(mav: mavlink2.MAVLink, name: str, snap: TelemetrySnapshot) -> mavlink2.MAVLink_message | None:
    """The message ``name`` for this snapshot; None when the vehicle does not send it now."""
    if not snap.status.global_position_valid and name in GPS_ONLY_MESSAGES:
        return None
    builder = _BUILDERS.get(name)
    return builder(mav, snap) if builder is not None else None


def buildable(name: str) -> bool:
    return name in _BUILDERS


def _sys_status(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    present = _SENSORS_BASE | _GPS
    if s.status.gps_enabled:
        enabled = health = present
        if not s.status.gps_fix:  # GPS failed (failure injection): present and enabled, not healthy
            health = present & ~_GPS
    else:
        present |= _FLOW
        enabled = present & ~_GPS
        health = enabled
    voltage = s.state.battery_voltage_v
    voltage_mv = int(voltage * 1000.0) if math.isfinite(voltage) else UINT16_MAX
    remaining = round(max(0.0, min(1.0, s.state.battery_remaining)) * 100)
    return mav.sys_status_encode(
        present, enabled, health, 250, min(voltage_mv, UINT16_MAX), -1, remaining, 0, 0, 0, 0, 0, 0
    )


def _extended_sys_state(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    return mav.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, int(s.status.landed_state))


def _attitude(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    roll, pitch, yaw = s.euler_rpy_rad
    p, q, r = s.rates_frd_rad_s
    return mav.attitude_encode(s.time_boot_ms, roll, pitch, yaw, float(p), float(q), float(r))


def _attitude_quaternion(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    w, x, y, z = (float(v) for v in s.quat_ned_frd_wxyz)
    p, q, r = s.rates_frd_rad_s
    return mav.attitude_quaternion_encode(s.time_boot_ms, w, x, y, z, float(p), float(q), float(r), [0.0] * 4)


def _global_position_int(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    lat, lon, _ = s.geodetic
    vn, ve, vd = s.velocity_ned_m_s
    hdg = round(math.degrees(s.heading_ned_rad) * 100.0) % 36000
    return mav.global_position_int_encode(
        s.time_boot_ms,
        round(lat * 1e7),
        round(lon * 1e7),
        round(s.altitude_amsl_m * 1000.0),
        round(s.relative_altitude_m * 1000.0),
        round(float(vn) * 100.0),
        round(float(ve) * 100.0),
        round(float(vd) * 100.0),
        hdg,
    )


def _highres_imu(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    """IMU, magnetometer and barometer as PX4 streams them (``sensor_model.py``; FRD, SI, gauss, hPa)."""
    ax, ay, az = specific_force_frd_m_s2(s.state)
    gx, gy, gz = gyro_frd_rad_s(s.state)
    mx, my, mz = magnetic_field_frd_gauss(s.state, s.ctx.georef.latitude_deg)
    altitude = s.altitude_amsl_m
    updated = 0x1FFF  # accel, gyro, mag (3 each), abs and diff pressure, pressure altitude, temperature
    return mav.highres_imu_encode(
        s.time_usec, ax, ay, az, gx, gy, gz, mx, my, mz, pressure_hpa(altitude), 0.0, altitude,
        temperature_degc(altitude), updated, 0,
    )  # fmt: skip


def _orbit_execution_status(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message | None:
    """While orbiting: the circle (radius signed: + clockwise), its centre and altitude (PX4 sends it)."""
    orbit = s.status.orbit
    if orbit is None:
        return None
    lat, lon, _ = s.ctx.georef.geodetic_from_enu_point(orbit.center_enu_m[0], orbit.center_enu_m[1], 0.0)
    radius = orbit.radius_m if orbit.clockwise else -orbit.radius_m
    return mav.orbit_execution_status_encode(
        s.time_usec, radius, M.MAV_FRAME_GLOBAL, round(lat * 1e7), round(lon * 1e7),
        s.ctx.georef.altitude_m + orbit.up_m,
    )  # fmt: skip


def _local_position_ned(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    x, y, z = (float(v) for v in s.position_ned_m)
    if not s.status.gps_enabled:
        x = y = math.nan
    vx, vy, vz = (float(v) for v in s.velocity_ned_m_s)
    return mav.local_position_ned_encode(s.time_boot_ms, x, y, z, vx, vy, vz)


def _odometry(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    x, y, z = (float(v) for v in s.position_ned_m)
    r_ned_frd = rotation_matrix_from_quat_wxyz(s.quat_ned_frd_wxyz)
    v_frd = r_ned_frd.T @ s.velocity_ned_m_s
    p, q, r = s.rates_frd_rad_s
    nan21 = [math.nan] * 21
    return mav.odometry_encode(
        s.time_usec,
        M.MAV_FRAME_LOCAL_NED,
        M.MAV_FRAME_BODY_FRD,
        x,
        y,
        z,
        [float(v) for v in s.quat_ned_frd_wxyz],
        float(v_frd[0]),
        float(v_frd[1]),
        float(v_frd[2]),
        float(p),
        float(q),
        float(r),
        nan21,
        nan21,
        0,
        M.MAV_ESTIMATOR_TYPE_NAIVE,
        100,
    )


def _altitude(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    up = s.state.position_enu_m[2]
    return mav.altitude_encode(
        s.time_usec, s.altitude_amsl_m, s.altitude_amsl_m, up, s.relative_altitude_m, up, up
    )


def _vfr_hud(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    vn, ve, vd = (float(v) for v in s.velocity_ned_m_s)
    ground_speed = math.hypot(vn, ve)
    heading_deg = round(math.degrees(s.heading_ned_rad)) % 360
    throttle = 0
    motors = s.state.motor_speeds_rad_s
    if motors and s.status.armed:
        throttle = min(100, int(sum(motors) / len(motors) / 10.0))
    return mav.vfr_hud_encode(ground_speed, ground_speed, heading_deg, throttle, s.altitude_amsl_m, -vd)


def _gps_raw_int(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    if not s.status.gps_fix:
        return mav.gps_raw_int_encode(
            s.time_usec, M.GPS_FIX_TYPE_NO_GPS, 0, 0, 0, UINT16_MAX, UINT16_MAX, UINT16_MAX, UINT16_MAX, 0
        )
    lat, lon, _ = s.geodetic
    vn, ve, _ = (float(v) for v in s.velocity_ned_m_s)
    speed = math.hypot(vn, ve)
    cog = round(math.degrees(math.atan2(ve, vn)) * 100.0) % 36000 if speed > 0.2 else UINT16_MAX
    return mav.gps_raw_int_encode(
        s.time_usec,
        M.GPS_FIX_TYPE_3D_FIX,
        round(lat * 1e7),
        round(lon * 1e7),
        round(s.altitude_amsl_m * 1000.0),
        80,
        120,
        round(speed * 100.0),
        cog,
        12,
    )


def _home_position(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    lat, lon, _ = s.home_geodetic
    hx, hy, hz = (float(v) for v in ned_from_enu(s.status.home_enu_m))
    alt_mm = round((s.ctx.georef.altitude_m + s.status.home_enu_m[2]) * 1000.0)
    return mav.home_position_encode(
        round(lat * 1e7),
        round(lon * 1e7),
        alt_mm,
        hx,
        hy,
        hz,
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        s.time_usec,
    )


def _battery_status(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    voltage = s.state.battery_voltage_v
    voltages = [UINT16_MAX] * 10
    if math.isfinite(voltage):
        voltages[0] = min(int(voltage * 1000.0), UINT16_MAX - 1)
    remaining = round(max(0.0, min(1.0, s.state.battery_remaining)) * 100)
    return mav.battery_status_encode(
        0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, INT16_MAX, voltages, -1, -1, -1, remaining
    )


def _mission_current(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    st = s.status
    in_mission = 1 if st.mode is Px4Mode.AUTO_MISSION else 0
    return mav.mission_current_encode(st.mission_current, st.mission_count, int(st.mission_state), in_mission)


def _system_time(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    return mav.system_time_encode(int(time.time() * 1e6), s.time_boot_ms)


def _heartbeat(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    return heartbeat(mav, s.status)


def _autopilot_version(mav: mavlink2.MAVLink, s: TelemetrySnapshot) -> mavlink2.MAVLink_message:
    return autopilot_version(mav)


_BUILDERS = {
    "HEARTBEAT": _heartbeat,
    "SYS_STATUS": _sys_status,
    "EXTENDED_SYS_STATE": _extended_sys_state,
    "ATTITUDE": _attitude,
    "ATTITUDE_QUATERNION": _attitude_quaternion,
    "GLOBAL_POSITION_INT": _global_position_int,
    "LOCAL_POSITION_NED": _local_position_ned,
    "ODOMETRY": _odometry,
    "ALTITUDE": _altitude,
    "VFR_HUD": _vfr_hud,
    "GPS_RAW_INT": _gps_raw_int,
    "HOME_POSITION": _home_position,
    "BATTERY_STATUS": _battery_status,
    "MISSION_CURRENT": _mission_current,
    "SYSTEM_TIME": _system_time,
    "AUTOPILOT_VERSION": _autopilot_version,
    "HIGHRES_IMU": _highres_imu,
    "ORBIT_EXECUTION_STATUS": _orbit_execution_status,
}


def message_name(msg_id: int) -> str | None:
    """The message name of a MAVLink id (for SET_MESSAGE_INTERVAL / REQUEST_MESSAGE)."""
    cls = M.mavlink_map.get(int(msg_id))
    return None if cls is None else str(cls.msgname)


__all__ = [
    "API_LINK_RATES_HZ",
    "CAPABILITIES",
    "CONDITIONAL_MESSAGES",
    "GCS_LINK_RATES_HZ",
    "GPS_ONLY_MESSAGES",
    "TelemetryContext",
    "TelemetrySnapshot",
    "autopilot_version",
    "build",
    "buildable",
    "carries_horizontal_position",
    "heartbeat",
    "message_name",
]
