"""PX4 ULog (``.ulg``): a small reader of the format, and the flight channels replay needs.

The format (PX4's ``ulog_file_format``; little-endian): a 16-byte header (magic ``ULog`` +
``01 12 35``, a version byte, the start time in microseconds), then messages of ``uint16 size,
uint8 type, payload``. Definitions: ``B`` flag bits (an unknown *incompatible* bit means the file
cannot be read safely), ``F`` formats (``name:type field;type[n] field;...``, types may nest),
``I``/``M`` info, ``P``/``Q`` parameters. Data: ``A`` subscriptions (multi id, msg id, name),
``D`` data (msg id + the format's fields), ``L``/``C`` log lines, ``S`` sync, ``O`` dropouts,
``R`` unsubscriptions. ``_padding*`` fields are skipped; a last padding field is not written.
A file cut off mid-message ends there. Only the topics asked for are kept, and the file is
read up to a size limit.

Topics used (PX4's current message definitions; older logs' ``int32`` lat/lon in 1e-7 deg too):

* ``vehicle_global_position``: ``lat``, ``lon`` (deg);
* ``vehicle_local_position``: ``z`` (NED, from the EKF origin: ``-z`` is the height above
  take-off), ``dist_bottom`` with ``dist_bottom_valid`` (above the ground: preferred), ``vx``,
  ``vy``; ``x``, ``y`` with ``ref_lat``/``ref_lon`` when there is no global position;
* ``vehicle_attitude``: ``q[4]`` (w, x, y, z; FRD body to NED);
* ``gimbal_device_attitude_status``: ``q[4]`` of the gimbal; its yaw is taken in the earth frame
  when ``device_flags`` has the yaw-lock or yaw-in-earth-frame bit, else relative to the vehicle.
"""

from __future__ import annotations

import logging
import math
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError
from uasnav.frames import GeoReference, euler_rpy_from_quat_wxyz
from uasnav.link.recorded.flight_log import MAX_LOG_BYTES, FlightLog, check_log_file

logger = logging.getLogger(__name__)

MAGIC = b"ULog\x01\x12\x35"
HEADER_BYTES = 16
_SCALARS = {
    "int8_t": "i1",
    "uint8_t": "u1",
    "int16_t": "<i2",
    "uint16_t": "<u2",
    "int32_t": "<i4",
    "uint32_t": "<u4",
    "int64_t": "<i8",
    "uint64_t": "<u8",
    "float": "<f4",
    "double": "<f8",
    "bool": "u1",
    "char": "S1",
}
#: incompatible flag bit 0: the file has appended data (readable); any other bit: refuse
_KNOWN_INCOMPAT = 0x01
FLIGHT_TOPICS = (
    "vehicle_global_position",
    "vehicle_local_position",
    "vehicle_attitude",
    "gimbal_device_attitude_status",
)


@dataclass
class ULogData:
    """What a ULog holds of the topics read: per (topic, multi id) a structured array."""

    start_time_us: int
    version: int
    formats: dict[str, str] = field(default_factory=dict)
    info: dict[str, object] = field(default_factory=dict)
    topics: dict[tuple[str, int], NDArray[np.void]] = field(default_factory=dict)
    truncated: bool = False
    dropouts: int = 0

    def topic(self, name: str, multi_id: int = 0) -> NDArray[np.void] | None:
        return self.topics.get((name, multi_id))


def _dtype(name: str, formats: dict[str, str], depth: int = 0) -> np.dtype:
    """The numpy dtype of a format (nested formats inlined), padding fields kept as bytes."""
    if depth > 8:
        raise ConfigError(f"ULog format {name!r} nests too deep")
    if name not in formats:
        raise ConfigError(f"ULog format {name!r} is used but never defined")
    fields: list[tuple[str, object]] = []
    for part in formats[name].split(";"):
        part = part.strip()
        if not part:
            continue
        try:
            type_text, field_name = part.rsplit(" ", 1)
        except ValueError:
            raise ConfigError(f"ULog format {name!r}: bad field {part!r}") from None
        count = 1
        if "[" in type_text:
            type_text, rest = type_text.split("[", 1)
            count = int(rest.rstrip("]"))
        base: object = _SCALARS.get(type_text)
        if base is None:
            base = _dtype(type_text, formats, depth + 1)
        fields.append((field_name, (base, (count,)) if count != 1 else base))
    return np.dtype(fields)


