"""A UDP MAVLink relay between the vehicle and the agent: the wiretap and the link-fault switch.

In a SITL mission (and in ``uasnav fly`` over UDP) the vehicle's API link sends to the relay
instead of straight to MAVSDK::

    vehicle (udp) <-> relay :vehicle_port | relay :agent_port <-> MAVSDK udpout://127.0.0.1:agent_port

Both relay sockets are bound before anyone is told a port (port 0 unless a vehicle port is
given), so no port is picked and released for someone else to grab: MAVSDK connects with
``udpout`` to the relay's agent socket, and the relay learns MAVSDK's address from its first
packet (``udpout`` sends heartbeats from the start). Vehicle packets before that are dropped.

The relay forwards every datagram both ways unchanged, writes each one to a MAVLink ``.tlog``
(8-byte big-endian microseconds since the Unix epoch, then the raw packet: the format MAVProxy,
QGroundControl and pymavlink read), and parses the vehicle's HEARTBEATs so that the runner
knows the vehicle's flight mode even when the agent cannot.

:meth:`MavlinkRelay.cut` simulates link loss: from then on nothing is forwarded in either
direction. The tap keeps listening (a radio link dies between the antennas, not at the
vehicle), so the tlog and :attr:`MavlinkRelay.vehicle_mode` still show what the vehicle's own
failsafe does.

Bounded by construction: ``select`` with a 0.1 s timeout, a stop event, a joined thread.
"""

from __future__ import annotations

import logging
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from pymavlink.dialects.v20 import common as mavlink2

from uasnav import ports
from uasnav.errors import LinkError
from uasnav.missions.px4_modes import FLIGHT_MODES
from uasnav.sim.flight_modes import Px4Mode

_log = logging.getLogger(__name__)

FAILSAFE_TEXT_PREFIX = "Failsafe activated: "


def px4_mode_name(custom_mode: int) -> str:
    """The flight-mode name (a :class:`~uasnav.link.vehicle.FlightMode` value) of a PX4 HEARTBEAT ``custom_mode``."""
    mode = Px4Mode.from_custom_mode(custom_mode)
    if mode is None:
        return f"unknown({(custom_mode >> 16) & 0xFF},{(custom_mode >> 24) & 0xFF})"
    return FLIGHT_MODES[mode].value


@dataclass
class ModeChange:
    time_s: float  # time.monotonic()
    mode: str
    armed: bool
    after_cut: bool


@dataclass
class RelayStats:
    to_agent: int = 0
    to_vehicle: int = 0
    dropped_after_cut: int = 0
    #: vehicle packets that arrived before the agent's first packet (nowhere to send them yet)
    dropped_before_agent: int = 0
    mode_changes: list[ModeChange] = field(default_factory=list)


