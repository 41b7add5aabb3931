"""A bounded fuzz of the MAVLink endpoint (issue 18, defect 12), on 127.0.0.1 only.

What an earlier fuzz found, and what PX4 does instead:

* COMMAND_LONGs with NaN parameters left a disarmed vehicle in AUTO_LAND: a command with NaN
  where PX4 reads a number (``DO_SET_MODE``'s base mode, arm/disarm's param1, ...) is DENIED,
  with a STATUSTEXT, and nothing changes;
* a PARAM_REQUEST_READ went unanswered: every known name or index gets its PARAM_VALUE, an
  unknown one PX4's ``[pm] unknown param`` STATUSTEXT;
* correctly signed ARM and DISARM went unanswered: with a fuzzer sending unsigned, wrongly
  signed and garbage packets beside it, the signed client gets every ACK.

Every loop is bounded in count and in time (``time.monotonic()`` deadlines); the fuzz is seeded.
"""

from __future__ import annotations

import math
import random
import socket
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2
from sitl_support import running_sim

from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.px4_params import PARAM_SPECS

pytestmark = pytest.mark.sitl
M = mavlink2
NAN = math.nan
FUZZ_DATAGRAMS = 1500
WALL_LIMIT_S = 60.0
FUZZ_IN_FLIGHT = 32  # datagrams sent and not yet read by the vehicle

# (command, params with NaN where PX4 needs a number): each must be DENIED, changing nothing.
NAN_REQUIRED = [
    (M.MAV_CMD_DO_SET_MODE, (NAN, 4, 6)),  # base mode NaN: the old code went to AUTO_LAND
    (M.MAV_CMD_DO_SET_MODE, (1, NAN, 6)),
    (M.MAV_CMD_DO_SET_MODE, (1, 4, NAN)),
    (M.MAV_CMD_COMPONENT_ARM_DISARM, (NAN, 21196)),
    (M.MAV_CMD_COMPONENT_ARM_DISARM, (NAN,)),
    (M.MAV_CMD_DO_CHANGE_SPEED, (1, NAN)),
    (M.MAV_CMD_DO_SET_HOME, (NAN, 0, 0, 0, 47.0, 8.0, 500.0)),
    (M.MAV_CMD_DO_SET_MISSION_CURRENT, (NAN,)),
    (M.MAV_CMD_DO_REPOSITION, (-1, NAN, 0, NAN, 40.0, -83.0, 250.0)),
    (M.MAV_CMD_SET_MESSAGE_INTERVAL, (NAN, 1000)),
    (M.MAV_CMD_SET_MESSAGE_INTERVAL, (105, NAN)),
    (M.MAV_CMD_REQUEST_MESSAGE, (NAN,)),
    (M.MAV_CMD_INJECT_FAILURE, (NAN, 1, 0)),
    (M.MAV_CMD_PREFLIGHT_CALIBRATION, (NAN, 0, 0, 0, 0, 0, 0)),
    (M.MAV_CMD_PREFLIGHT_CALIBRATION, (0, 0, 0, 0, NAN)),
]


class Client:
    def __init__(self, port: int, *, system: int = 245, signing_key: bytes | None = None) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=system, source_component=190, dialect="common"
        )
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True)
        self.mav = self.conn.mav
        assert self.conn.wait_heartbeat(timeout=10) is not None

    def recv(self, kind: str | list[str], timeout_s: float = 5.0, condition=None):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(
                type=kind, blocking=True, timeout=max(0.01, deadline - time.monotonic())
            )
            if msg is not None and (condition is None or condition(msg)):
                return msg
        return None

    def command(self, command: int, params: tuple[float, ...]):
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(1, 1, command, 0, *p)
        return self.recv("COMMAND_ACK", 5.0, lambda m: m.command == command)

    def statustext(self, needle: str, timeout_s: float = 5.0) -> str | None:
        """A STATUSTEXT containing ``needle``, its chunks (same id, 50 characters each) joined."""
        deadline = time.monotonic() + timeout_s
        parts: dict[int, list[str]] = {}
        while time.monotonic() < deadline:
            msg = self.recv("STATUSTEXT", max(0.01, deadline - time.monotonic()))
            if msg is None:
                return None
            text = msg.text if msg.id == 0 else "".join(parts.setdefault(msg.id, [])) + msg.text
            if msg.id != 0:
                parts[msg.id].append(msg.text)
                if len(msg.text) == 50:
                    continue
                del parts[msg.id]
            if needle in text:
                return text
        return None

    def heartbeat(self):
        return self.recv("HEARTBEAT", 5.0, lambda m: m.get_srcSystem() == 1 and m.get_srcComponent() == 1)

    def close(self) -> None:
        self.conn.close()


