"""The flight's ULog (``flight.ulg``): the topics Flight Review and pyulog users read first, PX4's names.

Written beside ``flight.tlog`` whenever the simulator has a log directory, from start-up to
shutdown (PX4 SITL's ``SDLOG_MODE`` 1 logs from boot). Topics, with PX4's field names and frames
(NED, FRD, SI units) and about the intervals of PX4's default logger profile:

=============================  ========  ===================================================
topic                          rate      what
=============================  ========  ===================================================
vehicle_local_position         10 Hz     x, y, z (NED from the EKF origin), vx, vy, vz, ax..,
                                         heading, ref_lat/ref_lon/ref_alt, validity flags
vehicle_global_position        5 Hz      lat, lon, alt (AMSL)
vehicle_attitude               20 Hz     q (NED <- FRD, w x y z)
vehicle_local_position_setpoint 10 Hz    x, y, z, vx, vy, vz, yaw of the controller's setpoint
vehicle_status                 2 Hz and  nav_state (PX4's NAVIGATION_STATE), arming_state, failsafe
                               on change
actuator_motors                10 Hz     control[12]: each rotor's thrust, 0..1 of its maximum
actuator_outputs               10 Hz     output[16]: the same as PWM microseconds (1000..2000)
sensor_combined                30 Hz     gyro_rad (FRD), accelerometer_m_s2 (specific force, FRD)
battery_status                 5 Hz      voltage_v, current_a, remaining, discharged_mah, warning
=============================  ========  ===================================================

The vehicle's STATUSTEXTs are logged as ULog strings (``L``), the parameters at start as ``P``.
Timestamps are microseconds of simulation time since start-up.
"""

from __future__ import annotations

import math
from pathlib import Path

from uasnav.frames import (
    GeoReference,
    euler_rpy_from_quat_wxyz,
    ned_from_enu,
    quat_ned_frd_from_enu_flu,
    yaw_ned_from_enu,
)
from uasnav.sim.commander import CommanderStatus
from uasnav.sim.failsafes import battery_level
from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.px4_params import ParamStore, ParamType
from uasnav.sim.sensor_model import gyro_frd_rad_s, specific_force_frd_m_s2
from uasnav.sim.state import TrajectorySetpoint, VehicleState
from uasnav.sim.ulog_writer import ULogWriter

#: PX4's vehicle_status.nav_state values (NAVIGATION_STATE_*)
NAV_STATES: dict[Px4Mode, int] = {
    Px4Mode.MANUAL: 0,
    Px4Mode.ALTCTL: 1,
    Px4Mode.POSCTL: 2,
    Px4Mode.AUTO_MISSION: 3,
    Px4Mode.AUTO_LOITER: 4,
    Px4Mode.AUTO_RTL: 5,
    Px4Mode.ACRO: 10,
    Px4Mode.OFFBOARD: 14,
    Px4Mode.STABILIZED: 15,
    Px4Mode.AUTO_TAKEOFF: 17,
    Px4Mode.AUTO_LAND: 18,
    Px4Mode.AUTO_FOLLOW_TARGET: 19,
    Px4Mode.ORBIT: 21,
    Px4Mode.AUTO_READY: 4,
}
ARMING_STATE_DISARMED, ARMING_STATE_ARMED = 1, 2
VEHICLE_TYPE_ROTARY_WING = 1
PWM_MIN_US, PWM_MAX_US, PWM_DISARMED_US = 1000.0, 2000.0, 900.0

