"""The MAVLink endpoint at packet level, with a plain pymavlink client on 127.0.0.1.

Checks the details MAVSDK, MAVProxy and QGroundControl rely on (reference §1): heartbeat
encoding, AUTOPILOT_VERSION capabilities, ACK of every command and of retransmissions,
REQUEST_MESSAGE / SET_MESSAGE_INTERVAL, the parameter protocol with INT32 bytewise encoding,
the mission protocol with every item type MAVSDK sends, signing, and the .tlog.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2
from sitl_support import running_sim, wait_until

from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.mavlink_telemetry import carries_horizontal_position
from uasnav.sim.telemetry_log import count_position_messages, read_tlog

pytestmark = pytest.mark.sitl
M = mavlink2


class RawClient:
    """A pymavlink ground station (245/190, like MAVSDK) bound where the vehicle sends."""

    def __init__(self, port: int, *, signing_key: bytes | None = None, wait: bool = True) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=245, source_component=190, dialect="common"
        )
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True)
        self.mav = self.conn.mav
        if wait:
            assert self.conn.wait_heartbeat(timeout=5) is not None, "no heartbeat from the vehicle"

    # Replies come within milliseconds on an idle machine; 5 s leaves room for a loaded one.
    def recv(self, kind: str | list[str], timeout_s: float = 5.0, condition=None):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(
                type=kind, blocking=True, timeout=max(0.01, deadline - time.monotonic())
            )
            if msg is not None and (condition is None or condition(msg)):
                return msg
        return None

    def command(self, command: int, *params: float, timeout_s: float = 5.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(1, 1, command, 0, *p)
        return self.recv("COMMAND_ACK", timeout_s, lambda m: m.command == command)

    def close(self) -> None:
        self.conn.close()


def _client(sim, **kw) -> RawClient:
    return RawClient(sim.endpoint.config.api_remote_port, **kw)


def test_identity_commands_params_and_streams(tmp_path: Path) -> None:
    with running_sim(log_dir=str(tmp_path), params={"MIS_TAKEOFF_ALT": 4.0}) as sim:
        client = _client(sim)
        try:
            hb = client.recv("HEARTBEAT", condition=lambda m: m.get_srcComponent() == 1)
            assert (hb.type, hb.autopilot) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4)
            assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not hb.base_mode & 128
            assert hb.custom_mode == Px4Mode.AUTO_LOITER.custom_mode == 50593792
            assert hb.system_status == M.MAV_STATE_STANDBY
            assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1

            ack = client.command(512, 148)
            assert ack.result == M.MAV_RESULT_ACCEPTED and (ack.target_system, ack.target_component) == (
                245,
                190,
            )
            version = client.recv("AUTOPILOT_VERSION")
            assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            assert not version.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP
            assert client.command(512, 397).result == M.MAV_RESULT_UNSUPPORTED
            assert client.command(520, 1).result == M.MAV_RESULT_ACCEPTED
            assert client.command(512, 242).result == M.MAV_RESULT_ACCEPTED
            assert client.recv("HOME_POSITION") is not None
            assert client.command(31337).result == M.MAV_RESULT_UNSUPPORTED
            # TIMESYNC and PING are answered as PX4 answers them.
            client.mav.timesync_send(0, 123456789)
            sync = client.recv("TIMESYNC", condition=lambda m: m.ts1 == 123456789)
            assert sync is not None and sync.tc1 > 0
            client.mav.ping_send(42, 7, 0, 0)
            pong = client.recv("PING", condition=lambda m: m.seq == 7)
            assert pong is not None and (pong.time_usec, pong.target_system, pong.target_component) == (
                42,
                245,
                190,
            )

            # SET_MESSAGE_INTERVAL: ATTITUDE down to 2 Hz (sim time), then off.
            assert client.command(511, 30, 500_000).result == M.MAV_RESULT_ACCEPTED
            client.conn.recv_match(type="ATTITUDE", blocking=True, timeout=1)
            first = client.recv("ATTITUDE", 1.0)
            last, n = first, 0
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                msg = client.recv("ATTITUDE", 0.3)
                if msg is not None:
                    last, n = msg, n + 1
            sim_rate = n / ((last.time_boot_ms - first.time_boot_ms) / 1000.0)  # per simulated second
            assert 1.5 <= sim_rate <= 2.5, f"ATTITUDE at {sim_rate:.2f} Hz sim, asked 2 Hz"
            assert client.command(511, 30, -1).result == M.MAV_RESULT_ACCEPTED

            # Parameters: REAL32 plainly, INT32 bytewise; set echoes; list is complete.
            client.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
            value = client.recv("PARAM_VALUE", condition=lambda m: m.param_id == "MIS_TAKEOFF_ALT")
            assert value.param_type == M.MAV_PARAM_TYPE_REAL32 and value.param_value == pytest.approx(4.0)
            wire = struct.unpack("<f", struct.pack("<i", 3))[0]
            client.mav.param_set_send(1, 1, b"NAV_DLL_ACT", wire, M.MAV_PARAM_TYPE_INT32)
            echo = client.recv("PARAM_VALUE", condition=lambda m: m.param_id == "NAV_DLL_ACT")
            assert echo.param_type == M.MAV_PARAM_TYPE_INT32
            assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 3
            assert sim.params.get("NAV_DLL_ACT") == 3
            client.mav.param_set_send(
                1, 1, b"MIS_TAKEOFF_ALT", 500.0, M.MAV_PARAM_TYPE_REAL32
            )  # out of range
            echo = client.recv("PARAM_VALUE", condition=lambda m: m.param_id == "MIS_TAKEOFF_ALT")
            assert echo.param_value == pytest.approx(4.0)
            client.mav.param_request_list_send(1, 1)
            seen: dict[int, str] = {}
            count = len(sim.params)
            deadline = time.monotonic() + 20.0  # generous; about 0.1 s on an idle machine
            while len(seen) < count and time.monotonic() < deadline:
                msg = client.recv("PARAM_VALUE", 0.5)
                if msg is not None:
                    assert msg.param_count == count
                    seen[msg.param_index] = msg.param_id
            assert sorted(seen) == list(range(count))
            assert {"MIS_TAKEOFF_ALT", "RTL_RETURN_ALT", "COM_OF_LOSS_T", "GF_ACTION"} <= set(seen.values())

            # Offboard without setpoints is refused; take-off while disarmed selects Takeoff mode
            # (PX4 v1.14 on: arming would then climb), so back to Hold; arming then takes effect in
            # the heartbeat.
            assert client.command(176, 1, 6, 0).result == M.MAV_RESULT_TEMPORARILY_REJECTED
            assert client.command(22, *([math.nan] * 7)).result == M.MAV_RESULT_ACCEPTED
            assert sim.commander.mode is Px4Mode.AUTO_TAKEOFF and not sim.commander.armed
            assert client.command(176, 1, 4, 3).result == M.MAV_RESULT_ACCEPTED
            assert client.command(400, 1).result == M.MAV_RESULT_ACCEPTED
            hb = client.recv("HEARTBEAT", condition=lambda m: m.base_mode & 128)
            assert hb is not None and hb.system_status == M.MAV_STATE_ACTIVE

            # Retransmissions (identical COMMAND_LONG) are all ACKed, the command runs once.
            handled = sim.endpoint.stats.commands_handled
            for _ in range(3):
                client.mav.command_long_send(1, 1, 22, 0, *([math.nan] * 7))
            acks = [client.recv("COMMAND_ACK", 2.0, lambda m: m.command == 22) for _ in range(3)]
            assert all(a is not None and a.result == M.MAV_RESULT_ACCEPTED for a in acks)
            assert sim.endpoint.stats.commands_handled == handled + 1
            assert sim.endpoint.stats.duplicate_commands >= 2

            # Offboard body-velocity setpoints (type_mask as MAVSDK) admit OFFBOARD. Streamed at
            # 20 Hz from a thread for as long as it takes, as MAVSDK streams them: a loaded machine
            # may stretch the gaps, and PX4 (and this vehicle) admit any setpoint younger than
            # COM_OF_LOSS_T, so the judgement no longer hangs on the stream's wall-clock rate.
            assert client.recv("HEARTBEAT", 10.0, lambda m: m.custom_mode == Px4Mode.AUTO_LOITER.custom_mode)
            streaming = threading.Event()
            streaming.set()

            def stream() -> None:
                for _ in range(2000):  # bounded: 100 s at 20 Hz
                    if not streaming.is_set():
                        return
                    client.mav.set_position_target_local_ned_send(
                        0, 1, 1, M.MAV_FRAME_BODY_NED, 0x9C7 | 0x400, 0, 0, 0, 1.0, 0.0, 0.0, 0, 0, 0, 0, 0.0
                    )
                    time.sleep(0.05)

            streamer = threading.Thread(target=stream, daemon=True)
            streamer.start()
            try:
                wait_until(
                    lambda: sim.endpoint.stats.offboard_setpoints >= 3, 10.0, what="setpoints", sim=sim
                )
                assert client.command(176, 1, 6, 0).result == M.MAV_RESULT_ACCEPTED
                assert client.recv("HEARTBEAT", 5.0, lambda m: m.custom_mode == Px4Mode.OFFBOARD.custom_mode)
            finally:
                streaming.clear()
                streamer.join(5.0)
        finally:
            client.close()
    # The tlog replays through pymavlink and holds both directions.
    messages = read_tlog(tmp_path / "flight.tlog")
    sources = {m.get_srcSystem() for m in messages}
    assert {1, 245} <= sources
    kinds = {m.get_type() for m in messages}
    assert {"HEARTBEAT", "COMMAND_LONG", "COMMAND_ACK", "GLOBAL_POSITION_INT", "PARAM_VALUE"} <= kinds
    assert count_position_messages(tmp_path / "flight.tlog") > 0
    header = (tmp_path / "ground_truth.csv").read_text().splitlines()
    assert header[0].startswith("time_s,east_m,north_m,up_m") and len(header) > 10


def _mission_items(sim) -> list[tuple]:
    """A mission like MAVSDK's expansion: every item type of reference §1.9, frames 0/2/3/5/6."""
    lat, lon, _ = sim.georef.geodetic_from_enu((0.0, 10.0, 0.0))
    la, lo = round(float(lat) * 1e7), round(float(lon) * 1e7)
    return [
        (3, 16, 0.0, 1.0, 0.0, math.nan, la, lo, 6.0),
        (2, 178, 1.0, 4.0, -1.0, 0.0, 0, 0, math.nan),
        (2, 1001, 0, 0, 0, 0, 0, 0, math.nan),
        (2, 1000, -90.0, 0.0, math.nan, math.nan, 0, 0, math.nan),
        (2, 2000, 0, 0, 1, 0, 0, 0, math.nan),
        (2, 2001, 0, 0, 0, 0, 0, 0, math.nan),
        (2, 2500, 0, 0, 0, 0, 0, 0, math.nan),
        (2, 2501, 0, 0, 0, 0, 0, 0, math.nan),
        (2, 206, 0, 0, 0, 0, 0, 0, math.nan),
        (2, 93, 0.5, -1, -1, -1, 0, 0, math.nan),
        (6, 16, 0.0, 1.0, 0.0, math.nan, la + 500, lo, 6.0),
        (5, 16, 0.0, 1.0, 0.0, math.nan, la + 1000, lo, sim.georef.altitude_m + 6.0),
        (0, 16, 0.0, 1.0, 0.0, math.nan, la + 1500, lo, sim.georef.altitude_m + 6.0),
        (3, 3000, 3, 0, 0, 0, 0, 0, math.nan),
        (3, 21, 0, 0, 0, math.nan, la, lo, 0.0),
        (2, 20, 0, 0, 0, 0, 0, 0, math.nan),
    ]


