"""A flight as a CSV: a generic telemetry table, or the project's own ``ground_truth.csv``.

Generic columns (a header row; any order; only ``time_s`` is required, empty cells are missing)::

    time_s                       seconds on the log's clock
    lat, lon                     WGS84 degrees            } the truth: one pair or the other
    east_m, north_m              the world's ENU metres   }
    height_m                     above the ground
    roll_deg, pitch_deg, yaw_deg the body's attitude (FRD in NED; yaw clockwise from north)
    gimbal_roll_deg, gimbal_pitch_deg, gimbal_yaw_deg   the camera's (pitch -90 = down)
    v_north_m_s, v_east_m_s      the ground velocity

The project's ``ground_truth.csv`` (the simulator's truth: ``east_m, north_m, up_m``, the
ENU/FLU attitude quaternion ``qw, qx, qy, qz``, ``velocity_east_m_s`` ...) is recognised by its
columns and converted (:mod:`uasnav.frames`).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from uasnav.errors import ConfigError
from uasnav.frames import euler_rpy_from_quat_wxyz, quat_ned_frd_from_enu_flu
from uasnav.link.recorded.flight_log import FlightLog, check_log_file

MAX_CSV_BYTES = 512 * 1024 * 1024
_DEG = {
    "roll_deg": "roll_rad",
    "pitch_deg": "pitch_rad",
    "yaw_deg": "yaw_ned_rad",
    "gimbal_roll_deg": "gimbal_roll_rad",
    "gimbal_pitch_deg": "gimbal_pitch_rad",
    "gimbal_yaw_deg": "gimbal_yaw_rad",
}
_PLAIN = {
    "lat": "latitude_deg",
    "lon": "longitude_deg",
    "east_m": "east_m",
    "north_m": "north_m",
    "height_m": "height_m",
    "v_north_m_s": "velocity_north_m_s",
    "v_east_m_s": "velocity_east_m_s",
}
_GROUND_TRUTH = {"time_s", "east_m", "north_m", "up_m", "qw", "qx", "qy", "qz"}


def _column(path: Path, rows: list[dict[str, str]], name: str, line0: int) -> list[float]:
    values = []
    for i, row in enumerate(rows):
        text = (row.get(name) or "").strip()
        if not text or text.lower() == "nan":
            values.append(math.nan)
            continue
        try:
            values.append(float(text))
        except ValueError:
            raise ConfigError(f"{path}: line {line0 + i}: column {name} = {text!r} is not a number") from None
    return values


def read_csv_flight(path: str | Path) -> FlightLog:
    """The flight channels of a CSV (module docstring)."""
    file = check_log_file(path, max_bytes=MAX_CSV_BYTES)
    with file.open(newline="", encoding="utf-8-sig") as handle:
        reader = csv.DictReader(handle)
        columns = {c.strip() for c in reader.fieldnames or []}
        reader.fieldnames = [c.strip() for c in reader.fieldnames or []]
        rows = list(reader)
    if "time_s" not in columns:
        raise ConfigError(
            f"telemetry {str(file)!r}: a CSV needs a time_s column (seconds on the log's clock)"
        )
    if not rows:
        raise ConfigError(f"telemetry {str(file)!r}: the CSV has a header but no rows")
    times = _column(file, rows, "time_s", 2)
    if columns >= _GROUND_TRUTH:
        log = FlightLog(str(file), "ground-truth csv", "the simulator's time (its time_s column)")
        log.add("east_m", times, _column(file, rows, "east_m", 2))
        log.add("north_m", times, _column(file, rows, "north_m", 2))
        log.add("height_m", times, _column(file, rows, "up_m", 2))
        q = np.array([_column(file, rows, c, 2) for c in ("qw", "qx", "qy", "qz")]).T
        euler = np.full((len(rows), 3), np.nan)
        for i, quat in enumerate(q):
            if np.all(np.isfinite(quat)) and np.linalg.norm(quat) > 1e-6:
                euler[i] = euler_rpy_from_quat_wxyz(quat_ned_frd_from_enu_flu(quat))
        log.add("roll_rad", times, euler[:, 0])
        log.add("pitch_rad", times, euler[:, 1])
        log.add("yaw_ned_rad", times, euler[:, 2])
        for axis in ("east", "north"):
            for name in (f"velocity_{axis}_m_s", f"v_{axis}_m_s"):
                if name in columns:
                    log.add(f"velocity_{axis}_m_s", times, _column(file, rows, name, 2))
                    break
        return log
    log = FlightLog(str(file), "csv", "the CSV's time_s column")
    for name, channel in _PLAIN.items():
        if name in columns:
            log.add(channel, times, _column(file, rows, name, 2))
    for name, channel in _DEG.items():
        if name in columns:
            log.add(channel, times, [math.radians(v) for v in _column(file, rows, name, 2)])
    if ("lat" in columns) != ("lon" in columns) or ("east_m" in columns) != ("north_m" in columns):
        raise ConfigError(f"telemetry {str(file)!r}: lat/lon and east_m/north_m come in pairs")
    if len(log.channels) == 0:
        raise ConfigError(
            f"telemetry {str(file)!r}: no column this tool reads besides time_s; see the column list in "
            "docs/real-drone.md (lat, lon | east_m, north_m, height_m, roll_deg, pitch_deg, yaw_deg, ...)"
        )
    return log


__all__ = ["read_csv_flight"]