F, D, U8, U16, U32, U64, B = "float", "double", "uint8_t", "uint16_t", "uint32_t", "uint64_t", "bool"
TOPICS: dict[str, list[tuple[str, str]]] = {
    "vehicle_local_position": [
        (U64, "timestamp"), (U64, "timestamp_sample"), (U64, "ref_timestamp"), (D, "ref_lat"), (D, "ref_lon"),
        (F, "x"), (F, "y"), (F, "z"), (F, "vx"), (F, "vy"), (F, "vz"), (F, "z_deriv"),
        (F, "ax"), (F, "ay"), (F, "az"), (F, "heading"), (F, "ref_alt"), (F, "dist_bottom"),
        (F, "eph"), (F, "epv"), (F, "evh"), (F, "evv"), (F, "vxy_max"), (F, "vz_max"),
        (B, "xy_valid"), (B, "z_valid"), (B, "v_xy_valid"), (B, "v_z_valid"), (B, "xy_global"),
        (B, "z_global"), (B, "dist_bottom_valid"), (B, "heading_good_for_control"), (B, "dead_reckoning"),
    ],
    "vehicle_global_position": [
        (U64, "timestamp"), (U64, "timestamp_sample"), (D, "lat"), (D, "lon"), (F, "alt"),
        (F, "alt_ellipsoid"), (F, "eph"), (F, "epv"), (F, "terrain_alt"), (B, "terrain_alt_valid"),
        (B, "dead_reckoning"),
    ],
    "vehicle_attitude": [
        (U64, "timestamp"), (U64, "timestamp_sample"), (F + "[4]", "q"), (F + "[4]", "delta_q_reset"),
        (U8, "quat_reset_counter"),
    ],
    "vehicle_local_position_setpoint": [
        (U64, "timestamp"), (F, "x"), (F, "y"), (F, "z"), (F, "vx"), (F, "vy"), (F, "vz"),
        (F + "[3]", "acceleration"), (F + "[3]", "thrust"), (F, "yaw"), (F, "yawspeed"),
    ],
    "vehicle_status": [
        (U64, "timestamp"), (U64, "armed_time"), (U64, "takeoff_time"), (U64, "nav_state_timestamp"),
        (U8, "arming_state"), (U8, "nav_state"), (U8, "nav_state_user_intention"), (U8, "vehicle_type"),
        (U8, "system_type"), (U8, "system_id"), (U8, "component_id"), (B, "failsafe"),
        (B, "gcs_connection_lost"), (B, "is_vtol"),
    ],
    "actuator_motors": [
        (U64, "timestamp"), (U64, "timestamp_sample"), (U16, "reversible_flags"), (F + "[12]", "control"),
    ],
    "actuator_outputs": [(U64, "timestamp"), (U32, "noutputs"), (F + "[16]", "output")],
    "sensor_combined": [
        (U64, "timestamp"), (F + "[3]", "gyro_rad"), (U32, "gyro_integral_dt"),
        ("int32_t", "accelerometer_timestamp_relative"), (F + "[3]", "accelerometer_m_s2"),
        (U32, "accelerometer_integral_dt"), (U8, "accelerometer_clipping"), (U8, "gyro_clipping"),
        (U8, "accel_calibration_count"), (U8, "gyro_calibration_count"),
    ],
    "battery_status": [
        (U64, "timestamp"), (F, "voltage_v"), (F, "current_a"), (F, "current_average_a"),
        (F, "discharged_mah"), (F, "remaining"), (F, "scale"), (F, "time_remaining_s"), (F, "temperature"),
        (U16, "capacity"), (U8, "cell_count"), (U8, "source"), (U8, "priority"), (U8, "warning"),
        (B, "connected"),
    ],
}  # fmt: skip
RATES_HZ = {
    "vehicle_local_position": 10.0,
    "vehicle_global_position": 5.0,
    "vehicle_attitude": 20.0,
    "vehicle_local_position_setpoint": 10.0,
    "vehicle_status": 2.0,
    "actuator_motors": 10.0,
    "actuator_outputs": 10.0,
    "sensor_combined": 30.0,
    "battery_status": 5.0,
}


def _us(time_s: float) -> int:
    return max(0, round(time_s * 1e6))


def _f(value: float) -> float:
    return float(value) if math.isfinite(value) else math.nan


