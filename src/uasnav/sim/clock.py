"""Pacing of the simulation: real time times a speed factor, or lockstep.

* **Real time** (:class:`RealTimeClock`): simulation time ``t`` is due at wall time
  ``start + t / speed_factor``; :meth:`RealTimeClock.pace` sleeps until then. When the loop
  falls behind by more than ``max_lag_s`` (a slow render, a loaded machine) the clock gives up
  catching up and rebases, so that a stall does not turn into a burst of fast-forwarded
  physics; :attr:`RealTimeClock.overruns` counts how often.
* **Lockstep** (:class:`LockstepClock`): no waiting; the caller advances the simulation as fast
  as it can, deterministically for a seed. Link time equals simulation time.

``link_time_s()`` is the time MAVLink peers live in (see :mod:`uasnav.sim.commander`).
"""

from __future__ import annotations

import math
import time

from uasnav.errors import ConfigError


class LockstepClock:
    """No pacing; link time is simulation time."""

    speed_factor = math.inf

    def __init__(self) -> None:
        self._sim_time_s = 0.0
        self.overruns = 0

    def start(self, sim_time_s: float) -> None:
        self._sim_time_s = sim_time_s

    def pace(self, sim_time_s: float) -> None:
        self._sim_time_s = sim_time_s

    def link_time_s(self) -> float:
        return self._sim_time_s


class RealTimeClock:
    """Wall-clock pacing at ``speed_factor`` x real time (``inf``: as fast as possible)."""

    def __init__(self, speed_factor: float = 1.0, *, max_lag_s: float = 0.25) -> None:
        if not (speed_factor > 0):
            raise ConfigError(f"speed factor must be > 0 (inf for as fast as possible), got {speed_factor!r}")
        if not (max_lag_s > 0):
            raise ConfigError(f"max_lag_s must be > 0, got {max_lag_s!r}")
        self.speed_factor = float(speed_factor)
        self.max_lag_s = float(max_lag_s)
        self.overruns = 0
        self._wall0 = time.monotonic()
        self._sim0 = 0.0
        self._origin = self._wall0

    def start(self, sim_time_s: float) -> None:
        self._wall0 = time.monotonic()
        self._sim0 = sim_time_s
        # Link time continues from the simulation time reached in lockstep, never jumps back.
        self._origin = self._wall0 - sim_time_s

    def pace(self, sim_time_s: float) -> None:
        """Sleep until ``sim_time_s`` is due."""
        wait = self.time_until(sim_time_s)
        if wait > 0:
            time.sleep(wait)

    def time_until(self, sim_time_s: float) -> float:
        """Wall seconds until ``sim_time_s`` is due (<= 0: due); rebases when far behind."""
        if math.isinf(self.speed_factor):
            return 0.0
        due = self._wall0 + (sim_time_s - self._sim0) / self.speed_factor
        now = time.monotonic()
        if now - due > self.max_lag_s:
            self.overruns += 1
            self._wall0, self._sim0 = now, sim_time_s
            return 0.0
        return due - now

    def link_time_s(self) -> float:
        """Wall seconds since :meth:`start`, plus the simulation time at start (monotonic)."""
        return time.monotonic() - self._origin


Clock = LockstepClock | RealTimeClock

__all__ = ["Clock", "LockstepClock", "RealTimeClock"]
