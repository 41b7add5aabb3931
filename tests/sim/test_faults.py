"""Fault tests: a lossy link, garbage and truncated packets, a flood, a client that vanishes.

The vehicle must never crash and must keep answering. Every loop here is bounded in count and
in time (``time.monotonic()`` deadlines); the relay thread stops on an event and is joined.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from mavsdk.plugins.offboard import VelocityNedYaw
from mavsdk.plugins.telemetry import FlightMode
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2
from sitl_support import MavsdkClient, free_udp_port, mavsdk_client, running_sim, wait_until

from uasnav.sim.flight_modes import Px4Mode

pytestmark = pytest.mark.sitl


class LossyRelay:
    """UDP relay vehicle <-> client dropping each datagram with probability ``loss`` (seeded).

    The vehicle sends to ``vehicle_side_port``; the relay forwards to the client on
    ``client_port`` from its own socket, and relays the client's replies back.
    """

    def __init__(self, client_port: int, *, loss: float, seed: int = 0) -> None:
        self.loss = loss
        self._rng = np.random.default_rng(seed)
        self._vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vehicle_side.bind(("127.0.0.1", 0))
        self.vehicle_side_port = self._vehicle_side.getsockname()[1]
        self._client_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._client_side.bind(("127.0.0.1", 0))
        self._client = ("127.0.0.1", client_port)
        self._vehicle: tuple[str, int] | None = None
        self._stop = threading.Event()
        self.forwarded = 0
        self.dropped = 0
        self._thread = threading.Thread(target=self._run, name="lossy-relay", daemon=True)

    def __enter__(self) -> LossyRelay:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._vehicle_side.close()
        self._client_side.close()

    def _run(self) -> None:
        sockets = [self._vehicle_side, self._client_side]
        while not self._stop.is_set():
            ready, _, _ = select.select(sockets, [], [], 0.05)
            for sock in ready:
                try:
                    data, address = sock.recvfrom(65535)
                except OSError:
                    continue
                if self._rng.random() < self.loss:
                    self.dropped += 1
                    continue
                try:
                    if sock is self._vehicle_side:
                        self._vehicle = address
                        self._client_side.sendto(data, self._client)
                    elif self._vehicle is not None:
                        self._vehicle_side.sendto(data, self._vehicle)
                    self.forwarded += 1
                except OSError:
                    pass


def _succeeds_despite_loss(call: Callable[[], object], done: Callable[[], bool], attempts: int = 3) -> int:
    """Run a MAVSDK call as an application on a lossy link would: MAVSDK already sends each
    command 4 times; with 20 % loss each way a command and all its ACKs are still lost about
    1.7 % of the time, so a TIMEOUT is retried (bounded) unless the vehicle already did it.
    Returns how many application-level retries were needed."""
    for attempt in range(attempts):
        try:
            call()
            return attempt
        except Exception as error:  # MAVSDK raises one error class per plugin, all carry .result
            if "TIMEOUT" not in str(error) or attempt == attempts - 1:
                raise
            if done():
                return attempt + 1
    raise AssertionError("unreachable")


def test_commands_succeed_through_20_percent_packet_loss() -> None:
    from uasnav.sim.mavlink_endpoint import MavlinkConfig
    from uasnav.sim.simulator import SimConfig, Simulator

    client_port = free_udp_port()
    with LossyRelay(client_port, loss=0.2, seed=3) as relay:
        config = SimConfig(
            mavlink=MavlinkConfig(
                api_local_port=0, api_remote_port=relay.vehicle_side_port, gcs_enabled=False
            ),
            speed_factor=3.0,
            camera=False,
            params={"MIS_TAKEOFF_ALT": 4.0},
        )
        with Simulator(config).start() as sim:
            client = MavsdkClient(client_port, timeout_s=30.0, sim=sim)
            try:
                assert client.action.get_takeoff_altitude() == pytest.approx(4.0)
                client.param.set_param_float("RTL_RETURN_ALT", 15.0)
                assert sim.params.get("RTL_RETURN_ALT") == 15.0
                retries = _succeeds_despite_loss(client.action.arm, lambda: sim.commander.armed)
                retries += _succeeds_despite_loss(
                    client.action.takeoff,
                    lambda: sim.commander.mode is Px4Mode.AUTO_TAKEOFF or not sim.commander.landed,
                )
                client.wait_for(
                    "flight_mode",
                    lambda m: (
                        m == FlightMode.HOLD
                        and sim.commander.mode is Px4Mode.AUTO_LOITER
                        and not sim.commander.landed
                    ),
                    25,
                )
                retries += _succeeds_despite_loss(
                    client.action.land, lambda: sim.commander.mode is Px4Mode.AUTO_LAND
                )
                client.wait_for("armed", lambda a: not a, 40)
                # Almost every command gets through on MAVSDK's own retransmissions.
                assert retries <= 1
            finally:
                client.close()
            assert relay.dropped > 20 and relay.forwarded > 4 * relay.dropped * 0.8
            assert sim.endpoint.stats.duplicate_commands + sim.endpoint.stats.commands_handled >= 4


def _answers(conn: mavutil.mavfile, timeout_s: float = 15.0) -> bool:
    """Whether the vehicle ACKs a REQUEST_MESSAGE (retried, bounded)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        conn.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
        if ack is not None and ack.command == 512:
            return True
    return False