class FlightULog:
    """The simulator's ULog (see the module docstring): :meth:`record` once per control cycle."""

    def __init__(
        self,
        path: str | Path,
        params: ParamStore,
        georef: GeoReference,
        *,
        max_rotor_speed_rad_s: float,
        battery_capacity_mah: float,
        cell_count: int,
        software_version: str,
    ) -> None:
        self.path = Path(path)
        self.params = params
        self.georef = georef
        self.max_rotor_speed_rad_s = max_rotor_speed_rad_s
        self.battery_capacity_mah = battery_capacity_mah
        self.cell_count = cell_count
        self.writer = writer = ULogWriter(self.path)
        for name, fields in TOPICS.items():
            writer.add_format(name, fields)
        writer.add_info("sys_name", "PX4")
        writer.add_info("ver_hw", "PX4_SITL")
        writer.add_info("ver_sw", "0" * 40)
        writer.add_info("ver_sw_release", software_version)
        writer.add_info("sys_os_name", "Linux")
        writer.add_info("sys_toolchain", "uasnav")
        writer.add_info("sys_uuid", "uasnav-sim")
        for _, spec, value in params:
            writer.add_parameter(spec.name, value, is_int=spec.type is ParamType.INT32)
        self._ids = {name: writer.subscribe(name) for name in TOPICS}
        self._next_s = dict.fromkeys(TOPICS, 0.0)
        self._last_status_key: tuple[object, ...] | None = None
        self._armed_time_us = 0
        self._takeoff_time_us = 0
        self._mode_time_us = 0
        self._mode: Px4Mode | None = None

    def _due(self, name: str, time_s: float) -> bool:
        if time_s + 1e-9 < self._next_s[name]:
            return False
        self._next_s[name] = time_s + 1.0 / RATES_HZ[name]
        return True

    def log_text(self, severity: int, time_s: float, text: str) -> None:
        self.writer.log(severity, _us(time_s), text)

    def record(
        self, state: VehicleState, status: CommanderStatus, setpoint: TrajectorySetpoint | None
    ) -> None:
        t = state.time_s
        ts = _us(t)
        w = self.writer
        ids = self._ids
        n, e, d = (float(v) for v in ned_from_enu(state.position_enu_m))
        vn, ve, vd = (float(v) for v in ned_from_enu(state.velocity_enu_m_s))
        if self._due("vehicle_attitude", t):
            q = [float(v) for v in quat_ned_frd_from_enu_flu(state.quat_enu_flu_wxyz)]
            w.write(ids["vehicle_attitude"], {
                "timestamp": ts, "timestamp_sample": ts, "q": q, "delta_q_reset": [0.0] * 4,
                "quat_reset_counter": 0,
            })  # fmt: skip
        if self._due("vehicle_local_position", t):
            an, ae, ad = (float(v) for v in ned_from_enu(state.acceleration_enu_m_s2))
            yaw_enu = euler_rpy_from_quat_wxyz(state.quat_enu_flu_wxyz)[2]
            # GPS-denied: no horizontal position, here either (the log can be downloaded over MAVLink).
            xy = status.gps_enabled
            w.write(ids["vehicle_local_position"], {
                "timestamp": ts, "timestamp_sample": ts, "ref_timestamp": 0,
                "ref_lat": self.georef.latitude_deg, "ref_lon": self.georef.longitude_deg,
                "x": n if xy else math.nan, "y": e if xy else math.nan, "z": d, "vx": vn, "vy": ve, "vz": vd,
                "z_deriv": vd, "ax": an, "ay": ae, "az": ad, "heading": yaw_ned_from_enu(yaw_enu),
                "ref_alt": self.georef.altitude_m, "dist_bottom": -d + status.home_enu_m[2],
                "eph": 0.5 if xy else 1000.0, "epv": 0.5, "evh": 0.1, "evv": 0.1, "vxy_max": math.inf,
                "vz_max": math.inf, "xy_valid": xy, "z_valid": True, "v_xy_valid": True, "v_z_valid": True,
                "xy_global": status.global_position_valid, "z_global": True, "dist_bottom_valid": True,
                "heading_good_for_control": True, "dead_reckoning": xy and not status.gps_fix,
            })  # fmt: skip
        if status.global_position_valid and self._due("vehicle_global_position", t):
            lat, lon, alt = self.georef.geodetic_from_enu_point(*state.position_enu_m)
            w.write(ids["vehicle_global_position"], {
                "timestamp": ts, "timestamp_sample": ts, "lat": lat, "lon": lon, "alt": alt,
                "alt_ellipsoid": alt, "eph": 0.5, "epv": 0.5, "terrain_alt": self.georef.altitude_m,
                "terrain_alt_valid": True, "dead_reckoning": not status.gps_fix,
            })  # fmt: skip
        if setpoint is not None and self._due("vehicle_local_position_setpoint", t):
            sx, sy, sz = (float(v) for v in ned_from_enu(setpoint.position_enu_m))
            svx, svy, svz = (float(v) for v in ned_from_enu(setpoint.velocity_enu_m_s))
            acc = [float(v) for v in ned_from_enu(setpoint.acceleration_enu_m_s2)]
            yaw = yaw_ned_from_enu(setpoint.yaw_enu_rad) if math.isfinite(setpoint.yaw_enu_rad) else math.nan
            w.write(ids["vehicle_local_position_setpoint"], {
                "timestamp": ts, "x": sx, "y": sy, "z": sz, "vx": svx, "vy": svy, "vz": svz,
                "acceleration": acc, "thrust": [math.nan] * 3, "yaw": yaw,
                "yawspeed": -setpoint.yaw_rate_rad_s if math.isfinite(setpoint.yaw_rate_rad_s) else math.nan,
            })  # fmt: skip
        self._status(state, status, ts)
        if self._due("actuator_motors", t):
            controls = [
                min(1.0, (speed / self.max_rotor_speed_rad_s) ** 2) if status.armed else 0.0
                for speed in state.motor_speeds_rad_s
            ]
            w.write(ids["actuator_motors"], {
                "timestamp": ts, "timestamp_sample": ts, "reversible_flags": 0,
                "control": controls + [math.nan] * (12 - len(controls)),
            })  # fmt: skip
            pwm = [
                PWM_MIN_US + c * (PWM_MAX_US - PWM_MIN_US) if status.armed else PWM_DISARMED_US
                for c in controls
            ]
            self._next_s["actuator_outputs"] = self._next_s["actuator_motors"]
            w.write(ids["actuator_outputs"], {
                "timestamp": ts, "noutputs": len(pwm), "output": pwm + [0.0] * (16 - len(pwm)),
            })  # fmt: skip
        if self._due("sensor_combined", t):
            dt_us = round(1e6 / RATES_HZ["sensor_combined"])
            w.write(ids["sensor_combined"], {
                "timestamp": ts, "gyro_rad": list(gyro_frd_rad_s(state)), "gyro_integral_dt": dt_us,
                "accelerometer_timestamp_relative": 0, "accelerometer_m_s2": list(specific_force_frd_m_s2(state)),
                "accelerometer_integral_dt": dt_us, "accelerometer_clipping": 0, "gyro_clipping": 0,
                "accel_calibration_count": 0, "gyro_calibration_count": 0,
            })  # fmt: skip
        if self._due("battery_status", t):
            remaining = max(0.0, min(1.0, state.battery_remaining))
            w.write(ids["battery_status"], {
                "timestamp": ts, "voltage_v": _f(state.battery_voltage_v), "current_a": _f(state.battery_current_a),
                "current_average_a": _f(state.battery_current_a),
                "discharged_mah": (1.0 - remaining) * self.battery_capacity_mah, "remaining": remaining,
                "scale": 1.0, "time_remaining_s": math.nan, "temperature": math.nan,
                "capacity": min(int(self.battery_capacity_mah), 0xFFFF), "cell_count": self.cell_count,
                "source": 0, "priority": 0, "warning": int(battery_level(self.params, remaining)) - 1, "connected": True,
            })  # fmt: skip

    def _status(self, state: VehicleState, status: CommanderStatus, ts: int) -> None:
        if status.mode is not self._mode:
            self._mode, self._mode_time_us = status.mode, ts
        if status.armed and self._armed_time_us == 0:
            self._armed_time_us = ts
        if not status.armed:
            self._armed_time_us = 0
            self._takeoff_time_us = 0
        elif not state.on_ground and self._takeoff_time_us == 0:
            self._takeoff_time_us = ts
        key = (status.armed, status.mode, status.failsafe is not None)
        changed = key != self._last_status_key
        if not self._due("vehicle_status", state.time_s) and not changed:
            return
        self._last_status_key = key
        nav = NAV_STATES.get(status.mode, 4)
        self.writer.write(self._ids["vehicle_status"], {
            "timestamp": ts, "armed_time": self._armed_time_us, "takeoff_time": self._takeoff_time_us,
            "nav_state_timestamp": self._mode_time_us,
            "arming_state": ARMING_STATE_ARMED if status.armed else ARMING_STATE_DISARMED,
            "nav_state": nav, "nav_state_user_intention": nav, "vehicle_type": VEHICLE_TYPE_ROTARY_WING,
            "system_type": 2, "system_id": 1, "component_id": 1, "failsafe": status.failsafe is not None,
            "gcs_connection_lost": status.failsafe == "data link lost", "is_vtol": False,
        })  # fmt: skip

    def flush(self) -> None:
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


__all__ = ["NAV_STATES", "RATES_HZ", "TOPICS", "FlightULog"]