def test_mission_protocol_upload_download_clear_and_fence() -> None:
    with running_sim() as sim:
        client = _client(sim)
        try:
            items = _mission_items(sim)
            client.mav.mission_count_send(1, 1, len(items), 0)
            for expected in range(len(items)):
                request = client.recv("MISSION_REQUEST_INT")
                assert request is not None and request.seq == expected
                if expected == 3:  # drop one reply: the vehicle asks again after its time-out
                    again = client.recv("MISSION_REQUEST_INT", 3.0)
                    assert again is not None and again.seq == 3
                frame, command, p1, p2, p3, p4, x, y, z = items[expected]
                client.mav.mission_item_int_send(
                    1, 1, expected, frame, command, int(expected == 0), 1, p1, p2, p3, p4, x, y, z, 0
                )
            ack = client.recv("MISSION_ACK")
            assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
            stored = sim.commander.mission_items
            assert [i.command for i in stored] == [it[1] for it in items]
            current = client.recv("MISSION_CURRENT", 4.0)
            assert (
                current.seq == 0 and current.total == len(items) and current.mission_state == 2
            )  # NOT_STARTED

            client.mav.mission_request_list_send(1, 1, 0)
            count = client.recv("MISSION_COUNT")
            assert count.count == len(items)
            for seq in range(count.count):
                client.mav.mission_request_int_send(1, 1, seq, 0)
                item = client.recv("MISSION_ITEM_INT", condition=lambda m, s=seq: m.seq == s)
                frame, command, *_, x, y, z = items[seq]
                assert (item.frame, item.command, item.x, item.y) == (frame, command, x, y)
            client.mav.mission_ack_send(1, 1, 0, 0)

            # Fence and rally lists (QGroundControl asks for both at connect).
            for mission_type in (1, 2):
                client.mav.mission_request_list_send(1, 1, mission_type)
                reply = client.recv("MISSION_COUNT", condition=lambda m, t=mission_type: m.mission_type == t)
                assert reply.count == 0

            client.mav.mission_clear_all_send(1, 1, 0)
            ack = client.recv("MISSION_ACK")
            assert ack.type == M.MAV_MISSION_ACCEPTED and sim.commander.mission_items == []
        finally:
            client.close()


