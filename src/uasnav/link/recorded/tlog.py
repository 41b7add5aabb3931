"""MAVLink telemetry logs (``.tlog``: QGroundControl, MAVProxy, PX4 and the project's own).

Each record is an 8-byte big-endian timestamp (microseconds since the Unix epoch) and one raw
MAVLink v1/v2 frame; pymavlink's own log reader parses them. The vehicle is the first system
whose HEARTBEAT names an autopilot; its messages give:

* ``ATTITUDE``: roll, pitch, yaw (rad, FRD in NED);
* ``GLOBAL_POSITION_INT``: latitude/longitude (1e-7 deg), the height above home
  (``relative_alt``, mm) and the ground velocity (cm/s) — absent from a GPS-denied flight;
* ``LOCAL_POSITION_NED``: the velocity, and ``-z`` as the height when nothing better exists;
* ``ALTITUDE``: ``altitude_relative`` (m above home);
* ``DISTANCE_SENSOR`` facing down: the height above the ground (preferred);
* ``GIMBAL_DEVICE_ATTITUDE_STATUS``: the gimbal's attitude (its yaw in the vehicle's frame unless
  the flags say earth frame);
* ``HOME_POSITION``: the origin.

Times are the vehicle's ``time_boot_ms`` (the log's clock for replay), not the records' wall time.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

from uasnav.errors import ConfigError
from uasnav.frames import euler_rpy_from_quat_wxyz, wrap_angle_rad
from uasnav.link.recorded.flight_log import FlightLog, check_log_file

logger = logging.getLogger(__name__)

#: messages read at most (a 1 h log at 50 Hz ATTITUDE is ~2 M messages in all)
MAX_MESSAGES = 20_000_000
_TYPES = [
    "HEARTBEAT",
    "ATTITUDE",
    "GLOBAL_POSITION_INT",
    "LOCAL_POSITION_NED",
    "ALTITUDE",
    "DISTANCE_SENSOR",
    "GIMBAL_DEVICE_ATTITUDE_STATUS",
    "HOME_POSITION",
]
_AUTOPILOT_INVALID = 8
_SENSOR_DOWN = 25  # MAV_SENSOR_ROTATION_PITCH_270
_GIMBAL_YAW_LOCK = 16
_GIMBAL_YAW_IN_EARTH_FRAME = 64


def read_tlog_flight(path: str | Path, *, max_messages: int = MAX_MESSAGES) -> FlightLog:
    """The vehicle's channels of a tlog (module docstring)."""
    from pymavlink import mavutil

    file = check_log_file(path)
    try:
        connection = mavutil.mavlink_connection(str(file), dialect="common", robust_parsing=True)
    except Exception as error:  # pymavlink raises anything on a file it cannot map
        raise ConfigError(f"telemetry {str(file)!r} is not a MAVLink tlog: {error}") from None
    columns: dict[str, tuple[list[float], list[float]]] = {}

    def put(name: str, time_s: float, value: float) -> None:
        times, values = columns.setdefault(name, ([], []))
        times.append(time_s)
        values.append(value)

    vehicle: int | None = None
    gimbal: list[tuple[float, float, float, float, bool]] = []
    origin = None
    count = 0
    try:
        while count < max_messages:
            msg = connection.recv_match(type=_TYPES, blocking=False)
            if msg is None:
                break
            count += 1
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                if vehicle is None and int(msg.autopilot) != _AUTOPILOT_INVALID:
                    vehicle = msg.get_srcSystem()
                continue
            if vehicle is None or msg.get_srcSystem() != vehicle:
                continue
            if kind == "HOME_POSITION":
                origin = (msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3)
                continue
            t = float(msg.time_boot_ms) / 1000.0 if hasattr(msg, "time_boot_ms") else math.nan
            if kind == "ATTITUDE":
                put("roll_rad", t, msg.roll)
                put("pitch_rad", t, msg.pitch)
                put("yaw_ned_rad", t, msg.yaw)
            elif kind == "GLOBAL_POSITION_INT":
                if msg.lat != 0 or msg.lon != 0:
                    put("latitude_deg", t, msg.lat / 1e7)
                    put("longitude_deg", t, msg.lon / 1e7)
                put("height_global", t, msg.relative_alt / 1000.0)
                put("velocity_north_m_s", t, msg.vx / 100.0)
                put("velocity_east_m_s", t, msg.vy / 100.0)
            elif kind == "LOCAL_POSITION_NED":
                put("height_local", t, -msg.z)
                put("velocity_north_local", t, msg.vx)
                put("velocity_east_local", t, msg.vy)
            elif kind == "ALTITUDE":
                # time_usec is since boot here; a Unix time (> ~30 years of uptime) cannot be aligned.
                t_alt = float(msg.time_usec) / 1e6
                if t_alt < 1e9:
                    put("height_altitude", t_alt, msg.altitude_relative)
            elif kind == "DISTANCE_SENSOR":
                if int(msg.orientation) == _SENSOR_DOWN and msg.current_distance > 0:
                    put("height_range", t, msg.current_distance / 100.0)
            elif kind == "GIMBAL_DEVICE_ATTITUDE_STATUS":
                roll, pitch, yaw = euler_rpy_from_quat_wxyz(list(msg.q))
                earth = bool(int(msg.flags) & (_GIMBAL_YAW_IN_EARTH_FRAME | _GIMBAL_YAW_LOCK))
                gimbal.append((t, roll, pitch, yaw, earth))
    except Exception as error:  # a corrupt record deep in a log: keep what was read
        logger.warning("%s: stopped reading after %d messages: %s", file, count, error)
    finally:
        connection.close()
    if count >= max_messages:
        logger.warning("%s: read the first %d messages only", file, max_messages)
    if vehicle is None:
        raise ConfigError(
            f"telemetry {str(file)!r}: no vehicle HEARTBEAT in this MAVLink log (is it a tlog?)"
        )
    log = FlightLog(str(file), "tlog", "the vehicle's time since boot (time_boot_ms)", origin_deg=origin)
    for name in ("roll_rad", "pitch_rad", "yaw_ned_rad", "latitude_deg", "longitude_deg"):
        if name in columns:
            log.add(name, *columns[name])
    for source in ("height_range", "height_global", "height_altitude", "height_local"):
        if source in columns:
            log.add("height_m", *columns[source])
            log.notes.append(f"height from {source.split('_')[1]}")
            break
    for axis in ("north", "east"):
        for source in (f"velocity_{axis}_m_s", f"velocity_{axis}_local"):
            if source in columns:
                log.add(f"velocity_{axis}_m_s", *columns[source])
                break
    if gimbal:
        times = [g[0] for g in gimbal]
        log.add("gimbal_roll_rad", times, [g[1] for g in gimbal])
        log.add("gimbal_pitch_rad", times, [g[2] for g in gimbal])
        yaws = []
        for t, _, _, yaw, earth in gimbal:
            vehicle_yaw = 0.0 if earth else log.value_at("yaw_ned_rad", t)
            yaws.append(wrap_angle_rad(yaw + vehicle_yaw) if math.isfinite(vehicle_yaw) else math.nan)
        log.add("gimbal_yaw_rad", times, yaws)
    return log


__all__ = ["MAX_MESSAGES", "read_tlog_flight"]
