"""A writer of PX4's ULog format (version 1), the log format of Flight Review, pyulog and PlotJuggler.

The file, little endian throughout (PX4's "ULog File Format"):

* **header** (16 bytes): the magic ``ULog`` 0x01 0x12 0x35, version 0x01, and the start time
  (uint64, microseconds);
* **flag bits** (``B``), the first message: compatible and incompatible flags (8 bytes each, all
  zero: nothing appended) and three appended-data offsets (uint64, zero);
* **definitions**: message formats (``F``: ``name:type field;type field;...``, the ``uint64_t
  timestamp`` field first), information (``I``: a typed key and its value, e.g. ``char[3]
  sys_name`` = ``PX4``) and parameters (``P``: ``float NAME`` or ``int32_t NAME``);
* **data**: subscriptions (``A``: multi id, message id, format name), data (``D``: message id
  and the fields packed as the format gives them) and logged strings (``L``: level, timestamp,
  text).

Every message is a 3-byte header (``uint16`` size of what follows, ``uint8`` type) and its body.
The writer checks that definitions come before data, and that every data message matches its
format's size.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import IO

from uasnav.errors import SimError

MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
SYNC_MAGIC = bytes((0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12))
_STRUCT_CODES = {
    "int8_t": "b",
    "uint8_t": "B",
    "int16_t": "h",
    "uint16_t": "H",
    "int32_t": "i",
    "uint32_t": "I",
    "int64_t": "q",
    "uint64_t": "Q",
    "float": "f",
    "double": "d",
    "bool": "?",
    "char": "c",
}
#: ULog's log levels ('0' emergency .. '7' debug, as syslog and MAV_SEVERITY)
LOG_LEVELS = "01234567"


def _field_code(type_name: str) -> tuple[str, int]:
    """(struct code, element count) of a ULog field type such as ``float`` or ``float[4]``."""
    base, _, rest = type_name.partition("[")
    count = int(rest.rstrip("]")) if rest else 1
    if base not in _STRUCT_CODES or count < 1:
        raise SimError(f"ULog field type {type_name!r} is not a ULog basic type (or array of one)")
    return _STRUCT_CODES[base], count


class Format:
    """One message format: its name, fields, and the struct that packs a data record."""

    def __init__(self, name: str, fields: list[tuple[str, str]]) -> None:
        if not fields or fields[0] != ("uint64_t", "timestamp"):
            raise SimError(f"ULog format {name!r} must start with 'uint64_t timestamp', got {fields[:1]}")
        self.name = name
        self.fields = fields
        codes = []
        self.counts: list[int] = []
        for type_name, _ in fields:
            code, count = _field_code(type_name)
            codes.append(f"{count}{code}" if count > 1 else code)
            self.counts.append(count)
        self.struct = struct.Struct("<" + "".join(codes))

    @property
    def text(self) -> str:
        return f"{self.name}:" + "".join(f"{t} {n};" for t, n in self.fields)

    def pack(self, values: dict[str, object]) -> bytes:
        """The record of ``values`` (every field by name; arrays as sequences)."""
        flat: list[object] = []
        for (_, name), count in zip(self.fields, self.counts, strict=True):
            value = values[name]
            if count > 1:
                items = list(value)  # type: ignore[call-overload]
                if len(items) != count:
                    raise SimError(f"ULog {self.name}.{name} needs {count} values, got {len(items)}")
                flat.extend(items)
            else:
                flat.append(value)
        return self.struct.pack(*flat)


class ULogWriter:
    """Append-only ULog writer (see the module docstring); buffered, flushed on :meth:`flush`."""

    def __init__(self, path: str | Path, *, start_time_us: int = 0) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[bytes] | None = self.path.open("wb")
        except OSError as error:
            raise SimError(f"cannot write the ULog {str(self.path)!r}: {error}") from None
        self._formats: dict[str, Format] = {}
        self._subscriptions: dict[int, Format] = {}
        self._in_data = False
        self.messages = 0
        self._raw(MAGIC + bytes([VERSION]) + struct.pack("<Q", start_time_us))
        self._message(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))

    # --- low level ---------------------------------------------------------------------------

    def _raw(self, data: bytes) -> None:
        if self._file is not None:
            self._file.write(data)

    def _message(self, kind: bytes, body: bytes) -> None:
        if len(body) > 0xFFFF:
            raise SimError(f"ULog message of {len(body)} bytes is longer than 65535")
        self._raw(struct.pack("<HB", len(body), kind[0]) + body)
        self.messages += 1

    def _definition(self) -> None:
        if self._in_data:
            raise SimError("ULog formats, information and parameters go before the first data message")

    # --- definitions -------------------------------------------------------------------------

    def add_format(self, name: str, fields: list[tuple[str, str]]) -> Format:
        self._definition()
        fmt = Format(name, fields)
        self._formats[name] = fmt
        self._message(b"F", fmt.text.encode("ascii"))
        return fmt

    def add_info(self, key: str, value: str | int | float) -> None:
        """An information message: strings as ``char[N]``, ints as ``int32_t``, floats as ``float``."""
        if isinstance(value, str):
            data = value.encode("utf-8")
            typed_key = f"char[{len(data)}] {key}"
        elif isinstance(value, int):
            data = struct.pack("<i", value)
            typed_key = f"int32_t {key}"
        else:
            data = struct.pack("<f", value)
            typed_key = f"float {key}"
        encoded = typed_key.encode("ascii")
        self._message(b"I", bytes([len(encoded)]) + encoded + data)

    def add_parameter(self, name: str, value: float, *, is_int: bool) -> None:
        typed_key = (f"int32_t {name}" if is_int else f"float {name}").encode("ascii")
        data = struct.pack("<i", int(value)) if is_int else struct.pack("<f", value)
        self._message(b"P", bytes([len(typed_key)]) + typed_key + data)

    # --- data --------------------------------------------------------------------------------

    def subscribe(self, name: str, *, multi_id: int = 0) -> int:
        """Start logging format ``name``; the message id to :meth:`write` it with."""
        fmt = self._formats.get(name)
        if fmt is None:
            raise SimError(
                f"ULog subscription to {name!r} before its format; formats: {sorted(self._formats)}"
            )
        self._in_data = True
        msg_id = len(self._subscriptions)
        self._subscriptions[msg_id] = fmt
        self._message(b"A", struct.pack("<BH", multi_id, msg_id) + name.encode("ascii"))
        return msg_id

    def write(self, msg_id: int, values: dict[str, object]) -> None:
        fmt = self._subscriptions[msg_id]
        self._message(b"D", struct.pack("<H", msg_id) + fmt.pack(values))

    def log(self, level: int, timestamp_us: int, text: str) -> None:
        """A logged string (level 0 emergency .. 7 debug, MAVLink's severities)."""
        self._in_data = True
        level_char = LOG_LEVELS[min(max(level, 0), 7)].encode("ascii")
        self._message(
            b"L", level_char + struct.pack("<Q", timestamp_us) + text.encode("utf-8", errors="replace")
        )

    def sync(self) -> None:
        """A synchronisation message (lets a reader find its feet in a damaged file)."""
        self._in_data = True
        self._message(b"S", SYNC_MAGIC)

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.flush()
            self._file.close()
            self._file = None


__all__ = ["MAGIC", "Format", "ULogWriter"]
