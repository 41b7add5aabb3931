"""Optional, seeded noise on what the vehicle *reports* (the physics stays exact).

PX4's estimator output is not the truth: GPS positions wander by a metre or so, velocities and
attitudes jitter. :class:`TelemetryNoise` models that cheaply, per control cycle:

* horizontal position: a first-order Gauss-Markov bias (standard deviation
  ``position_bias_std_m``, correlation time ``position_bias_tau_s``; GPS-like wander) plus white
  noise ``position_std_m``;
* altitude, velocity, body rates: white noise;
* attitude: a small random body rotation (roll/pitch ``attitude_std_rad``, yaw
  ``heading_std_rad``).

Off by default (``SimConfig.telemetry_noise = None``): the tests compare telemetry with the
ground truth. Every draw comes from one ``numpy.random.Generator`` seeded by the simulator's
``SeedSequence``, one draw set per control cycle, so lockstep runs stay deterministic.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydantic import Field

from uasnav.config import FrozenModel
from uasnav.frames import quat_multiply_wxyz, quat_normalize
from uasnav.sim.state import VehicleState


class TelemetryNoise(FrozenModel):
    """Standard deviations of the reported-state noise (SI units, 1 sigma)."""

    position_std_m: float = Field(default=0.2, ge=0.0, description="horizontal white noise")
    position_bias_std_m: float = Field(default=0.5, ge=0.0, description="horizontal wander")
    position_bias_tau_s: float = Field(default=30.0, gt=0.0, description="wander correlation time")
    altitude_std_m: float = Field(default=0.05, ge=0.0)
    velocity_std_m_s: float = Field(default=0.05, ge=0.0, description="per axis")
    attitude_std_rad: float = Field(default=math.radians(0.2), ge=0.0, description="roll and pitch")
    heading_std_rad: float = Field(default=math.radians(0.5), ge=0.0)
    rate_std_rad_s: float = Field(default=0.005, ge=0.0, description="body rates, per axis")


class TelemetryNoiseModel:
    """Applies :class:`TelemetryNoise` to successive states (call in time order)."""

    def __init__(self, params: TelemetryNoise, seed: np.random.SeedSequence | int = 0) -> None:
        self.params = params
        self._rng = np.random.default_rng(seed)
        self._bias_en_m = self._rng.normal(0.0, params.position_bias_std_m, size=2)
        self._last_time_s: float | None = None

    @property
    def position_bias_en_m(self) -> tuple[float, float]:
        """The current horizontal wander (east, north), metres."""
        return float(self._bias_en_m[0]), float(self._bias_en_m[1])

    def apply(self, state: VehicleState) -> VehicleState:
        """A copy of ``state`` with the noise of this instant added (shapes as in ``state``)."""
        p = self.params
        dt = 0.0 if self._last_time_s is None else max(0.0, state.time_s - self._last_time_s)
        self._last_time_s = state.time_s
        if dt > 0.0:
            # Exact discretisation of the Gauss-Markov process: stationary variance kept at any dt.
            decay = math.exp(-dt / p.position_bias_tau_s)
            drive = p.position_bias_std_m * math.sqrt(1.0 - decay * decay)
            self._bias_en_m = decay * self._bias_en_m + self._rng.normal(0.0, drive, size=2)
        draws = self._rng.standard_normal(12)
        east, north, up = state.position_enu_m
        position = (
            float(east + self._bias_en_m[0] + p.position_std_m * draws[0]),
            float(north + self._bias_en_m[1] + p.position_std_m * draws[1]),
            float(up + p.altitude_std_m * draws[2]),
        )
        ve, vn, vu = state.velocity_enu_m_s
        sv = p.velocity_std_m_s
        velocity = (float(ve + sv * draws[3]), float(vn + sv * draws[4]), float(vu + sv * draws[5]))
        wx, wy, wz = state.angular_velocity_flu_rad_s
        sw = p.rate_std_rad_s
        rates = (float(wx + sw * draws[6]), float(wy + sw * draws[7]), float(wz + sw * draws[8]))
        # A small body-frame rotation (x roll, y pitch, z yaw; small-angle quaternion).
        dq = quat_normalize(
            [
                1.0,
                0.5 * p.attitude_std_rad * draws[9],
                0.5 * p.attitude_std_rad * draws[10],
                0.5 * p.heading_std_rad * draws[11],
            ]
        )
        qw, qx, qy, qz = (float(x) for x in quat_normalize(quat_multiply_wxyz(state.quat_enu_flu_wxyz, dq)))
        return dataclasses.replace(
            state,
            position_enu_m=position,
            velocity_enu_m_s=velocity,
            angular_velocity_flu_rad_s=rates,
            quat_enu_flu_wxyz=(qw, qx, qy, qz),
        )


__all__ = ["TelemetryNoise", "TelemetryNoiseModel"]