def _read(handle: BinaryIO, size: int) -> bytes | None:
    data = handle.read(size)
    return data if len(data) == size else None


def read_ulog(
    path: str | Path, *, topics: Iterable[str] | None = None, max_bytes: int = MAX_LOG_BYTES
) -> ULogData:
    """Parse a ULog (module docstring), keeping the data of ``topics`` (all when None)."""
    file = check_log_file(path, max_bytes=max_bytes)
    wanted = None if topics is None else set(topics)
    with file.open("rb") as handle:
        header = _read(handle, HEADER_BYTES)
        if header is None or not header.startswith(MAGIC):
            raise ConfigError(f"telemetry {str(file)!r} is not a ULog (no 'ULog' header)")
        data = ULogData(start_time_us=struct.unpack("<Q", header[8:16])[0], version=header[7])
        subscriptions: dict[int, tuple[str, int]] = {}
        payloads: dict[int, list[bytes]] = {}
        first = True
        while True:
            head = _read(handle, 3)
            if head is None:
                break
            size, kind = struct.unpack("<HB", head)
            body = _read(handle, size)
            if body is None:
                data.truncated = True
                break
            tag = chr(kind)
            if first and tag == "B" and len(body) >= 16 and (body[8] & ~_KNOWN_INCOMPAT or any(body[9:16])):
                raise ConfigError(
                    f"telemetry {str(file)!r}: ULog incompatible flags {body[8:16].hex()} (a newer format); "
                    "convert it with PX4's tools or pyulog"
                )
            first = False
            if tag == "F":
                text = body.decode("utf-8", "replace")
                name, _, spec = text.partition(":")
                data.formats[name] = spec
            elif tag == "I" and body:
                key_len = body[0]
                key = body[1 : 1 + key_len].decode("utf-8", "replace")
                value = body[1 + key_len :]
                data.info[key.split(" ", 1)[-1]] = (
                    value.decode("utf-8", "replace") if key.startswith("char") else value
                )
            elif tag == "A" and len(body) >= 3:
                multi_id, msg_id = struct.unpack("<BH", body[:3])
                name = body[3:].decode("utf-8", "replace")
                if wanted is None or name in wanted:
                    subscriptions[msg_id] = (name, multi_id)
                    payloads.setdefault(msg_id, [])
            elif tag == "D" and len(body) >= 2:
                msg_id = struct.unpack("<H", body[:2])[0]
                if msg_id in subscriptions:
                    payloads[msg_id].append(body[2:])
            elif tag == "O":
                data.dropouts += 1
    for msg_id, (name, multi_id) in subscriptions.items():
        rows = payloads.get(msg_id) or []
        if not rows or name not in data.formats:
            continue
        dtype = _dtype(name, data.formats)
        itemsize = dtype.itemsize
        # A trailing padding field is not written: pad each record to the full size.
        blob = b"".join(r[:itemsize].ljust(itemsize, b"\0") for r in rows)
        data.topics[(name, multi_id)] = np.frombuffer(blob, dtype=dtype)
    return data


def _field(records: NDArray[np.void], name: str) -> NDArray[np.float64] | None:
    names = records.dtype.names or ()
    return np.asarray(records[name], dtype=np.float64) if name in names else None


def _euler(quaternions_wxyz: NDArray[np.float64]) -> NDArray[np.float64]:
    """``[N, 3]`` roll, pitch, yaw of quaternions ``[N, 4]``; NaN for a zero (unset) one."""
    out = np.full((len(quaternions_wxyz), 3), np.nan)
    for i, q in enumerate(quaternions_wxyz):
        if np.all(np.isfinite(q)) and float(np.linalg.norm(q)) > 1e-6:
            out[i] = euler_rpy_from_quat_wxyz(q)
    return out


