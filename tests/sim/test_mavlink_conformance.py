"""PX4 conformance details (issue 11, #12 and #11): MAV_CMD_GET_MESSAGE_INTERVAL answered as PX4
answers it, STATUSTEXT longer than 50 characters in chunks (``id``, ``chunk_seq``), and a refused
mission upload that says why."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2
from sitl_support import running_sim
from test_mavlink_protocol import RawClient

from uasnav.sim.commander import StatusText
from uasnav.sim.flight_modes import Severity
from uasnav.sim.mavlink_endpoint import statustext_messages

M = mavlink2


def reassemble(messages: list) -> list[str]:
    """Texts as MAVSDK joins them (core/mavlink_statustext_handler.cpp): by ``id`` until a short chunk."""
    texts: list[str] = []
    pending: dict[int, str] = {}
    for msg in messages:
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii")
        text = text.split("\x00", 1)[0]
        if msg.id == 0:
            texts.append(text)
            continue
        pending[msg.id] = pending.get(msg.id, "") + text
        if len(text) < 50:
            texts.append(pending.pop(msg.id))
    return texts


@pytest.mark.parametrize("length", [0, 1, 49, 50, 51, 99, 100, 101, 230])
def test_statustext_chunks_reassemble_to_the_whole_text(length: int) -> None:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    text = "".join(chr(ord("a") + i % 26) for i in range(length))
    messages = statustext_messages(mav, StatusText(Severity.WARNING, text), 7)
    decoded = [mav.decode(bytearray(m.pack(mav))) for m in messages]  # through the wire format
    assert reassemble(decoded) == [text]
    assert all(m.severity == Severity.WARNING for m in decoded)
    if length <= 50:
        assert len(decoded) == 1 and decoded[0].id == 0 and decoded[0].chunk_seq == 0
    else:
        assert [m.chunk_seq for m in decoded] == list(range(len(decoded)))
        assert {m.id for m in decoded} == {7}
        assert len(decoded) == length // 50 + 1  # a multiple of 50 ends with an empty chunk


@pytest.mark.sitl
def test_get_message_interval_answers_with_message_interval_then_ack() -> None:
    with running_sim() as sim:
        client = RawClient(sim.endpoint.config.api_remote_port)
        try:

            def ask(msg_id: float) -> tuple[object, object, bool]:
                client.mav.command_long_send(1, 1, 510, 0, msg_id, 0, 0, 0, 0, 0, 0)
                first = client.recv(
                    ["MESSAGE_INTERVAL", "COMMAND_ACK"],
                    3.0,
                    lambda m: m.get_type() == "MESSAGE_INTERVAL" or m.command == 510,
                )
                interval = first if first is not None and first.get_type() == "MESSAGE_INTERVAL" else None
                ack = client.recv("COMMAND_ACK", 3.0, lambda m: m.command == 510) if interval else first
                return interval, ack, interval is not None

            interval, ack, before_ack = ask(M.MAVLINK_MSG_ID_ATTITUDE)
            assert before_ack and ack.result == M.MAV_RESULT_ACCEPTED  # PX4's order: the value, then the ACK
            assert (
                interval.message_id == M.MAVLINK_MSG_ID_ATTITUDE and interval.interval_us == 20_000
            )  # 50 Hz
            assert client.command(511, M.MAVLINK_MSG_ID_ATTITUDE, 250_000).result == M.MAV_RESULT_ACCEPTED
            assert ask(M.MAVLINK_MSG_ID_ATTITUDE)[0].interval_us == 250_000
            assert client.command(511, M.MAVLINK_MSG_ID_ATTITUDE, -1).result == M.MAV_RESULT_ACCEPTED
            assert ask(M.MAVLINK_MSG_ID_ATTITUDE)[0].interval_us == -1  # off, can be turned on
            assert ask(M.MAVLINK_MSG_ID_HEARTBEAT)[0].interval_us == 1_000_000
            unknown, ack, _ = ask(60_000)
            assert unknown.interval_us == 0 and ack.result == M.MAV_RESULT_ACCEPTED  # not available
            _, ack, sent = ask(math.nan)
            assert not sent and ack.result == M.MAV_RESULT_DENIED
        finally:
            client.close()


@pytest.mark.sitl
def test_a_mission_far_from_the_world_is_refused_with_a_statustext_saying_why() -> None:
    """MAVSDK's examples fly near Zurich; this vehicle's world is in Ohio unless the home moves it."""
    with running_sim() as sim:
        client = RawClient(sim.endpoint.config.api_remote_port)
        try:
            client.mav.mission_count_send(1, 1, 1, 0)
            assert client.recv("MISSION_REQUEST_INT") is not None
            client.mav.mission_item_int_send(
                1, 1, 0, 6, 16, 1, 1, 0, 1.0, 0, math.nan, 473981703, 85456490, 10.0, 0
            )
            chunks = []
            ack = None
            for _ in range(50):  # bounded: the ACK and the STATUSTEXT chunks, in any order
                msg = client.recv(["MISSION_ACK", "STATUSTEXT"], 3.0)
                if msg is None:
                    break
                if msg.get_type() == "MISSION_ACK":
                    ack = msg
                else:
                    chunks.append(msg)
                if ack is not None and reassemble(chunks):
                    break
            assert ack is not None and ack.type == M.MAV_MISSION_INVALID_PARAM5_X
            texts = [t for t in reassemble(chunks) if t.startswith("Mission rejected")]
            assert texts, f"no STATUSTEXT said why: {reassemble(chunks)}"
            assert len(texts[0]) > 50  # sent in chunks, not cut at 50 characters
            assert "item 0 (47.398170, 8.545649)" in texts[0] and "km from the vehicle's world" in texts[0]
            assert "PX4_HOME_LAT" in texts[0]
        finally:
            client.close()