def test_nan_where_a_number_is_required_is_denied_and_changes_nothing() -> None:
    with running_sim() as sim:
        client = Client(sim.endpoint.config.api_remote_port)
        try:
            before = client.heartbeat()
            for command, params in NAN_REQUIRED:
                ack = client.command(command, params)
                assert ack is not None, f"no COMMAND_ACK for {command} {params}"
                assert ack.result == M.MAV_RESULT_DENIED, (command, params, ack.result)
                text = client.statustext("a number is required")
                assert text is not None, f"no STATUSTEXT saying why {command} was denied"
            after = client.heartbeat()
            assert (after.custom_mode, after.base_mode) == (before.custom_mode, before.base_mode)
            assert sim.commander.mode is Px4Mode.AUTO_LOITER and not sim.commander.armed
            # The same commands with numbers still work: DO_SET_MODE to Land and back to Hold.
            land = Px4Mode.AUTO_LAND
            assert client.command(M.MAV_CMD_DO_SET_MODE, (1, *land.value)).result == M.MAV_RESULT_ACCEPTED
            assert client.command(M.MAV_CMD_DO_SET_MODE, (1, 4, 3)).result == M.MAV_RESULT_ACCEPTED
        finally:
            client.close()


def _random_command(rng: random.Random) -> tuple[int, list[float]]:
    commands = [
        11,
        16,
        17,
        20,
        21,
        22,
        34,
        176,
        178,
        179,
        192,
        224,
        241,
        300,
        400,
        420,
        511,
        512,
        519,
        520,
        4242,
    ]
    specials = [NAN, math.inf, -math.inf, 0.0, -1.0, 1.0, 1e30, 21196.0]
    params = [rng.choice(specials) if rng.random() < 0.5 else rng.uniform(-1e4, 1e4) for _ in range(7)]
    return rng.choice(commands), params