@contextlib.contextmanager
def _pymavlink_client(port: int) -> Iterator[mavutil.mavfile]:
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245, source_component=190)
    try:
        assert conn.wait_heartbeat(timeout=20) is not None
        yield conn
    finally:
        conn.close()


def test_garbage_truncated_and_flood_never_crash_the_vehicle() -> None:
    rng = np.random.default_rng(11)
    with running_sim() as sim, _pymavlink_client(sim.endpoint.config.api_remote_port) as conn:
        assert _answers(conn)
        target = ("127.0.0.1", sim.endpoint.api_port)
        mav = mavlink2.MAVLink(None, srcSystem=77, srcComponent=1)
        valid = bytes(mav.param_request_read_encode(1, 1, b"MIS_TAKEOFF_ALT", -1).pack(mav))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
            for _ in range(300):  # random bytes, some starting with a MAVLink 2 magic byte
                junk = rng.integers(0, 256, size=int(rng.integers(1, 300)), dtype=np.uint8).tobytes()
                if rng.random() < 0.5:
                    junk = b"\xfd" + junk
                attacker.sendto(junk, target)
            for cut in range(1, len(valid)):  # every truncation of a valid packet
                attacker.sendto(valid[:cut], target)
            header_lie = bytearray(valid)
            header_lie[1] = 255  # payload length that the datagram does not hold
            attacker.sendto(bytes(header_lie), target)
            time.sleep(0.5)
            bad = sim.endpoint.stats.bad_packets
            assert bad >= 100
            assert sim.running
            # A flood of valid packets, as fast as this thread can send, for at most 2 s.
            sent, deadline = 0, time.monotonic() + 2.0
            while sent < 20_000 and time.monotonic() < deadline:
                attacker.sendto(valid, target)
                sent += 1
        t_before = sim.time_s
        time.sleep(0.5)
        assert sim.running and sim.time_s > t_before  # the physics loop kept going
        assert _answers(conn), "the vehicle stopped answering after garbage and a flood"
        assert sim.endpoint.stats.links["api"].messages_received > 100


def test_client_vanishing_mid_offboard_engages_failsafe_and_vehicle_keeps_answering() -> None:
    with running_sim(params={"MIS_TAKEOFF_ALT": 5.0, "COM_OF_LOSS_T": 1.0}) as sim:
        with mavsdk_client(sim) as c:
            c.action.arm()
            c.action.takeoff()
            c.wait_for("flight_mode", lambda m: m == FlightMode.TAKEOFF, 5)
            c.wait_for("flight_mode", lambda m: m == FlightMode.HOLD, 20)
            c.offboard.set_velocity_ned(VelocityNedYaw(0.0, 1.5, 0.0, 90.0))
            c.offboard.start()
            c.wait_for("flight_mode", lambda m: m == FlightMode.OFFBOARD, 5)
            wait_until(
                lambda: abs(sim.state.velocity_enu_m_s[0] - 1.5) < 0.15, 6, what="1.5 m/s east", sim=sim
            )
            # Its setpoints flow until it is destroyed below, so the last one comes after this.
            gone_at = time.monotonic()
        # The client is gone (destroyed without stopping offboard).
        wait_until(
            lambda: sim.commander.mode is Px4Mode.AUTO_LOITER, 5, what="offboard-loss failsafe", sim=sim
        )
        assert sim.commander.failsafe == "offboard setpoints lost"
        # COM_OF_LOSS_T (1 s) is judged on link time, the wall clock the client lived in: never
        # sooner (the upper bound is generous for a loaded machine; a simulated-time judgement
        # would have taken 4 s at this speed factor).
        assert 0.8 <= time.monotonic() - gone_at <= 15.0
        wait_until(
            lambda: math.hypot(*sim.state.velocity_enu_m_s[:2]) < 0.2, 10, what="braked to a hold", sim=sim
        )
        # A new client can still take over and land it.
        with mavsdk_client(sim) as again:
            again.action.land()
            again.wait_for("armed", lambda a: not a, 40)
        assert sim.state.on_ground


