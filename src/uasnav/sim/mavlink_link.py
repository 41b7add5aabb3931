"""One MAVLink 2 link of the vehicle over UDP: socket, parser, signing, peer learning, counters.

Like PX4's ``mavlink -u LOCAL -o REMOTE``: the link binds ``local_port``, sends to a default
remote (MAVSDK on 14540, a ground station on 14550) and, as soon as a valid packet arrives,
answers whoever sent it (the peer's ip:port). Each datagram is parsed on its own (UDP carries
whole packets; a truncated datagram must not corrupt the next one). Reading is bounded twice:
at most ``max_datagrams_per_poll`` per poll, and :meth:`UdpLink.read_batch` stops at a wall-clock
deadline, which the endpoint sets from its per-cycle budget so that a flood cannot starve the
physics loop (what is not read waits in, and overflows from, the kernel's socket buffer).

Signing (MAVLink 2, key of 32 bytes): outgoing packets are signed; incoming packets without a
valid signature are dropped and counted in :attr:`LinkStats.rejected_signature`. A signature is
checked before its timestamp is believed (:func:`check_signature`): pymavlink 2.4 records a new
stream's timestamp before it verifies the signature, so one forged packet with a future
timestamp and a client's ids locked that client out ("old timestamp") - issue 18's "correctly
signed ARM and DISARM got no COMMAND_ACK".
"""

from __future__ import annotations

import hashlib
import logging
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.errors import LinkError

logger = logging.getLogger(__name__)

VEHICLE_SYSTEM_ID = 1
VEHICLE_COMPONENT_ID = 1  # MAV_COMP_ID_AUTOPILOT1
SIGNING_KEY_BYTES = 32
# Signing timestamps count 10 us units since 2015-01-01 (MAVLink spec).
_SIGNING_EPOCH_S = 1420070400.0

RawLogger = Callable[[bytes], None]


@dataclass
class LinkStats:
    """Counters of one link (all monotonically increasing)."""

    datagrams_received: int = 0
    messages_received: int = 0
    bad_packets: int = 0  # garbage, CRC errors, truncation
    rejected_signature: int = 0  # unsigned or wrongly signed while signing is on
    messages_sent: int = 0
    send_errors: int = 0
    position_messages_sent: int = 0  # messages carrying a horizontal position (see telemetry)


@dataclass(frozen=True)
class LinkConfig:
    name: str
    bind_host: str
    local_port: int
    remote_host: str
    remote_port: int