def test_signing_drops_unsigned_and_wrongly_signed_packets(tmp_path: Path) -> None:
    key = bytes(range(32))
    key_file = tmp_path / "key.bin"
    key_file.write_bytes(key)
    with running_sim(signing_key_file=str(key_file)) as sim:
        unsigned = _client(sim)  # the vehicle's heartbeats still arrive (they are signed; we do not check)
        try:
            ack = unsigned.command(400, 1, timeout_s=1.0)
            assert ack is None and not sim.commander.armed
            assert sim.endpoint.stats.rejected_signature >= 1
        finally:
            unsigned.close()
        # A wrong key: the client cannot verify the vehicle either, so nothing to wait for.
        wrong = _client(sim, signing_key=bytes(32), wait=False)
        try:
            before = sim.endpoint.stats.rejected_signature
            wrong.conn.recv_match(blocking=True, timeout=1.0)  # learn the vehicle's address
            wrong.command(400, 1, timeout_s=1.0)
            assert not sim.commander.armed
            assert sim.endpoint.stats.rejected_signature > before
        finally:
            wrong.close()
        good = _client(sim, signing_key=key)
        try:
            hb = good.recv("HEARTBEAT", condition=lambda m: m.get_srcComponent() == 1)
            assert hb.get_signed() if hasattr(hb, "get_signed") else True
            ack = good.command(400, 1)
            assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED and sim.commander.armed
        finally:
            good.close()


def test_carries_horizontal_position_definition() -> None:
    mav = mavlink2.MAVLink(None)
    nan = math.nan
    assert carries_horizontal_position(mav.global_position_int_encode(0, 1, 2, 3, 4, 0, 0, 0, 0))
    assert not carries_horizontal_position(mav.local_position_ned_encode(0, nan, nan, -5.0, 1.0, 0.0, 0.0))
    assert carries_horizontal_position(mav.local_position_ned_encode(0, 1.0, nan, -5.0, 1.0, 0.0, 0.0))
    assert not carries_horizontal_position(
        mav.gps_raw_int_encode(0, 0, 0, 0, 0, 65535, 65535, 65535, 65535, 0)
    )
    assert not carries_horizontal_position(mav.attitude_encode(0, 0, 0, 0, 0, 0, 0))
