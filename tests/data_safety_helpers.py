"""What the data-safety and hostile-input tests share (issue 18): the installed command run as a
user runs it, with its peak memory measured; checksums of every file a user owns; hostile files.

* :func:`run_measured`: ``python -m uasnav.cli ARGS`` in a child under a 4 GB address-space limit;
  its exit code, stdout, stderr and peak RSS: the child's own ``VmHWM`` (``/proc/self/status``),
  written by the child as it exits. Not ``ru_maxrss``: Linux carries a forked child's
  high-water mark over from its parent, through ``exec`` too, so under a pytest process that has
  grown to 2 GB every child would "peak" at 2 GB.
* :func:`checksums`: relative path -> sha256 of every file under a folder.
* :func:`png_declaring`, :func:`zero_png`: a PNG whose header declares a size (and nothing else),
  and a real, decodable all-black PNG of any size built from repeated deflate blocks in
  milliseconds (25 000 x 25 000 px is 1.8 MB, as the issue's).
"""

from __future__ import annotations

import hashlib
import os
import resource
import signal
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

#: the address space a hostile-input child may take (a decode bomb would need tens of GB)
CHILD_MEMORY_LIMIT_BYTES = 4 << 30


#: the child: ``python -c RUN_AND_REPORT ARGS`` runs ``python -m uasnav.cli ARGS`` and, whatever the
#: exit, writes its own peak RSS (kB) to the file named by ``$UASNAV_TEST_PEAK_RSS_FILE``
RUN_AND_REPORT = """
import atexit, os, runpy, sys

def report():
    with open("/proc/self/status") as status:
        kb = next(line.split()[1] for line in status if line.startswith("VmHWM:"))
    with open(os.environ["UASNAV_TEST_PEAK_RSS_FILE"], "w") as out:
        out.write(kb)

atexit.register(report)
sys.argv[0] = "uasnav"
runpy.run_module("uasnav.cli", run_name="__main__", alter_sys=True)
"""


@dataclass(frozen=True)
class Measured:
    code: int
    stdout: str
    stderr: str
    peak_rss_mb: float
    elapsed_s: float

    @property
    def error_lines(self) -> list[str]:
        return [line for line in self.stderr.splitlines() if line.strip()]


def _limited_memory() -> None:  # pragma: no cover - runs in the child
    resource.setrlimit(resource.RLIMIT_AS, (CHILD_MEMORY_LIMIT_BYTES, CHILD_MEMORY_LIMIT_BYTES))


def run_measured(
    argv: list[str], cwd: Path, *, env: dict[str, str] | None = None, timeout_s: float = 120.0
) -> Measured:
    """``uasnav ARGS`` as a child process; killed (and the test fails) after ``timeout_s``."""
    started = time.monotonic()
    with (
        tempfile.TemporaryFile() as out,
        tempfile.TemporaryFile() as err,
        tempfile.TemporaryDirectory() as scratch,
    ):
        peak_file = Path(scratch) / "peak_rss_kb"
        process = subprocess.Popen(
            [sys.executable, "-c", RUN_AND_REPORT, *argv],
            cwd=cwd,
            stdout=out,
            stderr=err,
            stdin=subprocess.DEVNULL,
            env={**os.environ, **(env or {}), "UASNAV_TEST_PEAK_RSS_FILE": str(peak_file)},
            preexec_fn=_limited_memory,
        )
        while True:
            pid, status, usage = os.wait4(process.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() - started > timeout_s:
                os.kill(process.pid, signal.SIGKILL)
                os.wait4(process.pid, 0)
                raise AssertionError(f"uasnav {' '.join(argv)} still ran after {timeout_s:.0f} s")
            time.sleep(0.02)
        process.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        try:
            peak_rss_mb = int(peak_file.read_text()) / 1024.0
        except (OSError, ValueError):  # killed before its exit handlers ran: the bound still holds
            peak_rss_mb = usage.ru_maxrss / 1024.0
        return Measured(
            process.returncode,
            out.read().decode("utf-8", "replace"),
            err.read().decode("utf-8", "replace"),
            peak_rss_mb,
            time.monotonic() - started,
        )


def checksums(folder: Path) -> dict[str, str]:
    """Every file under ``folder``: relative path -> sha256."""
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (
        struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    )


def _ihdr(width: int, height: int) -> bytes:
    return _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))


def png_declaring(width: int, height: int) -> bytes:
    """A PNG of 65 bytes whose header declares ``width`` x ``height`` RGB pixels and holds none."""
    return (
        b"\x89PNG\r\n\x1a\n"
        + _ihdr(width, height)
        + _chunk(b"IDAT", zlib.compress(b""))
        + _chunk(b"IEND", b"")
    )


def zero_png(width: int, height: int) -> bytes:
    """A valid all-black RGB PNG (every row: filter 0, then zeros), compressed like a real encoder would.

    Its zlib stream is one deflate block of zeros repeated (flushed to a byte boundary, so the
    copies chain), then an empty final block and the Adler-32 of that many zero bytes.
    """
    total = height * (1 + 3 * width)
    block = 1 << 20
    raw = zlib.compressobj(9, zlib.DEFLATED, -15)
    piece = raw.compress(bytes(block)) + raw.flush(zlib.Z_FULL_FLUSH)
    tail_len = total % block
    tail = zlib.compressobj(9, zlib.DEFLATED, -15)
    end = tail.compress(bytes(tail_len)) + tail.flush(zlib.Z_FINISH)
    adler = ((total % 65521) << 16) | 1  # zeros: a stays 1, b counts the bytes
    stream = b"\x78\xda" + piece * (total // block) + end + struct.pack(">I", adler)
    return b"\x89PNG\r\n\x1a\n" + _ihdr(width, height) + _chunk(b"IDAT", stream) + _chunk(b"IEND", b"")
