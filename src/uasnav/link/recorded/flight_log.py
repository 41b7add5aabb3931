"""A recorded flight as time-stamped channels, and the one entry point that reads any log format.

Every reader fills a :class:`FlightLog`: per channel (``CHANNELS``), sample times on the log's
own clock and values, each channel at its own rate (a tlog's ATTITUDE at 50 Hz, its
GLOBAL_POSITION_INT at 10 Hz). :meth:`FlightLog.at` interpolates all of them at one moment
(angles the short way round, so a heading crossing +-180 deg stays a heading).

Clocks (what ``time_s`` counts, per format; :attr:`FlightLog.clock` says it in words):

* tlog: the vehicle's ``time_boot_ms`` (seconds since the autopilot booted);
* ULog: the logged ``timestamp`` (seconds since boot);
* SRT: the video's own time (each subtitle's start);
* CSV: its ``time_s`` column.

Positions are geodetic (``latitude_deg``, ``longitude_deg``) or local ENU (``east_m``,
``north_m``: the project's ground truth, or a CSV in the world's frame). ``height_m`` is the
height above the ground the log knows (a range finder, else the height above take-off).
Attitudes: the body's roll/pitch/yaw (FRD in NED, rad) and, where logged, the camera gimbal's
angles (gimbal convention of :mod:`uasnav.frames`, relative to NED).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError

FloatArray = NDArray[np.float64]

CHANNELS = (
    "latitude_deg",
    "longitude_deg",
    "east_m",
    "north_m",
    "height_m",
    "roll_rad",
    "pitch_rad",
    "yaw_ned_rad",
    "gimbal_roll_rad",
    "gimbal_pitch_rad",
    "gimbal_yaw_rad",
    "velocity_north_m_s",
    "velocity_east_m_s",
)
ANGLE_CHANNELS = frozenset(
    {"roll_rad", "pitch_rad", "yaw_ned_rad", "gimbal_roll_rad", "gimbal_pitch_rad", "gimbal_yaw_rad"}
)
#: a channel is not interpolated across a gap longer than this (a dropout is not a measurement)
MAX_GAP_S = 2.0
#: logs are read up to this size
MAX_LOG_BYTES = 2 * 1024 * 1024 * 1024


@dataclass(frozen=True)
class FlightState:
    """All channels at one moment; NaN where the log has no sample near it."""

    time_s: float
    latitude_deg: float = math.nan
    longitude_deg: float = math.nan
    east_m: float = math.nan
    north_m: float = math.nan
    height_m: float = math.nan
    roll_rad: float = math.nan
    pitch_rad: float = math.nan
    yaw_ned_rad: float = math.nan
    gimbal_roll_rad: float = math.nan
    gimbal_pitch_rad: float = math.nan
    gimbal_yaw_rad: float = math.nan
    velocity_north_m_s: float = math.nan
    velocity_east_m_s: float = math.nan

    @property
    def has_geodetic(self) -> bool:
        return math.isfinite(self.latitude_deg) and math.isfinite(self.longitude_deg)

    @property
    def has_local(self) -> bool:
        return math.isfinite(self.east_m) and math.isfinite(self.north_m)


@dataclass
class FlightLog:
    """Channels of a recorded flight (module docstring). Built by the readers with :meth:`add`."""

    source: str
    format: str
    clock: str
    channels: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    #: the geodetic origin of the log's local frame, when it names one (home, EKF origin)
    origin_deg: tuple[float, float, float] | None = None
    notes: list[str] = field(default_factory=list)

    def add(self, name: str, times_s: list[float] | FloatArray, values: list[float] | FloatArray) -> None:
        """Set a channel from samples (sorted, non-finite samples dropped)."""
        if name not in CHANNELS:
            raise ValueError(f"unknown channel {name!r}")
        t = np.asarray(times_s, dtype=np.float64)
        v = np.asarray(values, dtype=np.float64)
        keep = np.isfinite(t) & np.isfinite(v)
        t, v = t[keep], v[keep]
        if t.size == 0:
            return
        order = np.argsort(t, kind="stable")
        self.channels[name] = (t[order], v[order])

    def has(self, name: str) -> bool:
        return name in self.channels

    @property
    def time_range_s(self) -> tuple[float, float]:
        """(first, last) sample time over all channels."""
        if not self.channels:
            return (math.nan, math.nan)
        return (
            min(float(t[0]) for t, _ in self.channels.values()),
            max(float(t[-1]) for t, _ in self.channels.values()),
        )

    def value_at(self, name: str, time_s: float) -> float:
        """One channel at ``time_s`` (linear; NaN outside its samples or across a gap)."""
        if name not in self.channels or not math.isfinite(time_s):
            return math.nan
        t, v = self.channels[name]
        if time_s < t[0] or time_s > t[-1]:
            return math.nan
        i = int(np.searchsorted(t, time_s))
        if i < len(t) and t[i] == time_s:
            return float(v[i])
        lo, hi = max(0, i - 1), min(len(t) - 1, i)
        if t[hi] - t[lo] > MAX_GAP_S:
            return math.nan
        if hi == lo:
            return float(v[lo])
        w = (time_s - t[lo]) / (t[hi] - t[lo])
        if name in ANGLE_CHANNELS:
            step = (v[hi] - v[lo] + math.pi) % (2.0 * math.pi) - math.pi  # the short way round
            return float((v[lo] + w * step + math.pi) % (2.0 * math.pi) - math.pi)
        return float((1 - w) * v[lo] + w * v[hi])

    def at(self, time_s: float) -> FlightState:
        """Every channel at ``time_s``."""
        return FlightState(time_s, **{name: self.value_at(name, time_s) for name in CHANNELS})

    def describe(self) -> str:
        names = ", ".join(f"{n} ({len(self.channels[n][0])})" for n in CHANNELS if n in self.channels)
        return f"{self.format} log {self.source}: {names or 'no channels'}"


def check_log_file(path: str | Path, *, max_bytes: int = MAX_LOG_BYTES) -> Path:
    file = Path(path)
    if not file.is_file():
        raise ConfigError(f"telemetry {str(path)!r} does not exist or is not a file")
    size = file.stat().st_size
    if size > max_bytes:
        raise ConfigError(
            f"telemetry {str(path)!r} is {size / 1e6:.0f} MB, over the {max_bytes / 1e6:.0f} MB limit"
        )
    if size == 0:
        raise ConfigError(f"telemetry {str(path)!r} is empty")
    return file


def detect_format(path: Path) -> str:
    """``ulog``, ``tlog``, ``srt`` or ``csv``, from the file's first bytes (then its suffix)."""
    with path.open("rb") as handle:
        head = handle.read(4096)
    if head.startswith(b"ULog\x01\x12\x35"):
        return "ulog"
    text = head.decode("utf-8", "replace").lstrip("\ufeff \r\n\t")
    lines = [line.strip() for line in text.splitlines()]
    if len(lines) >= 2 and lines[0].isdigit() and "-->" in lines[1]:
        return "srt"
    if lines and "," in lines[0] and "time_s" in lines[0].split(","):
        return "csv"
    suffix = path.suffix.lower()
    if suffix in (".tlog", ".mavlink", ".bin_tlog"):
        return "tlog"
    if suffix == ".srt":
        return "srt"
    if suffix == ".csv":
        return "csv"
    if suffix == ".ulg":
        return "ulog"
    # A tlog starts with an 8-byte timestamp, then a MAVLink start byte (0xFE v1, 0xFD v2).
    if len(head) > 9 and head[8] in (0xFE, 0xFD):
        return "tlog"
    raise ConfigError(
        f"telemetry {str(path)!r}: not a format this tool reads; give a MAVLink .tlog, a PX4 .ulg, "
        "a DJI .SRT or a CSV with a time_s column"
    )


__all__ = [
    "ANGLE_CHANNELS",
    "CHANNELS",
    "MAX_GAP_S",
    "MAX_LOG_BYTES",
    "FlightLog",
    "FlightState",
    "check_log_file",
    "detect_format",
]
