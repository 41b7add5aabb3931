"""Optional telemetry noise: the stated statistics, seeded, off by default, never in the physics."""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from uasnav.frames import quat_multiply_wxyz
from uasnav.sim.mavlink_endpoint import MavlinkConfig
from uasnav.sim.sensor_noise import TelemetryNoise, TelemetryNoiseModel
from uasnav.sim.simulator import SimConfig, Simulator
from uasnav.sim.state import VehicleState

HOVER = VehicleState(0.0, (10.0, 20.0, 60.0), (1.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
_FIELDS = ("position_enu_m", "velocity_enu_m_s", "quat_enu_flu_wxyz", "angular_velocity_flu_rad_s")


def _samples(model: TelemetryNoiseModel, count: int, dt_s: float) -> list[VehicleState]:
    out = []
    for i in range(count):
        out.append(model.apply(VehicleState(i * dt_s, *[getattr(HOVER, f) for f in _FIELDS])))
    return out


def test_white_noise_has_the_stated_standard_deviations() -> None:
    params = TelemetryNoise()
    states = _samples(TelemetryNoiseModel(params, seed=1), 6000, 1 / 60)
    velocity = np.array([s.velocity_enu_m_s for s in states]) - HOVER.velocity_enu_m_s
    altitude = np.array([s.position_enu_m[2] for s in states]) - HOVER.position_enu_m[2]
    rates = np.array([s.angular_velocity_flu_rad_s for s in states])
    assert velocity.std(axis=0) == pytest.approx([params.velocity_std_m_s] * 3, rel=0.06)
    assert altitude.std() == pytest.approx(params.altitude_std_m, rel=0.06)
    assert rates.std(axis=0) == pytest.approx([params.rate_std_rad_s] * 3, rel=0.06)
    # Attitude: the rotation from truth to report, as small angles (x, y, z) = 2 * vector part.
    errors = np.array(
        [2.0 * quat_multiply_wxyz([1.0, 0.0, 0.0, 0.0], s.quat_enu_flu_wxyz)[1:] for s in states]
    )
    expected = [params.attitude_std_rad, params.attitude_std_rad, params.heading_std_rad]
    assert errors.std(axis=0) == pytest.approx(expected, rel=0.06)


def test_horizontal_wander_is_a_gauss_markov_process_of_the_stated_std_and_time() -> None:
    params = TelemetryNoise(position_std_m=0.0, position_bias_std_m=0.8, position_bias_tau_s=10.0)
    # Stationary spread: samples 3 tau apart are nearly independent.
    model = TelemetryNoiseModel(params, seed=2)
    far = np.array([s.position_enu_m[:2] for s in _samples(model, 3000, 30.0)]) - HOVER.position_enu_m[:2]
    assert far.std(axis=0) == pytest.approx([0.8, 0.8], rel=0.08)
    # Correlation at lag tau is exp(-1) (the wander is slow, unlike the white noise).
    model = TelemetryNoiseModel(params, seed=3)
    path = np.array([s.position_enu_m[0] for s in _samples(model, 20_000, 0.5)]) - HOVER.position_enu_m[0]
    lag = 20  # 10 s = tau
    corr = np.corrcoef(path[:-lag], path[lag:])[0, 1]
    assert corr == pytest.approx(math.exp(-1.0), abs=0.1)


def test_noise_is_seeded() -> None:
    a = _samples(TelemetryNoiseModel(TelemetryNoise(), seed=5), 20, 1 / 60)
    b = _samples(TelemetryNoiseModel(TelemetryNoise(), seed=5), 20, 1 / 60)
    c = _samples(TelemetryNoiseModel(TelemetryNoise(), seed=6), 20, 1 / 60)
    assert a == b and a != c


def test_simulator_reports_noisy_telemetry_only_when_asked_and_the_physics_stays_exact() -> None:
    assert SimConfig().telemetry_noise is None
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as client:
        client.bind(("127.0.0.1", 0))
        client.setblocking(False)
        port = client.getsockname()[1]
        config = SimConfig(
            camera=False,
            mavlink=MavlinkConfig(api_local_port=0, api_remote_port=port, gcs_enabled=False),
            start_position_enu_m=(3.0, 4.0, 0.0),
            telemetry_noise=TelemetryNoise(position_std_m=1.0, position_bias_std_m=0.0),
        )
        with Simulator(config) as noisy, Simulator(config.model_copy(update={"mavlink": None})) as exact:
            noisy.advance(1.0)
            exact.advance(1.0)
            assert noisy.state == exact.state  # the noise never reaches the vehicle
            mav = mavlink2.MAVLink(None)
            reports = []
            deadline = time.monotonic() + 30.0  # lockstep: ends at 20 reports (well under 1 s idle)
            while time.monotonic() < deadline and len(reports) < 20:
                try:
                    data = client.recv(65535)
                except BlockingIOError:
                    noisy.step()
                    continue
                for msg in mav.parse_buffer(data) or []:
                    if msg.get_type() == "LOCAL_POSITION_NED":
                        reports.append((msg.y, msg.x))  # NED -> (east, north)
            assert len(reports) >= 10
            errors = np.array(reports) - np.array([3.0, 4.0])
            # Truth is 3 m east, 4 m north on the ground; the reports scatter by about 1 m.
            assert 0.4 < float(np.std(errors)) < 2.0
            assert noisy.endpoint is not None and noisy.endpoint.reported_state != noisy.state