class MavlinkRelay:
    """Forward MAVLink between a vehicle and an agent (see the module docstring).

    ``host``:``vehicle_port`` is where the vehicle sends (``0.0.0.0`` and 14540 to stand in for
    MAVSDK's ``udpin://0.0.0.0:14540`` in front of a real drone); the agent side is always on
    ``agent_host`` (loopback).
    """

    def __init__(
        self,
        *,
        vehicle_port: int | None = None,
        host: str = ports.LOOPBACK,
        agent_host: str = ports.LOOPBACK,
        tlog_path: Path | None = None,
    ) -> None:
        self.host = host
        self.agent_host = agent_host
        self._vehicle_socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._agent_socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._vehicle_socket.bind((host, vehicle_port or 0))
            self._agent_socket.bind((agent_host, 0))
        except OSError as error:
            self._vehicle_socket.close()
            self._agent_socket.close()
            raise LinkError(
                f"MAVLink relay cannot bind UDP {host}:{vehicle_port or 0} ({error}); is another agent "
                "or ground station listening there?"
            ) from None
        self.vehicle_port = int(self._vehicle_socket.getsockname()[1])
        self.agent_port = int(self._agent_socket.getsockname()[1])
        self._vehicle_address: tuple[str, int] | None = None
        self._agent_address: tuple[str, int] | None = None
        self._tlog: BinaryIO | None = tlog_path.open("wb") if tlog_path is not None else None
        self.tlog_path = tlog_path
        self._parser = mavlink2.MAVLink(None)
        self._parser.robust_parsing = True
        self._stop = threading.Event()
        self._cut = threading.Event()
        self._lock = threading.Lock()
        self.stats = RelayStats()
        self.vehicle_mode: str | None = None
        self.vehicle_armed: bool | None = None
        #: the reason of the vehicle's last failsafe, from its STATUSTEXT (None until one engages)
        self.vehicle_failsafe_reason: str | None = None
        self.cut_time_s: float | None = None
        self._thread = threading.Thread(target=self._run, name="mavlink-relay", daemon=True)

    @property
    def agent_url(self) -> str:
        """The MAVSDK URL the agent connects to (it sends first, so the relay learns where it is)."""
        return f"udpout://{self.agent_host}:{self.agent_port}"

    def start(self) -> MavlinkRelay:
        self._thread.start()
        return self

    def cut(self) -> None:
        """Simulated link loss: stop forwarding both ways (recording goes on)."""
        if not self._cut.is_set():
            self.cut_time_s = time.monotonic()
            self._cut.set()
            _log.info("relay: link cut")

    @property
    def is_cut(self) -> bool:
        return self._cut.is_set()

    def _record(self, data: bytes) -> None:
        if self._tlog is not None:
            self._tlog.write(struct.pack(">Q", int(time.time() * 1e6)) + data)

    def _watch(self, data: bytes) -> None:
        try:
            messages = self._parser.parse_buffer(data) or []
        except Exception:  # a malformed datagram is forwarded as is; only the tap skips it
            return
        for message in messages:
            if message.get_srcComponent() != mavlink2.MAV_COMP_ID_AUTOPILOT1:
                continue
            if message.get_type() == "STATUSTEXT":
                text = str(message.text)
                if text.startswith(FAILSAFE_TEXT_PREFIX):
                    # "Failsafe activated: <reason>, <action>" (PX4's wording, and the simulator's)
                    with self._lock:
                        self.vehicle_failsafe_reason = (
                            text[len(FAILSAFE_TEXT_PREFIX) :].rsplit(",", 1)[0].strip()
                        )
                continue
            if message.get_type() != "HEARTBEAT":
                continue
            mode = px4_mode_name(int(message.custom_mode))
            armed = bool(message.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
            if mode != self.vehicle_mode or armed != self.vehicle_armed:
                with self._lock:
                    self.vehicle_mode, self.vehicle_armed = mode, armed
                    self.stats.mode_changes.append(ModeChange(time.monotonic(), mode, armed, self.is_cut))

    def _run(self) -> None:
        sockets = [self._vehicle_socket, self._agent_socket]
        while not self._stop.is_set():
            try:
                readable, _, _ = select.select(sockets, [], [], 0.1)
            except OSError:
                break
            for sock in readable:
                try:
                    data, address = sock.recvfrom(65535)
                except OSError:
                    continue
                self._record(data)
                if sock is self._vehicle_socket:
                    self._vehicle_address = address
                    self._watch(data)
                    target = self._agent_address
                    out = self._agent_socket
                    if target is None and not self._cut.is_set():
                        self.stats.dropped_before_agent += 1
                        continue
                else:
                    self._agent_address = address
                    target = self._vehicle_address
                    out = self._vehicle_socket
                if self._cut.is_set() or target is None:
                    self.stats.dropped_after_cut += int(self._cut.is_set())
                    continue
                try:
                    out.sendto(data, target)
                except OSError as error:
                    _log.debug("relay send failed: %s", error)
                    continue
                if out is self._agent_socket:
                    self.stats.to_agent += 1
                else:
                    self.stats.to_vehicle += 1

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        for sock in (self._vehicle_socket, self._agent_socket):
            sock.close()
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None

    def __enter__(self) -> MavlinkRelay:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class TlogMessage:
    time_s: float  # Unix time
    source_system: int
    source_component: int
    type: str
    message: object


def read_tlog(path: Path) -> list[TlogMessage]:
    """Every parseable MAVLink message of a .tlog, in order."""
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    messages: list[TlogMessage] = []
    data = path.read_bytes()
    offset = 0
    # Records are (8-byte timestamp, one packet); a packet's length is in its header.
    while offset + 8 < len(data):
        (usec,) = struct.unpack(">Q", data[offset : offset + 8])
        offset += 8
        magic = data[offset]
        if magic == 0xFD and offset + 10 <= len(data):
            length = 12 + data[offset + 1] + (13 if data[offset + 2] & 0x01 else 0)
        elif magic == 0xFE and offset + 6 <= len(data):
            length = 8 + data[offset + 1]
        else:
            break
        packet = data[offset : offset + length]
        offset += length
        try:
            parsed = parser.parse_buffer(packet) or []
        except Exception:
            continue
        for message in parsed:
            messages.append(
                TlogMessage(
                    usec / 1e6,
                    message.get_srcSystem(),
                    message.get_srcComponent(),
                    message.get_type(),
                    message,
                )
            )
    return messages


#: Messages from a ground station that make the vehicle do something (what --dry-run must never send).
ACTUATING_COMMANDS = frozenset(
    {
        mavlink2.MAV_CMD_NAV_WAYPOINT,
        mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        mavlink2.MAV_CMD_NAV_LAND,
        mavlink2.MAV_CMD_NAV_TAKEOFF,
        mavlink2.MAV_CMD_DO_SET_MODE,
        mavlink2.MAV_CMD_DO_CHANGE_SPEED,
        mavlink2.MAV_CMD_DO_SET_HOME,
        mavlink2.MAV_CMD_DO_REPOSITION,
        mavlink2.MAV_CMD_MISSION_START,
        mavlink2.MAV_CMD_COMPONENT_ARM_DISARM,
    }
)
ACTUATING_MESSAGES = frozenset(
    {
        "SET_POSITION_TARGET_LOCAL_NED",
        "SET_POSITION_TARGET_GLOBAL_INT",
        "SET_ATTITUDE_TARGET",
        "MANUAL_CONTROL",
        "RC_CHANNELS_OVERRIDE",
        "MISSION_COUNT",
        "MISSION_ITEM_INT",
        "SET_MODE",
    }
)


def actuating_messages(messages: list[TlogMessage], *, vehicle_system: int = 1) -> list[TlogMessage]:
    """Messages not from the vehicle that would command it (arm, modes, setpoints, missions)."""
    found = []
    for item in messages:
        if item.source_system == vehicle_system and item.source_component == mavlink2.MAV_COMP_ID_AUTOPILOT1:
            continue
        if item.type in ACTUATING_MESSAGES or (
            item.type in ("COMMAND_LONG", "COMMAND_INT")
            and int(getattr(item.message, "command", -1)) in ACTUATING_COMMANDS
        ):
            found.append(item)
    return found


__all__ = [
    "ACTUATING_COMMANDS",
    "ACTUATING_MESSAGES",
    "MavlinkRelay",
    "ModeChange",
    "RelayStats",
    "TlogMessage",
    "actuating_messages",
    "px4_mode_name",
    "read_tlog",
]