class UdpLink:
    """A bound UDP socket speaking MAVLink 2 as system 1, component 1."""

    def __init__(
        self,
        config: LinkConfig,
        *,
        signing_key: bytes | None = None,
        raw_logger: RawLogger | None = None,
        max_datagrams_per_poll: int = 256,
    ) -> None:
        self.config = config
        self.stats = LinkStats()
        self._raw_logger = raw_logger
        self._max_datagrams = max_datagrams_per_poll
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((config.bind_host, config.local_port))
        except OSError as error:
            self._sock.close()
            raise LinkError(
                f"{config.name} link cannot bind UDP {config.bind_host}:{config.local_port} ({error}); "
                "is another simulator or PX4 running? pick another port"
            ) from None
        self._sock.setblocking(False)
        self.local_port = int(self._sock.getsockname()[1])
        self.default_remote = (config.remote_host, config.remote_port)
        self.remote: tuple[str, int] = self.default_remote
        self.peer_learned = False
        self._mav = mavlink2.MAVLink(None, srcSystem=VEHICLE_SYSTEM_ID, srcComponent=VEHICLE_COMPONENT_ID)
        self._mav.robust_parsing = True
        if signing_key is not None:
            if len(signing_key) != SIGNING_KEY_BYTES:
                raise LinkError(
                    f"MAVLink signing key must be {SIGNING_KEY_BYTES} bytes, got {len(signing_key)}"
                )
            self._mav.signing.secret_key = bytes(signing_key)
            self._mav.signing.sign_outgoing = True
            self._mav.signing.link_id = 0
            self._mav.signing.timestamp = int((time.time() - _SIGNING_EPOCH_S) * 100_000)
            mav = self._mav
            mav.check_signature = lambda buf, system, component: check_signature(  # type: ignore[method-assign]
                mav, buf, system, component
            )
        self.signing = signing_key is not None
        self._closed = False

    @property
    def mav(self) -> mavlink2.MAVLink:
        """The pymavlink encoder (``link.mav.heartbeat_encode(...)``)."""
        return self._mav

    def fileno(self) -> int:
        """The socket's file descriptor (for ``select``)."""
        return self._sock.fileno()

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._sock.close()

    def poll(self) -> list[tuple[mavlink2.MAVLink_message, tuple[str, int]]]:
        """Read pending datagrams (at most ``max_datagrams_per_poll``); valid messages with their source."""
        return self.read_batch(self._max_datagrams)[0]

    def read_batch(
        self,
        max_datagrams: int,
        *,
        deadline_s: float | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> tuple[list[tuple[mavlink2.MAVLink_message, tuple[str, int]]], bool]:
        """Up to ``max_datagrams`` datagrams, stopping once ``clock()`` reaches ``deadline_s``.

        Returns the valid messages with their source addresses, and whether the socket was
        drained (nothing more pending).
        """
        out: list[tuple[mavlink2.MAVLink_message, tuple[str, int]]] = []
        if self._closed:
            return out, True
        for _ in range(max(0, min(max_datagrams, self._max_datagrams))):
            try:
                data, address = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return out, True
            except OSError as error:  # e.g. ICMP port unreachable surfaced on Linux
                logger.debug("%s link recv error: %s", self.config.name, error)
                continue
            self.stats.datagrams_received += 1
            for msg in self._parse_datagram(data):
                if self._raw_logger is not None:
                    # Valid packets only, one per record, so that mavlogfile replays the log.
                    self._raw_logger(bytes(msg.get_msgbuf()))
                out.append((msg, address))
            if deadline_s is not None and clock() >= deadline_s:
                break
        return out, False

    def _parse_datagram(self, data: bytes) -> list[mavlink2.MAVLink_message]:
        mav = self._mav
        # Fresh parser state per datagram: a truncated packet must not swallow the next one.
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink2.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False
        try:
            messages = mav.parse_buffer(data) or []
        except Exception as error:  # pymavlink raises assorted errors on hostile input
            self.stats.bad_packets += 1
            logger.debug("%s link dropped a packet: %s", self.config.name, error)
            return []
        good = []
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                reason = str(getattr(msg, "reason", ""))
                if "signature" in reason.lower():
                    self.stats.rejected_signature += 1
                else:
                    self.stats.bad_packets += 1
                continue
            good.append(msg)
        if len(data) > 0 and not good and not messages:
            # Bytes that never formed a packet (a truncated one stays in the buffer).
            self.stats.bad_packets += 1
        self.stats.messages_received += len(good)
        return good

    def learn_peer(self, address: tuple[str, int]) -> None:
        if address != self.remote:
            logger.info("%s link: peer %s:%d", self.config.name, address[0], address[1])
        self.remote = address
        self.peer_learned = True

    def send(self, msg: mavlink2.MAVLink_message, *, address: tuple[str, int] | None = None) -> bytes:
        """Encode (and sign) ``msg`` and send it to the peer; the bytes sent."""
        if self._closed:
            return b""
        buf = bytes(msg.pack(self._mav))
        self._mav.seq = (self._mav.seq + 1) % 256
        try:
            self._sock.sendto(buf, address or self.remote)
            self.stats.messages_sent += 1
        except OSError as error:  # nobody listening yet is normal for UDP
            self.stats.send_errors += 1
            logger.debug("%s link send failed: %s", self.config.name, error)
        if self._raw_logger is not None:
            self._raw_logger(buf)
        return buf


# A new stream may start at most this far (10 us units) behind our timestamp: one minute (MAVLink).
_NEW_STREAM_LAG = 6000 * 1000


def check_signature(mav: mavlink2.MAVLink, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """MAVLink 2 signature check that believes a timestamp only once the signature is right.

    As the MAVLink signing spec: the signature (SHA-256 of key + packet, first 6 bytes) first;
    then the timestamp must be newer than the last one of its stream (link id, system,
    component), and a new stream's at most a minute behind ours; only then are the stream's
    timestamp and ours advanced.
    """
    signing = mav.signing
    key = signing.secret_key
    if key is None or len(msgbuf) < 13:
        return False
    digest = hashlib.sha256(bytes(key) + bytes(msgbuf[:-6])).digest()[:6]
    if digest != bytes(msgbuf[-6:]):
        return False
    low, high = mav.mav_sign_unpacker.unpack(msgbuf[-12:-6])
    timestamp = low + (high << 32)
    stream = (msgbuf[-13], src_system, src_component)
    last = signing.stream_timestamps.get(stream)
    if last is not None and timestamp <= last:
        return False  # a replay
    if last is None and timestamp + _NEW_STREAM_LAG < signing.timestamp:
        return False
    signing.stream_timestamps[stream] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return True


def read_signing_key(path: str) -> bytes:
    """A 32-byte signing key from a file: raw 32 bytes, or 64 hex characters."""
    from pathlib import Path

    file = Path(path)
    if not file.is_file():
        raise LinkError(f"signing key file {str(file)!r} does not exist")
    data = file.read_bytes()
    if len(data) == SIGNING_KEY_BYTES:
        return data
    text = data.decode("ascii", errors="replace").strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != SIGNING_KEY_BYTES:
        raise LinkError(
            f"signing key file {str(file)!r} must hold {SIGNING_KEY_BYTES} raw bytes or "
            f"{2 * SIGNING_KEY_BYTES} hex characters, got {len(data)} bytes"
        )
    return key


__all__ = [
    "SIGNING_KEY_BYTES",
    "VEHICLE_COMPONENT_ID",
    "VEHICLE_SYSTEM_ID",
    "LinkConfig",
    "LinkStats",
    "UdpLink",
    "check_signature",
    "read_signing_key",
]
