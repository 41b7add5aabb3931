"""MAVLink FTP (``FILE_TRANSFER_PROTOCOL``), read-only, over the simulator's log directory.

The payload (251 bytes, little endian): ``seq_number`` u16, ``session`` u8, ``opcode`` u8,
``size`` u8, ``req_opcode`` u8, ``burst_complete`` u8, padding u8, ``offset`` u32, ``data`` [239].
A reply carries ``seq_number + 1``, the request's opcode in ``req_opcode``, and ``ACK`` or
``NAK`` (``data[0]`` the error code) as its opcode; a request repeated with the same sequence
number gets the same reply again (the first may have been lost), as the protocol asks.

Served: ``ListDirectory`` (``F<name>\\t<size>\\0`` files, ``D<name>\\0`` directories, from the
entry index in ``offset``; ``EOF`` past the end), ``OpenFileRO`` (the size in the reply),
``ReadFile``, ``BurstReadFile`` (up to :data:`BURST_PACKETS` packets, the last marked
``burst_complete``), ``CalcFileCRC32``, ``TerminateSession``, ``ResetSessions``. Anything that
would write is refused with ``FileProtected``: the files are the simulator's logs.

The tree a client sees: ``/log`` (as PX4 SITL's root) and ``/fs/microsd/log`` (as a flight
controller's SD card) are both the log directory; nothing outside it is reachable (no ``..``,
no symbolic links).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import BinaryIO

HEADER = struct.Struct("<HBBBBBBI")
DATA_MAX = 239
PAYLOAD_SIZE = 251
BURST_PACKETS = 64
MAX_SESSIONS = 4
_LOG_PATHS = ("log", "fs/microsd/log")
_VIRTUAL_DIRS = {"": ["fs", "log"], "fs": ["microsd"], "fs/microsd": ["log"]}


class Opcode(IntEnum):
    NONE = 0
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    ACK = 128
    NAK = 129


class FtpError(IntEnum):
    NONE = 0
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    EOF = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


_WRITES = {
    Opcode.CREATE_FILE,
    Opcode.WRITE_FILE,
    Opcode.REMOVE_FILE,
    Opcode.CREATE_DIRECTORY,
    Opcode.REMOVE_DIRECTORY,
    Opcode.OPEN_FILE_WO,
    Opcode.TRUNCATE_FILE,
    Opcode.RENAME,
}


@dataclass(frozen=True)
class Request:
    seq: int
    session: int
    opcode: int
    size: int
    offset: int
    data: bytes

    @classmethod
    def parse(cls, payload: bytes) -> Request | None:
        if len(payload) < HEADER.size:
            return None
        seq, session, opcode, size, _, _, _, offset = HEADER.unpack_from(payload)
        data = payload[HEADER.size : HEADER.size + min(size, DATA_MAX)]
        return cls(seq, session, opcode, size, offset, bytes(data))

    @property
    def path(self) -> str:
        return self.data.split(b"\0", 1)[0].decode("utf-8", errors="replace")


def _reply(
    request: Request, opcode: Opcode, data: bytes = b"", *, offset: int | None = None, burst_complete: int = 0
) -> bytes:
    header = HEADER.pack(
        (request.seq + 1) & 0xFFFF,
        request.session,
        int(opcode),
        len(data),
        request.opcode & 0xFF,
        burst_complete,
        0,
        request.offset if offset is None else offset,
    )
    return (header + data).ljust(PAYLOAD_SIZE, b"\0")


def _nak(request: Request, error: FtpError) -> bytes:
    return _reply(request, Opcode.NAK, bytes([int(error)]))


class FtpServer:
    """See the module docstring. ``root`` is the log directory (None: an empty tree).

    ``before_read`` is called before a file is sized or read (the simulator flushes its logs).
    """

    def __init__(self, root: Path | None, *, before_read: Callable[[], None] | None = None) -> None:
        self.root = root.resolve() if root is not None else None
        self.before_read = before_read
        self._sessions: dict[int, tuple[BinaryIO, Path]] = {}
        self._last: tuple[int, int, list[bytes]] | None = None  # (seq, opcode, replies)

    def close(self) -> None:
        for handle, _ in self._sessions.values():
            handle.close()
        self._sessions.clear()

    def handle(self, payload: bytes) -> list[bytes]:
        """The reply payloads to one request."""
        request = Request.parse(payload)
        if request is None:
            return []
        last = self._last
        if last is not None and last[0] == request.seq and last[1] == request.opcode:
            return last[2]  # a retransmission: the same answer
        replies = self._serve(request)
        self._last = (request.seq, request.opcode, replies)
        return replies

    # --- paths ---------------------------------------------------------------------------

    def _resolve(self, path: str) -> tuple[str, Path | None] | None:
        """(virtual directory key or "", real path) of a client path; None if it is not ours."""
        parts = [p for p in path.strip().split("/") if p not in ("", ".")]
        if ".." in parts:
            return None
        joined = "/".join(parts)
        if joined in _VIRTUAL_DIRS:
            return joined, None
        for prefix in _LOG_PATHS:
            if joined == prefix or joined.startswith(prefix + "/"):
                if self.root is None:
                    return None
                rest = joined[len(prefix) :].lstrip("/")
                real = self.root / rest if rest else self.root
                probe = self.root
                for part in Path(rest).parts:  # never follow a link out of the directory
                    probe = probe / part
                    if probe.is_symlink():
                        return None
                return "", real
        return None

    # --- operations ------------------------------------------------------------------------

    def _serve(self, request: Request) -> list[bytes]:
        op = request.opcode
        if op == Opcode.NONE:
            return [_reply(request, Opcode.ACK)]
        if op == Opcode.TERMINATE_SESSION:
            entry = self._sessions.pop(request.session, None)
            if entry is None:
                return [_nak(request, FtpError.INVALID_SESSION)]
            entry[0].close()
            return [_reply(request, Opcode.ACK)]
        if op == Opcode.RESET_SESSIONS:
            self.close()
            return [_reply(request, Opcode.ACK)]
        if op == Opcode.LIST_DIRECTORY:
            return [self._list(request)]
        if op == Opcode.OPEN_FILE_RO:
            return [self._open(request)]
        if op == Opcode.READ_FILE:
            return [self._read(request, request.offset, min(request.size, DATA_MAX))]
        if op == Opcode.BURST_READ_FILE:
            return self._burst(request)
        if op == Opcode.CALC_FILE_CRC32:
            return [self._crc32(request)]
        if op in _WRITES:
            return [_nak(request, FtpError.FILE_PROTECTED)]
        return [_nak(request, FtpError.UNKNOWN_COMMAND)]

    def _entries(self, key: str, real: Path | None) -> list[bytes] | None:
        if real is None:
            return [b"D" + name.encode() for name in _VIRTUAL_DIRS.get(key, [])]
        if not real.is_dir():
            return None
        if self.before_read is not None:
            self.before_read()
        out = []
        for child in sorted(real.iterdir()):
            if child.is_symlink():
                continue
            name = child.name.encode("utf-8", errors="replace")
            if child.is_dir():
                out.append(b"D" + name)
            elif child.is_file():
                out.append(b"F" + name + b"\t" + str(child.stat().st_size).encode())
        return out

    def _list(self, request: Request) -> bytes:
        resolved = self._resolve(request.path)
        if resolved is None:
            return _nak(request, FtpError.FILE_NOT_FOUND)
        entries = self._entries(*resolved)
        if entries is None:
            return _nak(request, FtpError.FILE_NOT_FOUND)
        if request.offset >= len(entries):
            return _nak(request, FtpError.EOF)
        data = b""
        for entry in entries[request.offset :]:
            if len(data) + len(entry) + 1 > DATA_MAX:
                break
            data += entry + b"\0"
        return _reply(request, Opcode.ACK, data)

    def _file(self, request: Request) -> Path | None:
        resolved = self._resolve(request.path)
        if resolved is None or resolved[1] is None or not resolved[1].is_file():
            return None
        return resolved[1]

    def _open(self, request: Request) -> bytes:
        path = self._file(request)
        if path is None:
            return _nak(request, FtpError.FILE_NOT_FOUND)
        if len(self._sessions) >= MAX_SESSIONS:
            return _nak(request, FtpError.NO_SESSIONS_AVAILABLE)
        if self.before_read is not None:
            self.before_read()
        session = next(i for i in range(256) if i not in self._sessions)
        self._sessions[session] = (path.open("rb"), path)
        size = path.stat().st_size
        header_request = Request(
            request.seq, session, request.opcode, request.size, request.offset, request.data
        )
        return _reply(header_request, Opcode.ACK, struct.pack("<I", min(size, 0xFFFFFFFF)))

    def _read(self, request: Request, offset: int, count: int) -> bytes:
        entry = self._sessions.get(request.session)
        if entry is None:
            return _nak(request, FtpError.INVALID_SESSION)
        handle, path = entry
        if offset >= path.stat().st_size:
            return _nak(request, FtpError.EOF)
        handle.seek(offset)
        return _reply(request, Opcode.ACK, handle.read(max(0, min(count, DATA_MAX))), offset=offset)

    def _burst(self, request: Request) -> list[bytes]:
        entry = self._sessions.get(request.session)
        if entry is None:
            return [_nak(request, FtpError.INVALID_SESSION)]
        size = entry[1].stat().st_size
        if request.offset >= size:
            return [_nak(request, FtpError.EOF)]
        chunks: list[tuple[int, bytes]] = []
        offset = request.offset
        entry[0].seek(offset)
        for _ in range(BURST_PACKETS):
            chunk = entry[0].read(min(DATA_MAX, size - offset))
            if not chunk:
                break
            chunks.append((offset, chunk))
            offset += len(chunk)
        last = len(chunks) - 1
        # Each packet of a burst takes the next sequence number, as PX4 sends them.
        return [
            _reply(
                Request((request.seq + i) & 0xFFFF, request.session, request.opcode, 0, at, b""),
                Opcode.ACK,
                chunk,
                burst_complete=int(i == last),
            )
            for i, (at, chunk) in enumerate(chunks)
        ]

    def _crc32(self, request: Request) -> bytes:
        path = self._file(request)
        if path is None:
            return _nak(request, FtpError.FILE_NOT_FOUND)
        if self.before_read is not None:
            self.before_read()
        crc = 0
        with path.open("rb") as handle:
            for block in iter(lambda: handle.read(1 << 16), b""):
                crc = zlib.crc32(block, crc)
        return _reply(request, Opcode.ACK, struct.pack("<I", crc & 0xFFFFFFFF))


def parse_reply(payload: bytes) -> tuple[int, int, int, int, int, int, bytes]:
    """(seq, session, opcode, req_opcode, burst_complete, offset, data) of a reply payload (clients, tests)."""
    seq, session, opcode, size, req_opcode, burst_complete, _, offset = HEADER.unpack_from(payload)
    return (
        seq,
        session,
        opcode,
        req_opcode,
        burst_complete,
        offset,
        bytes(payload[HEADER.size : HEADER.size + size]),
    )


def request_payload(
    seq: int, opcode: int, *, session: int = 0, offset: int = 0, size: int = 0, data: bytes = b""
) -> bytes:
    """A request payload (clients, tests): ``size`` defaults to ``len(data)``."""
    header = HEADER.pack(seq & 0xFFFF, session, opcode, size or len(data), 0, 0, 0, offset)
    return (header + data[:DATA_MAX]).ljust(PAYLOAD_SIZE, b"\0")


__all__ = [
    "BURST_PACKETS",
    "DATA_MAX",
    "FtpError",
    "FtpServer",
    "Opcode",
    "Request",
    "parse_reply",
    "request_payload",
]
