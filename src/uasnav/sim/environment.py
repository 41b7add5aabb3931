"""The vehicle's environment: wind (steady + seeded gusts) and a LiPo battery (sag, remaining).

Wind: a steady ENU vector plus a gust per axis from a first-order Gauss-Markov
(Ornstein-Uhlenbeck) process — the first-order approximation of the Dryden spectrum — with an
exact discretisation, so its statistics do not depend on the step. Seeded through a numpy
``Generator``; noise is drawn in blocks so the per-tick cost is a list pop.

Battery: open-circuit voltage from a LiPo discharge curve of the state of charge, an internal
resistance, and a constant-power load (propulsion power / efficiency + avionics). The terminal
voltage solves ``P = V I, V = E - I R``; the charge drawn is integrated (coulomb counting).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from uasnav.errors import ConfigError

Vec3 = tuple[float, float, float]

# Typical LiPo cell open-circuit voltage vs. state of charge (resting, 0.5C-class curves).
LIPO_CELL_OCV_CURVE_V: tuple[tuple[float, float], ...] = (
    (0.00, 3.27),
    (0.05, 3.61),
    (0.10, 3.69),
    (0.20, 3.73),
    (0.30, 3.77),
    (0.40, 3.79),
    (0.50, 3.82),
    (0.60, 3.87),
    (0.70, 3.92),
    (0.80, 3.98),
    (0.90, 4.06),
    (1.00, 4.20),
)


@dataclass(frozen=True)
class WindParams:
    """Steady wind (ENU, m/s, the velocity of the air) plus Gauss-Markov gusts."""

    steady_enu_m_s: Vec3 = (0.0, 0.0, 0.0)
    gust_std_horizontal_m_s: float = 0.0
    gust_std_vertical_m_s: float = 0.0
    gust_time_constant_s: float = 2.0

    def __post_init__(self) -> None:
        if len(self.steady_enu_m_s) != 3 or not all(math.isfinite(v) for v in self.steady_enu_m_s):
            raise ConfigError(f"wind steady_enu_m_s must be 3 finite values, got {self.steady_enu_m_s!r}")
        for key in ("gust_std_horizontal_m_s", "gust_std_vertical_m_s"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"wind {key} must be finite and >= 0, got {value!r}")
        if not (math.isfinite(self.gust_time_constant_s) and self.gust_time_constant_s > 0.0):
            raise ConfigError(f"wind gust_time_constant_s must be > 0, got {self.gust_time_constant_s!r}")

    @property
    def has_gusts(self) -> bool:
        return self.gust_std_horizontal_m_s > 0.0 or self.gust_std_vertical_m_s > 0.0


def gauss_markov_coefficients(std: float, time_constant_s: float, dt_s: float) -> tuple[float, float]:
    """``(a, b)`` of the exact discretisation ``g[k+1] = a g[k] + b n[k]``, ``n ~ N(0, 1)``.

    ``a = exp(-dt/T)`` and ``b = std sqrt(1 - a^2)`` keep the stationary standard deviation at
    ``std`` and the correlation time at ``T`` for any ``dt_s``.
    """
    a = math.exp(-dt_s / time_constant_s)
    return a, std * math.sqrt(1.0 - a * a)


class WindModel:
    """Stateful, seeded wind: :meth:`step` returns the air velocity (ENU, m/s) after ``dt_s``."""

    _BLOCK = 4096

    def __init__(self, params: WindParams, dt_s: float, rng: np.random.Generator) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ConfigError(f"wind dt_s must be > 0, got {dt_s!r}")
        self.params = params
        self.dt_s = dt_s
        self._rng = rng
        self._ah, self._bh = gauss_markov_coefficients(
            params.gust_std_horizontal_m_s, params.gust_time_constant_s, dt_s
        )
        self._av, self._bv = gauss_markov_coefficients(
            params.gust_std_vertical_m_s, params.gust_time_constant_s, dt_s
        )
        self._noise: list[float] = []
        # Start in the stationary distribution (not at zero) so statistics hold from t = 0.
        first = rng.standard_normal(3)
        self._gust = (
            float(first[0]) * params.gust_std_horizontal_m_s,
            float(first[1]) * params.gust_std_horizontal_m_s,
            float(first[2]) * params.gust_std_vertical_m_s,
        )
        self._steady = tuple(float(v) for v in params.steady_enu_m_s)

    @property
    def gust_enu_m_s(self) -> Vec3:
        return self._gust

    @property
    def velocity_enu_m_s(self) -> Vec3:
        sx, sy, sz = self._steady
        gx, gy, gz = self._gust
        return (sx + gx, sy + gy, sz + gz)

    def step(self) -> Vec3:
        """Advance the gusts by ``dt_s``; the air velocity (ENU, m/s)."""
        if not self.params.has_gusts:
            return self.velocity_enu_m_s
        noise = self._noise
        if len(noise) < 3:
            noise.extend(self._rng.standard_normal(self._BLOCK * 3).tolist())
        nz, ny, nx = noise.pop(), noise.pop(), noise.pop()
        gx, gy, gz = self._gust
        ah, bh, av, bv = self._ah, self._bh, self._av, self._bv
        self._gust = (ah * gx + bh * nx, ah * gy + bh * ny, av * gz + bv * nz)
        return self.velocity_enu_m_s


@dataclass(frozen=True)
class BatteryParams:
    """A LiPo pack with a constant-power load model."""

    cell_count: int = 4
    capacity_ah: float = 5.0
    internal_resistance_ohm: float = 0.025  # whole pack
    propulsion_efficiency: float = 0.7  # shaft power / electrical power (ESC + motor)
    avionics_power_w: float = 5.0
    initial_charge_fraction: float = 1.0

    def __post_init__(self) -> None:
        if not (isinstance(self.cell_count, int) and 1 <= self.cell_count <= 14):
            raise ConfigError(f"battery cell_count must be an integer in 1..14, got {self.cell_count!r}")
        for key in ("capacity_ah", "propulsion_efficiency"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"battery {key} must be finite and > 0, got {value!r}")
        if self.propulsion_efficiency > 1.0:
            raise ConfigError(
                f"battery propulsion_efficiency must be <= 1, got {self.propulsion_efficiency!r}"
            )
        for key in ("internal_resistance_ohm", "avionics_power_w"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"battery {key} must be finite and >= 0, got {value!r}")
        if not 0.0 <= self.initial_charge_fraction <= 1.0:
            raise ConfigError(
                f"battery initial_charge_fraction must be in [0, 1], got {self.initial_charge_fraction!r}"
            )

    @property
    def full_voltage_v(self) -> float:
        return self.cell_count * LIPO_CELL_OCV_CURVE_V[-1][1]


def lipo_open_circuit_voltage_v(charge_fraction: float, cell_count: int) -> float:
    """Open-circuit pack voltage at a state of charge in [0, 1] (piecewise-linear curve)."""
    soc = min(1.0, max(0.0, charge_fraction))
    curve = LIPO_CELL_OCV_CURVE_V
    for (s0, v0), (s1, v1) in itertools.pairwise(curve):
        if soc <= s1:
            return cell_count * (v0 + (v1 - v0) * (soc - s0) / (s1 - s0))
    return cell_count * curve[-1][1]


def terminal_current_a(open_circuit_v: float, resistance_ohm: float, power_w: float) -> float:
    """Current drawn by a constant-power load ``power_w`` from a source ``E`` behind ``R``.

    Solves ``P = (E - I R) I`` for the smaller root. Beyond the source's maximum power
    ``E^2 / 4R`` the load cannot be met; the current is capped at that point (``E / 2R``).
    """
    if power_w <= 0.0:
        return 0.0
    if resistance_ohm <= 0.0:
        return power_w / open_circuit_v
    disc = open_circuit_v * open_circuit_v - 4.0 * resistance_ohm * power_w
    if disc <= 0.0:
        return open_circuit_v / (2.0 * resistance_ohm)
    return (open_circuit_v - math.sqrt(disc)) / (2.0 * resistance_ohm)


class Battery:
    """Coulomb-counting battery; :meth:`update` draws ``power_w`` for ``dt_s``."""

    def __init__(self, params: BatteryParams) -> None:
        self.params = params
        self.charge_fraction = params.initial_charge_fraction
        self.current_a = 0.0
        self.energy_used_j = 0.0
        self.voltage_v = lipo_open_circuit_voltage_v(self.charge_fraction, params.cell_count)

    def reset(self) -> None:
        """Back to the initial charge, at rest."""
        self.charge_fraction = self.params.initial_charge_fraction
        self.current_a = 0.0
        self.energy_used_j = 0.0
        self.voltage_v = lipo_open_circuit_voltage_v(self.charge_fraction, self.params.cell_count)

    def update(self, shaft_power_w: float, dt_s: float) -> float:
        """Draw the electrical power behind ``shaft_power_w`` (W) for ``dt_s``; terminal voltage (V)."""
        p = self.params
        electrical_w = shaft_power_w / p.propulsion_efficiency + p.avionics_power_w
        ocv = lipo_open_circuit_voltage_v(self.charge_fraction, p.cell_count)
        current = terminal_current_a(ocv, p.internal_resistance_ohm, electrical_w)
        voltage = ocv - current * p.internal_resistance_ohm
        self.current_a = current
        self.voltage_v = voltage
        self.energy_used_j += voltage * current * dt_s
        self.charge_fraction = max(0.0, self.charge_fraction - current * dt_s / (p.capacity_ah * 3600.0))
        return voltage


__all__ = [
    "LIPO_CELL_OCV_CURVE_V",
    "Battery",
    "BatteryParams",
    "WindModel",
    "WindParams",
    "gauss_markov_coefficients",
    "lipo_open_circuit_voltage_v",
    "terminal_current_a",
]
