"""The MAVLink log protocol over the simulator's ULogs (QGroundControl's and MAVSDK's log download).

* ``LOG_REQUEST_LIST`` (ids ``start``..``end``, 0xFFFF: all): one ``LOG_ENTRY`` per log (ids
  from 0, oldest first, ``num_logs``, ``last_log_num``, ``time_utc``, ``size``); with no log at
  all, a single entry with ``id`` 0 and ``num_logs`` 0 (what MAVSDK takes as "no log files").
  Sizes are taken when the list is asked for; the flight's own ULog, still being written, is
  flushed first, so its entry is a valid ULog up to that size.
* ``LOG_REQUEST_DATA`` (``id``, ``ofs``, ``count``): ``LOG_DATA`` chunks of 90 bytes from
  ``ofs`` up to ``count`` bytes (or the listed size), paced at :data:`CHUNKS_PER_TICK` chunks per
  control cycle so a download never stalls the physics; a request past the end gets one
  ``LOG_DATA`` with ``count`` 0.
* ``LOG_REQUEST_END`` stops the transfer. ``LOG_ERASE`` is refused (the logs stay on disk).

The logs are the ``*.ulg`` files of the log directory (``flight.ulg`` of this run, and any of
earlier runs written there).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from pymavlink.dialects.v20 import common as mavlink2

logger = logging.getLogger(__name__)

CHUNK_BYTES = 90
CHUNKS_PER_TICK = 256
MAX_LOGS = 0xFFFF

Send = Callable[[mavlink2.MAVLink_message], None]


@dataclass(frozen=True)
class LogEntry:
    id: int
    path: Path
    size: int
    time_utc_s: int


@dataclass
class _Transfer:
    entry: LogEntry
    handle: BinaryIO
    offset: int
    end: int
    send: Send
    mav: mavlink2.MAVLink


class LogService:
    """See the module docstring. ``log_dir`` None: no logs; ``flush`` makes the files current."""

    def __init__(
        self,
        log_dir: Path | None,
        *,
        flush: Callable[[], None] | None = None,
        notify: Callable[[str], None] | None = None,
    ) -> None:
        self.log_dir = log_dir
        self.flush = flush
        self.notify = notify
        self._entries: list[LogEntry] = []
        self._transfer: _Transfer | None = None

    def close(self) -> None:
        self._stop()

    def list_logs(self) -> list[LogEntry]:
        """The logs now (the current flight's flushed first), oldest first."""
        if self.flush is not None:
            self.flush()
        if self.log_dir is None or not self.log_dir.is_dir():
            return []
        files = [p for p in self.log_dir.glob("*.ulg") if p.is_file() and not p.is_symlink()]
        files.sort(key=lambda p: (p.stat().st_mtime, p.name))
        files = files[:MAX_LOGS]
        return [LogEntry(i, p, p.stat().st_size, int(p.stat().st_mtime)) for i, p in enumerate(files)]

    def handle(self, msg: mavlink2.MAVLink_message, send: Send, mav: mavlink2.MAVLink) -> None:
        kind = msg.get_type()
        if kind == "LOG_REQUEST_LIST":
            self._entries = self.list_logs()
            entries = self._entries
            if not entries:
                send(mav.log_entry_encode(0, 0, 0, 0, 0))
                return
            last = len(entries) - 1
            for entry in entries[int(msg.start) : min(int(msg.end), last) + 1]:
                send(mav.log_entry_encode(entry.id, len(entries), last, entry.time_utc_s, entry.size))
        elif kind == "LOG_REQUEST_DATA":
            self._start(int(msg.id), int(msg.ofs), int(msg.count), send, mav)
        elif kind == "LOG_REQUEST_END":
            self._stop()
        elif kind == "LOG_ERASE" and self.notify is not None:
            self.notify("Log erase refused: the simulator keeps its logs on disk (delete them there)")

    def _start(self, log_id: int, offset: int, count: int, send: Send, mav: mavlink2.MAVLink) -> None:
        self._stop()
        if not self._entries:
            self._entries = self.list_logs()
        entry = next((e for e in self._entries if e.id == log_id), None)
        if entry is None:
            logger.info("LOG_REQUEST_DATA for unknown log id %d", log_id)
            return
        end = min(entry.size, offset + max(count, 0))
        if offset >= end:
            send(mav.log_data_encode(log_id, offset, 0, [0] * CHUNK_BYTES))
            return
        try:
            handle = entry.path.open("rb")
        except OSError as error:
            logger.warning("cannot read log %s: %s", entry.path, error)
            return
        self._transfer = _Transfer(entry, handle, offset, end, send, mav)

    def _stop(self) -> None:
        transfer, self._transfer = self._transfer, None
        if transfer is not None:
            transfer.handle.close()

    def tick(self) -> int:
        """Send the next chunks of the transfer in progress (at most :data:`CHUNKS_PER_TICK`)."""
        transfer = self._transfer
        if transfer is None:
            return 0
        sent = 0
        transfer.handle.seek(transfer.offset)
        while sent < CHUNKS_PER_TICK and transfer.offset < transfer.end:
            data = transfer.handle.read(min(CHUNK_BYTES, transfer.end - transfer.offset))
            if not data:
                break
            transfer.send(
                transfer.mav.log_data_encode(
                    transfer.entry.id, transfer.offset, len(data), list(data.ljust(CHUNK_BYTES, b"\0"))
                )
            )
            transfer.offset += len(data)
            sent += 1
        if transfer.offset >= transfer.end or sent == 0:
            self._stop()
        return sent


__all__ = ["CHUNKS_PER_TICK", "CHUNK_BYTES", "LogEntry", "LogService"]