def read_ulog_flight(path: str | Path, *, max_bytes: int = MAX_LOG_BYTES) -> FlightLog:
    """The flight channels of a PX4 ULog (module docstring)."""
    data = read_ulog(path, topics=FLIGHT_TOPICS, max_bytes=max_bytes)
    log = FlightLog(str(path), "ulog", "the log's timestamp (seconds since boot)")
    if data.truncated:
        log.notes.append("the file ends mid-message (read up to there)")

    attitude = data.topic("vehicle_attitude")
    if attitude is not None and "q" in (attitude.dtype.names or ()):
        t = np.asarray(attitude["timestamp"], np.float64) / 1e6
        euler = _euler(np.asarray(attitude["q"], np.float64))
        log.add("roll_rad", t, euler[:, 0])
        log.add("pitch_rad", t, euler[:, 1])
        log.add("yaw_ned_rad", t, euler[:, 2])

    local = data.topic("vehicle_local_position")
    if local is not None:
        t = np.asarray(local["timestamp"], np.float64) / 1e6
        bottom, valid = _field(local, "dist_bottom"), _field(local, "dist_bottom_valid")
        z = _field(local, "z")
        if bottom is not None and valid is not None and valid.any():
            log.add("height_m", t[valid > 0], bottom[valid > 0])
            log.notes.append("height from the range finder (dist_bottom)")
        elif z is not None:
            log.add("height_m", t, -z)
            log.notes.append("height above the EKF origin (-z)")
        for axis, key in (("north", "vx"), ("east", "vy")):
            values = _field(local, key)
            if values is not None:
                log.add(f"velocity_{axis}_m_s", t, values)

    global_position = data.topic("vehicle_global_position")
    if global_position is not None:
        t = np.asarray(global_position["timestamp"], np.float64) / 1e6
        lat, lon = _field(global_position, "lat"), _field(global_position, "lon")
        if lat is not None and lon is not None:
            if global_position.dtype["lat"].kind == "i":  # older logs: int32 in 1e-7 deg
                lat, lon = lat / 1e7, lon / 1e7
            log.add("latitude_deg", t, lat)
            log.add("longitude_deg", t, lon)
    elif local is not None:
        x, y = _field(local, "x"), _field(local, "y")
        ref_lat, ref_lon = _field(local, "ref_lat"), _field(local, "ref_lon")
        if x is not None and y is not None and ref_lat is not None and ref_lon is not None:
            good = np.isfinite(x) & np.isfinite(y) & np.isfinite(ref_lat) & (np.abs(ref_lat) > 0)
            if good.any():
                origin = GeoReference(float(ref_lat[good][0]), float(ref_lon[good][0]))
                lat, lon, _ = origin.geodetic_from_ned(np.c_[x[good], y[good], np.zeros(good.sum())])
                t = np.asarray(local["timestamp"], np.float64)[good] / 1e6
                log.add("latitude_deg", t, lat)
                log.add("longitude_deg", t, lon)
                log.origin_deg = (origin.latitude_deg, origin.longitude_deg, 0.0)

    gimbal = data.topic("gimbal_device_attitude_status")
    if gimbal is not None and "q" in (gimbal.dtype.names or ()):
        t = np.asarray(gimbal["timestamp"], np.float64) / 1e6
        euler = _euler(np.asarray(gimbal["q"], np.float64))
        flags = _field(gimbal, "device_flags")
        earth = (flags.astype(np.int64) & (16 | 64)) > 0 if flags is not None else np.zeros(len(t), bool)
        vehicle_yaw = np.array(
            [0.0 if e else log.value_at("yaw_ned_rad", ti) for ti, e in zip(t, earth, strict=True)]
        )
        log.add("gimbal_roll_rad", t, euler[:, 0])
        log.add("gimbal_pitch_rad", t, euler[:, 1])
        log.add(
            "gimbal_yaw_rad",
            t,
            np.arctan2(np.sin(euler[:, 2] + vehicle_yaw), np.cos(euler[:, 2] + vehicle_yaw)),
        )
    if not log.channels:
        raise ConfigError(f"telemetry {str(path)!r}: the ULog holds none of {', '.join(FLIGHT_TOPICS)}")
    if not math.isfinite(log.time_range_s[0]):
        raise ConfigError(f"telemetry {str(path)!r}: the ULog's topics have no timestamps")
    return log


__all__ = ["FLIGHT_TOPICS", "MAGIC", "ULogData", "read_ulog", "read_ulog_flight"]
