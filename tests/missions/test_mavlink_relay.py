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
        assert relay.agent_url == f"udpout://127.0.0.1:{relay.agent_port}"
        agent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        agent.bind(("127.0.0.1", 0))  # like MAVSDK's udpout: any port, it sends first
        agent_mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
        try:
            # Before the agent has spoken, the relay has nowhere to forward the vehicle's packets.
            vehicle.sendto(_heartbeat(vehicle_mav, OFFBOARD, True), ("127.0.0.1", relay.vehicle_port))
            assert _recv(agent, 0.5) is None
            gcs_heartbeat = agent_mav.heartbeat_encode(6, 8, 0, 0, 0)
            agent.sendto(bytes(gcs_heartbeat.pack(agent_mav)), ("127.0.0.1", relay.agent_port))
            first = _recv(vehicle)
            assert first is not None and vehicle_mav.parse_buffer(first)[0].get_type() == "HEARTBEAT"
            vehicle.sendto(_heartbeat(vehicle_mav, OFFBOARD, True), ("127.0.0.1", relay.vehicle_port))
            data = _recv(agent)
            assert data is not None and agent_mav.parse_buffer(data)[0].get_type() == "HEARTBEAT"
            # The agent replies to the relay; the relay forwards it to the vehicle.
            arm = agent_mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            agent.sendto(bytes(arm.pack(agent_mav)), ("127.0.0.1", relay.agent_port))
            back = _recv(vehicle)
            assert back is not None and vehicle_mav.parse_buffer(back)[0].command == 400
            assert relay.stats.dropped_before_agent == 1
            relay.cut()
            vehicle.sendto(_heartbeat(vehicle_mav, RTL, True), ("127.0.0.1", relay.vehicle_port))
            failsafe = vehicle_mav.statustext_encode(2, b"Failsafe activated: offboard setpoints lost, land")
            vehicle.sendto(bytes(failsafe.pack(vehicle_mav)), ("127.0.0.1", relay.vehicle_port))
            assert _recv(agent, 0.5) is None, "nothing crosses a cut link"
            deadline = time.monotonic() + 20.0  # generous: milliseconds when idle
            while relay.vehicle_mode != "return" and time.monotonic() < deadline:
                time.sleep(0.02)
            assert relay.vehicle_mode == "return"
            assert relay.stats.mode_changes[-1].after_cut
            deadline = time.monotonic() + 2.0
            while relay.vehicle_failsafe_reason is None and time.monotonic() < deadline:
                time.sleep(0.02)
            assert relay.vehicle_failsafe_reason == "offboard setpoints lost"
        finally:
            agent.close()
    vehicle.close()
    messages = read_tlog(tlog)
    assert [m.type for m in messages] == [
        "HEARTBEAT",  # the vehicle's, before the agent spoke (recorded, not forwarded)
        "HEARTBEAT",  # the agent's first packet
        "HEARTBEAT",
        "COMMAND_LONG",
        "HEARTBEAT",
        "STATUSTEXT",
    ]
    assert [m.type for m in actuating_messages(messages)] == ["COMMAND_LONG"]


def test_px4_mode_names() -> None:
    assert px4_mode_name(OFFBOARD) == "offboard"
    assert px4_mode_name(RTL) == "return"
    assert px4_mode_name((4 << 16) | (6 << 24)) == "land"
    assert px4_mode_name((4 << 16) | (3 << 24)) == "hold"
