"""Wind (steady + seeded Gauss-Markov gusts) and the LiPo battery model."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from uasnav.errors import ConfigError
from uasnav.sim.environment import (
    LIPO_CELL_OCV_CURVE_V,
    Battery,
    BatteryParams,
    WindModel,
    WindParams,
    gauss_markov_coefficients,
    lipo_open_circuit_voltage_v,
    terminal_current_a,
)

GUSTY = WindParams(steady_enu_m_s=(3.0, -1.0, 0.0), gust_std_horizontal_m_s=1.5, gust_std_vertical_m_s=0.5)


def _series(seed: int, n: int, params: WindParams = GUSTY, dt_s: float = 0.05) -> np.ndarray:
    model = WindModel(params, dt_s, np.random.default_rng(seed))
    return np.array([model.step() for _ in range(n)])


def test_steady_wind_without_gusts_is_constant() -> None:
    series = _series(0, 100, WindParams(steady_enu_m_s=(4.0, 2.0, -0.5)))
    np.testing.assert_array_equal(series, np.tile([4.0, 2.0, -0.5], (100, 1)))


def test_gusts_are_seeded() -> None:
    np.testing.assert_array_equal(_series(7, 500), _series(7, 500))
    assert not np.allclose(_series(7, 500), _series(8, 500))


def test_gust_statistics_match_the_parameters() -> None:
    # 40 000 samples at 0.05 s with a 2 s correlation time: ~500 independent samples per axis.
    series = _series(123, 40_000)
    gust = series - np.array(GUSTY.steady_enu_m_s)
    std = gust.std(axis=0)
    assert std[0] == pytest.approx(1.5, rel=0.15)
    assert std[1] == pytest.approx(1.5, rel=0.15)
    assert std[2] == pytest.approx(0.5, rel=0.15)
    assert np.abs(gust.mean(axis=0)).max() < 0.3
    # Autocorrelation at one correlation time (40 samples) is exp(-1).
    x = gust[:, 0] - gust[:, 0].mean()
    rho = float(np.dot(x[:-40], x[40:]) / np.dot(x, x))
    assert rho == pytest.approx(math.exp(-1.0), abs=0.1)


def test_gauss_markov_discretisation_keeps_the_stationary_variance() -> None:
    for dt in (0.001, 0.05, 1.0):
        a, b = gauss_markov_coefficients(2.0, 3.0, dt)
        assert a == pytest.approx(math.exp(-dt / 3.0))
        assert (b / (1.0 - a * a) ** 0.5) == pytest.approx(2.0)  # var = a^2 var + b^2


def test_wind_params_are_validated() -> None:
    with pytest.raises(ConfigError, match="gust_std_horizontal_m_s"):
        WindParams(gust_std_horizontal_m_s=-1.0)
    with pytest.raises(ConfigError, match="gust_time_constant_s"):
        WindParams(gust_time_constant_s=0.0)
    with pytest.raises(ConfigError, match="steady_enu_m_s"):
        WindParams(steady_enu_m_s=(1.0, math.nan, 0.0))


# --- battery ----------------------------------------------------------------------------------


def test_open_circuit_voltage_follows_the_lipo_curve() -> None:
    assert lipo_open_circuit_voltage_v(1.0, 4) == pytest.approx(16.8)
    assert lipo_open_circuit_voltage_v(0.0, 4) == pytest.approx(4 * 3.27)
    assert lipo_open_circuit_voltage_v(0.55, 1) == pytest.approx((3.82 + 3.87) / 2)
    socs = np.linspace(0.0, 1.0, 101)
    volts = [lipo_open_circuit_voltage_v(s, 3) for s in socs]
    assert all(b >= a for a, b in itertools.pairwise(volts))
    assert LIPO_CELL_OCV_CURVE_V[0][0] == 0.0 and LIPO_CELL_OCV_CURVE_V[-1][0] == 1.0


def test_constant_power_current_solves_the_circuit() -> None:
    e, r, power = 16.0, 0.05, 400.0
    i = terminal_current_a(e, r, power)
    assert (e - i * r) * i == pytest.approx(power)
    assert i < e / (2 * r)  # the stable (smaller) root
    # Beyond the source's maximum power the current is capped at E / 2R.
    assert terminal_current_a(e, r, 1e6) == pytest.approx(e / (2 * r))
    assert terminal_current_a(e, r, 0.0) == 0.0


def test_voltage_sags_under_load_and_recovers_at_rest() -> None:
    params = BatteryParams(cell_count=4, capacity_ah=5.0, internal_resistance_ohm=0.025, avionics_power_w=0.0)
    battery = Battery(params)
    v_rest = battery.voltage_v
    v_light = battery.update(100.0, 0.01)
    v_heavy = battery.update(600.0, 0.01)
    assert v_heavy < v_light < v_rest
    i = battery.current_a
    assert v_heavy == pytest.approx(
        lipo_open_circuit_voltage_v(battery.charge_fraction, 4) - i * 0.025, abs=1e-3
    )
    v_after = battery.update(0.0, 0.01)
    assert v_after > v_heavy
    assert battery.current_a == 0.0


def test_remaining_charge_decreases_with_the_energy_drawn() -> None:
    params = BatteryParams(
        cell_count=4, capacity_ah=5.0, internal_resistance_ohm=0.025, propulsion_efficiency=0.7
    )
    battery = Battery(params)
    charge_drawn_ah = 0.0
    remaining = [battery.charge_fraction]
    for _ in range(600):  # 60 s at a 250 W shaft load
        battery.update(250.0, 0.1)
        charge_drawn_ah += battery.current_a * 0.1 / 3600.0
        remaining.append(battery.charge_fraction)
    assert all(b < a for a, b in itertools.pairwise(remaining))
    assert 1.0 - battery.charge_fraction == pytest.approx(charge_drawn_ah / 5.0, rel=1e-9)
    # Electrical energy: shaft power / efficiency + avionics, for 60 s.
    assert battery.energy_used_j == pytest.approx((250.0 / 0.7 + params.avionics_power_w) * 60.0, rel=1e-6)
    battery.reset()
    assert battery.charge_fraction == 1.0 and battery.energy_used_j == 0.0


def test_battery_params_are_validated() -> None:
    with pytest.raises(ConfigError, match="cell_count"):
        BatteryParams(cell_count=0)
    with pytest.raises(ConfigError, match="propulsion_efficiency must be <= 1"):
        BatteryParams(propulsion_efficiency=1.5)
    with pytest.raises(ConfigError, match="initial_charge_fraction"):
        BatteryParams(initial_charge_fraction=1.2)
