"""The MAVLink relay: forwards both ways, records a readable tlog, cuts the link, tracks the mode."""

from __future__ import annotations

import socket
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.missions.mavlink_relay import MavlinkRelay, actuating_messages, px4_mode_name, read_tlog

OFFBOARD = 6 << 16
RTL = (4 << 16) | (5 << 24)


def _heartbeat(mav: mavlink2.MAVLink, custom_mode: int, armed: bool) -> bytes:
    msg = mav.heartbeat_encode(2, 12, 1 | (128 if armed else 0), custom_mode, 4)
    return bytes(msg.pack(mav))


def _recv(sock: socket.socket, timeout_s: float = 10.0) -> bytes | None:
    sock.settimeout(timeout_s)
    try:
        return sock.recvfrom(65535)[0]
    except TimeoutError:
        return None


def test_relay_forwards_records_and_cuts(tmp_path: Path) -> None:
    tlog = tmp_path / "link.tlog"
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", 0))
    vehicle_mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    with MavlinkRelay(tlog_path=tlog) as relay:
        agent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        agent.bind(("127.0.0.1", relay.agent_port))
        agent_mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
        try:
            vehicle.sendto(_heartbeat(vehicle_mav, OFFBOARD, True), ("127.0.0.1", relay.vehicle_port))
            data = _recv(agent)
            assert data is not None and agent_mav.parse_buffer(data)[0].get_type() == "HEARTBEAT"
            # The agent replies to where the packet came from; the relay forwards it to the vehicle.
            arm = agent_mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            agent.sendto(bytes(arm.pack(agent_mav)), _source_of(relay))
            back = _recv(vehicle)
            assert back is not None and vehicle_mav.parse_buffer(back)[0].command == 400
            relay.cut()
            vehicle.sendto(_heartbeat(vehicle_mav, RTL, True), ("127.0.0.1", relay.vehicle_port))
            assert _recv(agent, 0.5) is None, "nothing crosses a cut link"
            deadline = time.monotonic() + 20.0  # generous: milliseconds when idle
            while relay.vehicle_mode != "return" and time.monotonic() < deadline:
                time.sleep(0.02)
            assert relay.vehicle_mode == "return"
            assert relay.stats.mode_changes[-1].after_cut
        finally:
            agent.close()
    vehicle.close()
    messages = read_tlog(tlog)
    assert [m.type for m in messages] == ["HEARTBEAT", "COMMAND_LONG", "HEARTBEAT"]
    assert [m.type for m in actuating_messages(messages)] == ["COMMAND_LONG"]


def _source_of(relay: MavlinkRelay) -> tuple[str, int]:
    # The address the relay sends to the agent from (its agent-side socket).
    return relay._agent_socket.getsockname()  # type: ignore[no-any-return]


def test_px4_mode_names() -> None:
    assert px4_mode_name(OFFBOARD) == "offboard"
    assert px4_mode_name(RTL) == "return"
    assert px4_mode_name((4 << 16) | (6 << 24)) == "land"
    assert px4_mode_name((4 << 16) | (3 << 24)) == "hold"
