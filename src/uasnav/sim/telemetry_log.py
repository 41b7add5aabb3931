"""Flight logs: a MAVLink ``.tlog`` of all traffic, and a ground-truth CSV of the true state.

The ``.tlog`` is QGroundControl/MAVProxy's format, which ``pymavlink.mavutil.mavlink_connection``
replays: each record is an 8-byte big-endian timestamp (microseconds since the Unix epoch)
followed by one raw MAVLink packet, in both directions. Timestamps are the wall-clock time at
simulator start plus simulation time, so a lockstep run's log has its own, consistent timeline.

:func:`count_position_messages` replays a tlog and counts the vehicle's position-bearing
messages: the proof that a GPS-denied flight never told anyone where it was.
"""

from __future__ import annotations

import csv
import logging
import math
import struct
from pathlib import Path
from typing import IO

from uasnav.errors import SimError
from uasnav.frames import euler_rpy_from_quat_wxyz
from uasnav.sim.state import VehicleState

logger = logging.getLogger(__name__)

GROUND_TRUTH_COLUMNS = (
    "time_s",
    "east_m",
    "north_m",
    "up_m",
    "velocity_east_m_s",
    "velocity_north_m_s",
    "velocity_up_m_s",
    "qw",
    "qx",
    "qy",
    "qz",
    "roll_rad",
    "pitch_rad",
    "yaw_enu_rad",
    "rate_x_flu_rad_s",
    "rate_y_flu_rad_s",
    "rate_z_flu_rad_s",
    "on_ground",
    "battery_voltage_v",
    "battery_remaining",
    "armed",
    "mode",
    "landed_state",
)


class TlogWriter:
    """Append-only ``.tlog`` writer (thread-compatible: one writer thread)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[bytes] | None = self.path.open("wb")
        except OSError as error:
            raise SimError(f"cannot write the MAVLink log {str(self.path)!r}: {error}") from None
        self.records = 0

    def write(self, timestamp_s: float, packet: bytes) -> None:
        if self._file is None or not packet:
            return
        self._file.write(struct.pack(">Q", int(timestamp_s * 1e6)) + packet)
        self.records += 1

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.flush()
            self._file.close()
            self._file = None


class GroundTruthWriter:
    """CSV of the true state (ENU/FLU, SI units), one row per :meth:`write` call."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[str] | None = self.path.open("w", newline="", encoding="utf-8")
        except OSError as error:
            raise SimError(f"cannot write the ground-truth log {str(self.path)!r}: {error}") from None
        self._csv = csv.writer(self._file)
        self._csv.writerow(GROUND_TRUTH_COLUMNS)
        self.rows = 0

    def write(self, state: VehicleState, *, armed: bool, mode: str, landed_state: str) -> None:
        if self._file is None:
            return
        roll, pitch, yaw = euler_rpy_from_quat_wxyz(state.quat_enu_flu_wxyz)
        row: list[object] = [f"{state.time_s:.6f}"]
        row += [f"{v:.4f}" for v in state.position_enu_m]
        row += [f"{v:.4f}" for v in state.velocity_enu_m_s]
        row += [f"{v:.6f}" for v in state.quat_enu_flu_wxyz]
        row += [f"{roll:.6f}", f"{pitch:.6f}", f"{yaw:.6f}"]
        row += [f"{v:.5f}" for v in state.angular_velocity_flu_rad_s]
        voltage = state.battery_voltage_v
        row += [int(state.on_ground), f"{voltage:.3f}" if math.isfinite(voltage) else "nan"]
        row += [f"{state.battery_remaining:.4f}", int(armed), mode, landed_state]
        self._csv.writerow(row)
        self.rows += 1

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.flush()
            self._file.close()
            self._file = None


def read_tlog(path: str | Path, *, max_messages: int = 10_000_000) -> list[object]:
    """All messages of a tlog, through pymavlink's own reader (bounded)."""
    from pymavlink import mavutil

    file = Path(path)
    if not file.is_file():
        raise SimError(f"tlog {str(file)!r} does not exist")
    conn = mavutil.mavlink_connection(str(file), dialect="common")
    messages = []
    try:
        for _ in range(max_messages):
            msg = conn.recv_msg()
            if msg is None:
                break
            messages.append(msg)
    finally:
        conn.close()
    return messages


def count_position_messages(path: str | Path, *, vehicle_system_id: int = 1) -> int:
    """How many messages from the vehicle in a tlog carried a horizontal position."""
    from uasnav.sim.mavlink_telemetry import carries_horizontal_position

    count = 0
    for msg in read_tlog(path):
        get_type = getattr(msg, "get_type", None)
        if get_type is None or get_type() == "BAD_DATA":
            continue
        from_vehicle = msg.get_srcSystem() == vehicle_system_id and msg.get_srcComponent() == 1  # type: ignore[attr-defined]
        if from_vehicle and carries_horizontal_position(msg):  # type: ignore[arg-type]
            count += 1
    return count


__all__ = [
    "GROUND_TRUTH_COLUMNS",
    "GroundTruthWriter",
    "TlogWriter",
    "count_position_messages",
    "read_tlog",
]