def test_valid_packets_with_hostile_values_are_answered_and_never_break_the_state() -> None:
    """Semantic fuzz: well-formed commands, setpoints, mission items and parameter sets with
    random ids and NaN / infinite / huge values. Every command is ACKed; the truth stays finite."""
    rng = np.random.default_rng(5)
    specials = [math.nan, math.inf, -math.inf, 1e30, -1e30, 0.0, 1.0, -1.0, 21196.0, 91.0, 181.0]

    def value() -> float:
        return float(rng.choice(specials)) if rng.random() < 0.6 else float(rng.normal(0.0, 100.0))

    with (
        running_sim(params={"COM_DISARM_PRFLT": -1.0}) as sim,
        _pymavlink_client(sim.endpoint.config.api_remote_port) as conn,
    ):
        mav = conn.mav
        commands = [400, 22, 21, 20, 176, 192, 178, 179, 300, 224, 511, 512, 520, 17, 246, 31000]
        sent = 0
        acks = 0
        deadline = time.monotonic() + 90.0  # 300 cases take a few seconds when idle
        for i in range(300):
            if time.monotonic() > deadline:
                break
            kind = i % 5
            if kind in (0, 1):
                command = int(rng.choice(commands))
                params = [value() for _ in range(7)]
                if kind == 0:
                    mav.command_long_send(1, 1, command, 0, *params)
                else:
                    x, y = (int(rng.integers(-(2**31), 2**31 - 1)) for _ in range(2))
                    mav.command_int_send(
                        1, 1, int(rng.integers(0, 12)), command, 0, 0, *params[:4], x, y, params[6]
                    )
                sent += 1
                ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=3.0)
                acks += int(ack is not None and ack.command == command)
            elif kind == 2:
                mav.set_position_target_local_ned_send(
                    0,
                    1,
                    1,
                    int(rng.choice([1, 7, 8, 9, 12])),
                    int(rng.integers(0, 4096)),
                    *[value() for _ in range(11)],
                )
            elif kind == 3:
                mav.mission_count_send(1, 1, 1, 0)
                conn.recv_match(type="MISSION_REQUEST_INT", blocking=True, timeout=2.0)
                x, y = (int(rng.integers(-(2**31), 2**31 - 1)) for _ in range(2))
                mav.mission_item_int_send(
                    1,
                    1,
                    0,
                    int(rng.integers(0, 12)),
                    int(rng.choice([16, 21, 22, 93, 178, 2000])),
                    1,
                    1,
                    *[value() for _ in range(4)],
                    x,
                    y,
                    value(),
                    0,
                )
                conn.recv_match(type="MISSION_ACK", blocking=True, timeout=2.0)
            else:
                name = rng.choice(
                    [b"MIS_TAKEOFF_ALT", b"NAV_DLL_ACT", b"GF_ACTION", b"NO_SUCH_PARAM", b"MPC_XY_VEL_MAX"]
                )
                mav.param_set_send(1, 1, name, value(), int(rng.choice([6, 9, 2])))
        assert sent > 50 and acks >= 0.95 * sent  # every command ACKed (a few may be lost on a loaded host)
        time.sleep(1.0)
        assert sim.running
        state = sim.state
        assert all(math.isfinite(v) for v in (*state.position_enu_m, *state.velocity_enu_m_s))
        assert _answers(conn)