def test_bounded_fuzz_leaves_every_request_answered(tmp_path: Path) -> None:
    rng = random.Random(20_22)
    with running_sim() as sim:
        port = sim.endpoint.config.api_remote_port
        client = Client(port)
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        fuzzer = mavlink2.MAVLink(None, srcSystem=200, srcComponent=1)
        try:
            vehicle = ("127.0.0.1", sim.endpoint.api_port)
            deadline = time.monotonic() + WALL_LIMIT_S
            armed_before = sim.commander.armed
            link = sim.endpoint.stats.links["api"]
            sent = 0
            for _ in range(FUZZ_DATAGRAMS):
                if time.monotonic() > deadline:
                    break
                # Flow control: odd contents, not a flood (test_mavlink_flood.py floods). A
                # loaded machine reads slower than any fixed pace, so wait for the vehicle to
                # read what is in flight before sending more; nothing is lost in the kernel.
                while sent - link.datagrams_received > FUZZ_IN_FLIGHT and time.monotonic() < deadline:
                    time.sleep(0.002)
                sent += 1
                roll = rng.random()
                if roll < 0.4:
                    command, params = _random_command(rng)
                    msg = fuzzer.command_long_encode(1, 1, command, 0, *params)
                elif roll < 0.55:
                    name = rng.choice([s.name for s in PARAM_SPECS] + ["NO_SUCH_PARAM", "", "A" * 16])
                    msg = fuzzer.param_request_read_encode(1, 1, name.encode(), rng.choice([-1, 0, 5, 9999]))
                elif roll < 0.65:
                    msg = fuzzer.manual_control_encode(1, *(rng.randint(-32768, 32767) for _ in range(4)), 0)
                elif roll < 0.75:
                    q = [rng.choice([NAN, 1.0, 0.0, 1e30]) for _ in range(4)]
                    msg = fuzzer.set_attitude_target_encode(
                        0, 1, 1, rng.randint(0, 255), q, NAN, 0, 0, rng.random()
                    )
                else:
                    raw.sendto(rng.randbytes(rng.randint(1, 300)), vehicle)
                    continue
                raw.sendto(bytes(msg.pack(fuzzer)), vehicle)
            settle = time.monotonic() + 10.0
            while time.monotonic() < settle:  # until the vehicle has read everything sent
                seen = link.datagrams_received
                time.sleep(0.5)
                if link.datagrams_received == seen:
                    break
            assert sent > FUZZ_DATAGRAMS // 2, f"only {sent} datagrams sent in {WALL_LIMIT_S} s"
            assert link.bad_packets > 0 and link.datagrams_received >= 0.9 * sent
            # Still answering, and in the state it should be (no fuzzed arm flew it).
            assert sim.commander.armed == armed_before or not sim.commander.armed

            def ask(send, reply_kind: str, condition) -> bool:
                for _ in range(3):  # MAVSDK and QGroundControl retry a read three times
                    send()
                    if client.recv(reply_kind, 2.0, condition) is not None:
                        return True
                return False

            for spec in PARAM_SPECS[::7]:
                assert ask(
                    lambda name=spec.name: client.mav.param_request_read_send(1, 1, name.encode(), -1),
                    "PARAM_VALUE",
                    lambda m, name=spec.name: m.param_id == name,
                ), f"no PARAM_VALUE for {spec.name}"
            for index in (0, len(PARAM_SPECS) - 1):
                assert ask(
                    lambda i=index: client.mav.param_request_read_send(1, 1, b"", i),
                    "PARAM_VALUE",
                    lambda m, i=index: m.param_index == i,
                )
            client.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
            assert client.statustext("unknown param: NO_SUCH_PARAM") is not None  # PX4's answer
            # A forced disarm: ACKed, the vehicle disarmed and alive.
            assert client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, (0, 21196)) is not None
            assert client.heartbeat() is not None and not sim.commander.armed
        finally:
            raw.close()
            client.close()


def test_signed_arm_and_disarm_are_answered_beside_a_fuzzer(tmp_path: Path) -> None:
    key = bytes(range(32))
    key_file = tmp_path / "key.bin"
    key_file.write_bytes(key)
    rng = random.Random(18_12)
    with running_sim(signing_key_file=str(key_file)) as sim:
        port = sim.endpoint.config.api_remote_port
        client = Client(port, signing_key=key)
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        wrong = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)  # the client's ids, wrong key
        wrong.signing.secret_key = bytes(32)
        wrong.signing.sign_outgoing = True
        wrong.signing.timestamp = int((time.time() - 1420070400) * 1e5) + 10**9  # far in the future
        unsigned = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
        vehicle = ("127.0.0.1", sim.endpoint.api_port)
        try:
            deadline = time.monotonic() + WALL_LIMIT_S
            acks = 0
            for round_ in range(10):
                if time.monotonic() > deadline:
                    break
                for _ in range(40):  # the fuzz between the client's commands
                    source = rng.choice([wrong, unsigned])
                    msg = source.command_long_encode(
                        1, 1, 400, 0, rng.choice([0.0, 1.0, NAN]), 21196, 0, 0, 0, 0, 0
                    )
                    raw.sendto(bytes(msg.pack(source)) if rng.random() < 0.8 else rng.randbytes(40), vehicle)
                arm = client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
                assert arm is not None, f"round {round_}: signed ARM not answered"
                disarm = client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, (0,))
                assert disarm is not None, f"round {round_}: signed DISARM not answered"
                acks += 2
            assert acks == 20
            assert sim.endpoint.stats.rejected_signature > 0  # the fuzzer's packets were dropped
            assert not sim.commander.armed
        finally:
            raw.close()
            client.close()
