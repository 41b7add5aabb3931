"""The real-time clock honours the speed factor; lockstep runs unpaced."""

from __future__ import annotations

import time
from unittest import mock

import pytest

from uasnav.errors import ConfigError
from uasnav.sim.clock import RealTimeClock
from uasnav.sim.simulator import SimConfig, Simulator


def test_run_is_paced_at_the_speed_factor() -> None:
    with Simulator(SimConfig(mavlink=None, camera=False, speed_factor=4.0)) as sim:
        start = time.monotonic()
        sim.run(2.0)
        wall = time.monotonic() - start
        assert sim.time_s == pytest.approx(2.0, abs=1 / 60)
        # 2 s of simulation at x4 is 0.5 s of wall time: never faster; the upper bound is
        # generous for a loaded machine (the clock then rebases rather than bursting).
        assert 0.45 <= wall <= 10.0
        # Lockstep runs unpaced: it never waits for the wall clock, however long that takes.
        with mock.patch("time.sleep", side_effect=AssertionError("lockstep slept")):
            sim.advance(4.0)
        assert sim.time_s == pytest.approx(6.0, abs=1 / 60)


def test_clock_rejects_bad_factors_and_rebases_after_a_stall() -> None:
    with pytest.raises(ConfigError, match="speed factor must be > 0"):
        RealTimeClock(0.0)
    clock = RealTimeClock(1.0, max_lag_s=0.1)
    clock.start(0.0)
    time.sleep(0.3)  # a stall longer than max_lag_s
    assert clock.time_until(0.0) == 0.0 and clock.overruns == 1
    assert clock.time_until(0.05) == pytest.approx(0.05, abs=0.02)  # no burst to catch up
    assert clock.link_time_s() == pytest.approx(0.3, abs=0.1)


@pytest.mark.sitl
def test_slow_motion_keeps_mavsdk_connected_with_wall_clock_heartbeats() -> None:
    from sitl_support import mavsdk_client, running_sim

    # At 0.2x, a heartbeat every simulated second would be one every 5 s of wall time, and
    # MAVSDK drops a system after 3 s of wall time without one.
    with running_sim(speed_factor=0.2) as sim, mavsdk_client(sim) as client:
        sim_start_s, beats_start = sim.time_s, client.count("armed")  # one callback per heartbeat
        wall_start = time.monotonic()
        time.sleep(4.5)
        wall_s = time.monotonic() - wall_start
        assert client.system.is_connected()
        # Paced at 0.2x: never faster; slower only if the loaded machine starves the loop.
        assert 0.2 * wall_s - 1.0 <= sim.time_s - sim_start_s <= 0.2 * wall_s + 0.3
        beats = client.count("armed") - beats_start
        assert 3 <= beats <= 7, f"{beats} heartbeats in {wall_s:.1f} s of wall time (want about 1 Hz)"
