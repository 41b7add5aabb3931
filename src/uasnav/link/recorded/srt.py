"""SubRip (``.SRT``) telemetry: DJI's video subtitles, and the project's own ``camera.srt``.

Each entry is ``index``, ``HH:MM:SS,mmm --> HH:MM:SS,mmm``, text lines, a blank line. The
entry's start is the video time, the log's clock. What the text may hold (DJI's styles differ
by model; reference/photo-and-log-formats.md section 3):

* ``[latitude: 22.5] [longitude: 113.9]`` (also ``longtitude``), ``[rel_alt: 12.3 abs_alt: 102.1]``,
  ``[altitude: ..]``: newer models (Mavic 3, Air 2S, Mini);
* ``GPS(lon, lat, n)`` with ``H 12.3m`` or ``BAROMETER:12.3``: older models; ``GPS(lat, lon, 0.0M)``
  (a third value ending in ``M``) is the Matrice 300's, latitude first;
* ``G.PRY (pitch, roll, yaw)`` (gimbal) and ``F.PRY (...)`` (aircraft), P4 RTK; ``[gb_yaw: ..
  gb_pitch: .. gb_roll: ..]`` (enterprise models);
* ``[time_s: ..]``: the project's ``camera.srt``, the frame's time on the vehicle's clock (the
  clock of its ``telemetry.tlog`` and ``ground_truth.csv``).

The height is ``rel_alt`` (or ``H``, ``BAROMETER``), above the take-off point; a bare
``altitude`` is used only without them and noted (on some models it is above sea level). Most
consumer SRTs log no heading and no gimbal angles: then the camera's pitch must be given.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from uasnav.errors import ConfigError
from uasnav.link.recorded.flight_log import FlightLog, check_log_file

#: SRT files are read up to this size (a 1 h 60 fps subtitle track is ~60 MB)
MAX_SRT_BYTES = 256 * 1024 * 1024
_TIMING = re.compile(r"(\d+):(\d\d):(\d\d)[,.](\d{1,3})\s*-->\s*(\d+):(\d\d):(\d\d)[,.](\d{1,3})")
_PAIR = re.compile(r"([A-Za-z_]+)\s*:\s*([-+]?\d+(?:\.\d+)?)")
_GPS = re.compile(
    r"GPS\s*\(\s*([-+]?\d+(?:\.\d+)?)\s*,\s*([-+]?\d+(?:\.\d+)?)\s*(?:,\s*([-+]?\d+(?:\.\d+)?)\s*([Mm]?))?\s*\)"
)
_PRY = re.compile(
    r"\b([FG])\.PRY\s*\(\s*([-+]?\d+(?:\.\d+)?)\D*?,\s*([-+]?\d+(?:\.\d+)?)\D*?,\s*([-+]?\d+(?:\.\d+)?)"
)
_H = re.compile(r"\bH\s+([-+]?\d+(?:\.\d+)?)\s*m\b")
_BAROMETER = re.compile(r"BAROMETER\s*:\s*([-+]?\d+(?:\.\d+)?)")


@dataclass(frozen=True)
class SrtEntry:
    """One subtitle: its index, start and end (video seconds), text, and the numbers it names."""

    index: int
    start_s: float
    end_s: float
    text: str
    values: dict[str, float]


def _seconds(h: str, m: str, s: str, ms: str) -> float:
    return int(h) * 3600.0 + int(m) * 60.0 + int(s) + int(ms.ljust(3, "0")) / 1000.0


def read_srt(path: str | Path, *, max_bytes: int = MAX_SRT_BYTES) -> list[SrtEntry]:
    """The entries of an SRT file (tolerant of ``<font>`` tags, degree signs and odd spacing)."""
    file = check_log_file(path, max_bytes=max_bytes)
    text = file.read_bytes().decode("utf-8", "replace").replace("\r\n", "\n").replace("\r", "\n")
    entries: list[SrtEntry] = []
    for block in re.split(r"\n\s*\n", text.lstrip("\ufeff")):
        lines = [line.strip() for line in block.strip().split("\n") if line.strip()]
        if len(lines) < 2:
            continue
        timing_line = 1 if lines[0].isdigit() else 0
        match = _TIMING.search(lines[timing_line])
        if match is None:
            continue
        body = " ".join(lines[timing_line + 1 :])
        body = re.sub(r"<[^>]*>", " ", body).replace("Â°", "").replace("°", "")
        entries.append(
            SrtEntry(
                index=int(lines[0]) if timing_line == 1 else len(entries) + 1,
                start_s=_seconds(*match.groups()[:4]),
                end_s=_seconds(*match.groups()[4:]),
                text=body,
                values=_values(body),
            )
        )
    if not entries:
        raise ConfigError(
            f"telemetry {str(path)!r} holds no SubRip entries (index, 'HH:MM:SS,mmm --> ...', text)"
        )
    return entries


def _values(body: str) -> dict[str, float]:
    values: dict[str, float] = {}
    for key, number in _PAIR.findall(body):
        values.setdefault(key.lower(), float(number))
    if "longtitude" in values:
        values.setdefault("longitude", values["longtitude"])
    for key, short in (("latitude", "lat"), ("longitude", "lon")):
        if short in values:
            values.setdefault(key, values[short])
    gps = _GPS.search(body)
    if gps is not None and "latitude" not in values:
        first, second, third, unit = gps.groups()
        if third is not None and unit in ("M", "m"):  # Matrice 300 style: latitude first
            values["latitude"], values["longitude"] = float(first), float(second)
        else:
            values["longitude"], values["latitude"] = float(first), float(second)
    for kind, p, r, y in _PRY.findall(body):
        prefix = "gimbal" if kind == "G" else "flight"
        values[f"{prefix}_pitch"], values[f"{prefix}_roll"], values[f"{prefix}_yaw"] = (
            float(p),
            float(r),
            float(y),
        )
    for key, name in (("gb_pitch", "gimbal_pitch"), ("gb_roll", "gimbal_roll"), ("gb_yaw", "gimbal_yaw")):
        if key in values:
            values.setdefault(name, values[key])
    height = _H.search(body)
    if height is not None:
        values.setdefault("h", float(height.group(1)))
    barometer = _BAROMETER.search(body)
    if barometer is not None:
        values.setdefault("barometer", float(barometer.group(1)))
    return values


def read_srt_flight(path: str | Path) -> FlightLog:
    """The flight channels of an SRT, on the video's clock (module docstring)."""
    entries = read_srt(path)
    log = FlightLog(str(path), "srt", "the video's time (each subtitle's start)")
    times = [e.start_s for e in entries]

    def column(*keys: str, scale: float = 1.0) -> list[float] | None:
        for key in keys:
            if any(key in e.values for e in entries):
                return [e.values.get(key, math.nan) * scale for e in entries]
        return None

    lat, lon = column("latitude"), column("longitude")
    if lat is not None and lon is not None:
        # (Some firmware writes radians; they are not told apart from degrees near 0 N 0 E, so
        # they are read as degrees, and a replay far from its world says so.)
        log.add("latitude_deg", times, lat)
        log.add("longitude_deg", times, lon)
    for keys, note in (
        (("rel_alt",), None),
        (("h",), None),
        (("barometer",), None),
        (("altitude",), "altitude"),
    ):
        height = column(*keys)
        if height is not None:
            log.add("height_m", times, height)
            if note:
                log.notes.append(
                    "height from [altitude] (on some models above sea level: give --height if so)"
                )
            break
    deg = math.pi / 180.0
    for name, key in (
        ("gimbal_pitch_rad", "gimbal_pitch"),
        ("gimbal_roll_rad", "gimbal_roll"),
        ("gimbal_yaw_rad", "gimbal_yaw"),
    ):
        values = column(key, scale=deg)
        if values is not None:
            log.add(name, times, values)
    for name, key in (
        ("pitch_rad", "flight_pitch"),
        ("roll_rad", "flight_roll"),
        ("yaw_ned_rad", "flight_yaw"),
    ):
        values = column(key, scale=deg)
        if values is not None:
            log.add(name, times, values)
    if not log.channels and not any("time_s" in e.values for e in entries):
        raise ConfigError(
            f"telemetry {str(path)!r}: its subtitles hold no position, height or attitude this tool reads"
        )
    return log


def video_clock(path: str | Path) -> list[tuple[float, float]]:
    """(video time, vehicle time) pairs of a ``camera.srt`` with ``[time_s: ..]`` entries."""
    pairs = [(e.start_s, e.values["time_s"]) for e in read_srt(path) if "time_s" in e.values]
    if not pairs:
        raise ConfigError(f"{str(path)!r}: no [time_s: ..] entries; it is not a uasnav camera.srt")
    return pairs


__all__ = ["MAX_SRT_BYTES", "SrtEntry", "read_srt", "read_srt_flight", "video_clock"]
