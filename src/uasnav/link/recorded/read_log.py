"""One entry point for every flight-log format: :func:`read_flight_log` picks the reader by content.

It lives apart from :mod:`.flight_log` (the record every reader returns) so that the readers
import the record and this module imports the readers, with no circle between them.
"""

from __future__ import annotations

from pathlib import Path

from uasnav.link.recorded.flight_csv import read_csv_flight
from uasnav.link.recorded.flight_log import MAX_LOG_BYTES, FlightLog, check_log_file, detect_format
from uasnav.link.recorded.srt import read_srt_flight
from uasnav.link.recorded.tlog import read_tlog_flight
from uasnav.link.recorded.ulog import read_ulog_flight


def read_flight_log(path: str | Path, *, max_bytes: int = MAX_LOG_BYTES) -> FlightLog:
    """The flight log at ``path``, whatever its format (module docstring)."""
    file = check_log_file(path, max_bytes=max_bytes)
    kind = detect_format(file)
    if kind == "ulog":
        return read_ulog_flight(file, max_bytes=max_bytes)
    if kind == "tlog":
        return read_tlog_flight(file)
    if kind == "srt":
        return read_srt_flight(file)
    return read_csv_flight(file)


__all__ = ["read_flight_log"]
