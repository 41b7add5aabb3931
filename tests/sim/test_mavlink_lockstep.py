"""MAVLink in lockstep (no wall clock): stream rates per simulated second and offboard
position+velocity setpoints, read and sent with a raw pymavlink client on 127.0.0.1."""

from __future__ import annotations

import collections
import math
import socket
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from uasnav.frames import euler_rpy_from_quat_wxyz
from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.mavlink_endpoint import MavlinkConfig
from uasnav.sim.mavlink_telemetry import API_LINK_RATES_HZ, CONDITIONAL_MESSAGES
from uasnav.sim.simulator import SimConfig, Simulator

pytestmark = pytest.mark.sitl

# MAVSDK Offboard type masks (offboard_impl.cpp): position + velocity + yaw, and position + yaw.
POSITION_VELOCITY_MASK = 0x1C0 | 0x800  # ignore acceleration and yaw rate
POSITION_MASK = 0x9F8


class LockstepClient:
    """A ground station socket on the API link's remote port; reads after every step."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = int(self.sock.getsockname()[1])
        self.mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
        self.mav.robust_parsing = True
        self.vehicle: tuple[str, int] | None = None

    def drain(self) -> list[mavlink2.MAVLink_message]:
        out: list[mavlink2.MAVLink_message] = []
        for _ in range(10_000):
            try:
                data, self.vehicle = self.sock.recvfrom(65535)
            except BlockingIOError:
                break
            out.extend(self.mav.parse_buffer(data) or [])
        return out

    def send(self, msg: mavlink2.MAVLink_message) -> None:
        assert self.vehicle is not None, "the vehicle has not sent anything yet"
        self.sock.sendto(msg.pack(self.mav), self.vehicle)

    def close(self) -> None:
        self.sock.close()


def _sim(client: LockstepClient, **overrides: Any) -> Simulator:
    mavlink = MavlinkConfig(api_local_port=0, api_remote_port=client.port, gcs_enabled=False)
    return Simulator(SimConfig(mavlink=mavlink, camera=False, **overrides))


def test_api_link_streams_at_px4_onboard_rates_in_simulated_time() -> None:
    client = LockstepClient()
    try:
        with _sim(client) as sim:
            sim.advance(1.0)  # let every stream start
            client.drain()
            counts: collections.Counter[str] = collections.Counter()
            duration_s = 4.0
            for _ in range(round(duration_s * sim.config.control_rate_hz)):
                sim.step()
                counts.update(m.get_type() for m in client.drain())
    finally:
        client.close()
    # Rates above the 60 Hz control rate are capped by it; HEARTBEAT runs on link time, which
    # is simulation time in lockstep.
    for name, rate_hz in API_LINK_RATES_HZ.items():
        expected = 0.0 if name in CONDITIONAL_MESSAGES else min(rate_hz, 60.0) * duration_s
        assert counts[name] == pytest.approx(expected, abs=max(1.5, 0.05 * expected)), name


def _fly_moving_target(mask: int) -> tuple[float, float]:
    """Offboard: hover at 10 m, then chase a target moving north at 2 m/s for 10 s.

    Returns (lag behind the target in metres, north speed in m/s) at the end.
    """
    client = LockstepClient()
    speed_m_s, altitude_m = 2.0, 10.0

    def setpoint(north_m: float, north_speed_m_s: float) -> mavlink2.MAVLink_message:
        return mavlink2.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, mask,
            north_m, 0.0, -altitude_m, north_speed_m_s, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        )  # fmt: skip

    try:
        with _sim(client) as sim:
            sim.step()
            client.drain()
            client.send(mavlink2.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
            acks: list[mavlink2.MAVLink_message] = []
            for i in range(round(8.0 * 60)):  # stream, switch to Offboard, climb and settle
                client.send(setpoint(0.0, 0.0))
                if i == 30:
                    client.send(mavlink2.MAVLink_command_long_message(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
                sim.step()
                acks += [m for m in client.drain() if m.get_type() == "COMMAND_ACK"]
            assert [(a.command, a.result) for a in acks] == [(400, 0), (176, 0)]
            assert sim.commander.mode is Px4Mode.OFFBOARD
            assert sim.state.position_enu_m[2] == pytest.approx(altitude_m, abs=0.3)
            start_s = sim.time_s
            for _ in range(round(10.0 * 60)):
                target = speed_m_s * (sim.time_s - start_s)
                client.send(setpoint(target, speed_m_s))
                sim.step()
                client.drain()
            target = speed_m_s * (sim.time_s - start_s)
            return target - sim.state.position_enu_m[1], sim.state.velocity_enu_m_s[1]
    finally:
        client.close()


def test_offboard_position_velocity_setpoints_use_the_velocity_feed_forward() -> None:
    lag_m, north_m_s = _fly_moving_target(POSITION_VELOCITY_MASK)
    assert north_m_s == pytest.approx(2.0, abs=0.15)
    assert abs(lag_m) < 0.3
    # Position alone (the velocity fields ignored) trails by about speed / position gain.
    lag_position_only_m, _ = _fly_moving_target(POSITION_MASK)
    assert lag_position_only_m > 1.0 and math.isfinite(lag_position_only_m)


def test_heartbeat_resumes_at_once_in_lockstep_after_a_slow_motion_run() -> None:
    # run() at 0.25x leaves link time (wall time) ahead of simulation time; back in lockstep,
    # link time is simulation time again and the heartbeat must not wait for the old deadline.
    client = LockstepClient()
    try:
        with _sim(client, speed_factor=0.25) as sim:
            sim.run(0.5)  # 2 s of wall time
            client.drain()
            beats = 0
            for _ in range(round(1.5 * 60)):
                sim.step()
                beats += sum(m.get_type() == "HEARTBEAT" for m in client.drain())
    finally:
        client.close()
    assert beats in (1, 2)  # 1 Hz of simulation time over 1.5 s


def test_the_heartbeat_of_a_new_state_comes_before_the_commands_ack() -> None:
    # MAVSDK goes on at the ACK: arm(), set_attitude(), start(). A heartbeat of the armed state
    # read after set_attitude() (still not Offboard) makes MAVSDK drop the setpoint, and start()
    # fails with NO_SETPOINT_SET; read before the ACK it cannot fall in that window.
    client = LockstepClient()
    level_thrust = mavlink2.MAVLink_set_attitude_target_message(0, 1, 1, 0x07, [1.0, 0, 0, 0], 0, 0, 0, 0.2)
    commands = [  # (COMMAND_LONG, params 1-2), the heartbeat each leaves: (armed, PX4 main mode)
        ((400, 1.0, 0.0), (True, None)),  # arm
        ((176, 1.0, 6.0), (True, 6)),  # Offboard
        ((176, 1.0, 4.0, 3.0), (True, 4)),  # Hold (Auto, Loiter)
        ((400, 0.0, 0.0), (False, 4)),  # disarm
    ]
    events: list[tuple[str, object]] = []
    try:
        with _sim(client) as sim:
            sim.step()
            client.drain()
            for command, _ in commands:
                for _ in range(3):  # a setpoint stream, which Offboard needs
                    client.send(level_thrust)
                    sim.step()
                params = [*command[1:], *[0.0] * (8 - len(command))]
                client.send(mavlink2.MAVLink_command_long_message(1, 1, command[0], 0, *params))
                sim.step()
                for msg in client.drain():
                    if msg.get_type() == "COMMAND_ACK":
                        events.append(("ack", (msg.command, msg.result)))
                    elif msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 1:
                        armed = bool(msg.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
                        events.append(("heartbeat", (armed, (msg.custom_mode >> 16) & 0xFF)))
    finally:
        client.close()
    acks = [i for i, (kind, _) in enumerate(events) if kind == "ack"]
    assert [events[i][1] for i in acks] == [(c[0], 0) for c, _ in commands], events

    def left(beat: object, want: tuple[bool, int | None]) -> bool:
        armed, main = beat  # type: ignore[misc]
        return armed == want[0] and (want[1] is None or main == want[1])

    for index, next_ack, (_, want) in zip(acks, [*acks[1:], len(events)], commands, strict=True):
        kind, beat = events[index - 1]
        assert kind == "heartbeat" and left(beat, want), events  # the new state, before the ACK
        between = [b for k, b in events[index + 1 : next_ack - 1] if k == "heartbeat"]
        assert all(left(b, want) for b in between), events  # and no older state's after it


def test_offboard_velocity_from_the_ground_climbs_and_turns_like_the_mavsdk_example() -> None:
    """MAVSDK's offboard_velocity_ned flow: arm on the ground, stream v = 0, start Offboard,
    then climb at 2 m/s (down = -2) facing east (yaw 90 deg); type mask 0x9C7 as MAVSDK."""
    client = LockstepClient()

    def velocity(down_m_s: float, yaw_deg: float) -> mavlink2.MAVLink_message:
        return mavlink2.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, 0x9C7,
            0.0, 0.0, 0.0, 0.0, 0.0, down_m_s, 0.0, 0.0, 0.0, math.radians(yaw_deg), 0.0,
        )  # fmt: skip

    try:
        with _sim(client) as sim:
            sim.step()
            client.drain()
            client.send(mavlink2.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
            acks, landed_states = [], []
            for i in range(60):
                client.send(velocity(0.0, 0.0))
                if i == 20:
                    client.send(mavlink2.MAVLink_command_long_message(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
                sim.step()
                acks += [(m.command, m.result) for m in client.drain() if m.get_type() == "COMMAND_ACK"]
            assert acks == [(400, 0), (176, 0)] and sim.commander.mode is Px4Mode.OFFBOARD
            assert sim.state.on_ground
            for _ in range(round(6.0 * 60)):
                client.send(velocity(-2.0, 90.0))
                sim.step()
                landed_states += [
                    m.landed_state for m in client.drain() if m.get_type() == "EXTENDED_SYS_STATE"
                ]
            assert sim.state.velocity_enu_m_s[2] == pytest.approx(2.0, abs=0.15)
            assert sim.state.position_enu_m[2] > 8.0
            # Facing east: the body x axis (FLU forward) points along ENU +x.
            yaw_enu_deg = math.degrees(euler_rpy_from_quat_wxyz(sim.state.quat_enu_flu_wxyz)[2])
            assert yaw_enu_deg == pytest.approx(0.0, abs=3.0)
            assert landed_states[-1] == mavlink2.MAV_LANDED_STATE_IN_AIR
    finally:
        client.close()


@pytest.mark.parametrize(("asked_hz", "expected_hz"), [(200.0, 200.0), (1000.0, 240.0)])
def test_highres_imu_streams_at_the_asked_rate_up_to_the_physics_rate(
    asked_hz: float, expected_hz: float
) -> None:
    """SET_MESSAGE_INTERVAL for HIGHRES_IMU at 200 Hz gets 200 Hz of simulated time, each sample a
    physics tick (PX4 SITL streams at the asked rate up to its sensors' rate: here the 240 Hz
    physics); faster than that is capped."""
    client = LockstepClient()
    try:
        with _sim(client) as sim:
            sim.step()
            client.drain()
            interval_us = 1e6 / asked_hz
            client.send(mavlink2.MAVLink_command_long_message(1, 1, 511, 0, 105, interval_us, 0, 0, 0, 0, 0))
            sim.advance(0.5)
            acks = [m for m in client.drain() if m.get_type() == "COMMAND_ACK"]
            assert [(a.command, a.result) for a in acks] == [(511, 0)]
            times_us: list[int] = []
            for _ in range(round(4.0 * sim.config.control_rate_hz)):
                sim.step()
                times_us += [m.time_usec for m in client.drain() if m.get_type() == "HIGHRES_IMU"]
            # GET_MESSAGE_INTERVAL reports the rate granted.
            client.send(mavlink2.MAVLink_command_long_message(1, 1, 510, 0, 105, 0, 0, 0, 0, 0, 0))
            sim.step()
            granted = [m for m in client.drain() if m.get_type() == "MESSAGE_INTERVAL"]
    finally:
        client.close()
    times_s = np.array(times_us) * 1e-6
    assert len(times_s) == pytest.approx(4.0 * expected_hz, abs=2)
    rate_hz = (len(times_s) - 1) / (times_s[-1] - times_s[0])
    assert rate_hz == pytest.approx(expected_hz, rel=0.01)
    assert np.all(np.diff(times_s) > 0)  # each from its own tick, in order
    assert np.diff(times_s).max() <= 1.0 / expected_hz + 1.0 / 240.0 + 1e-5
    assert granted and granted[-1].interval_us == round(1e6 / expected_hz)
