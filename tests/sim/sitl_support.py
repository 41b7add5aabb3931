"""Shared pieces of the SITL tests: free ports, a running simulator, a MAVSDK client, waits.

Every wait is bounded; every simulator is closed (sockets, thread) by its context manager. Ports
are picked free per test, so tests can run in parallel and never collide with a user's PX4 on
14540/14550.

**Waits judge simulated time** wherever a simulator is at hand (``wait_until(..., sim=sim)``,
``MavsdkClient.wait_for``): a timeout of T seconds means T x speed factor seconds of
*simulation*, so a loaded machine that slows the simulator down also waits longer, and a
generous wall-clock cap (:func:`wall_cap_s`) still ends a stuck test. Issue 11 (#14): the suite
must pass beside 4 busy processes (``make test-loaded``).
"""

from __future__ import annotations

import contextlib
import math
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

from uasnav.sim.mavlink_endpoint import MavlinkConfig
from uasnav.sim.simulator import SimConfig, Simulator

# Fast enough to keep the suite short, slow enough for MAVSDK's wall-clock timeouts on 2 cores.
SPEED_FACTOR = 4.0


def free_udp_port() -> int:
    """A UDP port that is free on 127.0.0.1 right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def wall_cap_s(timeout_s: float) -> float:
    """The wall-clock bound of a wait judged in simulated time (generous: 10x, plus 30 s)."""
    return 10.0 * timeout_s + 30.0


def wait_until(
    predicate: Callable[[], bool],
    timeout_s: float,
    *,
    poll_s: float = 0.02,
    what: str = "",
    sim: Simulator | None = None,
) -> None:
    """Poll ``predicate`` until true; AssertionError naming ``what`` after ``timeout_s``.

    With ``sim``, ``timeout_s`` is wall time at the simulator's speed factor, judged on its
    simulation clock (``timeout_s x speed`` simulated seconds), capped by :func:`wall_cap_s`.
    """
    wall_limit_s = wall_cap_s(timeout_s) if sim is not None else timeout_s
    wall_deadline = time.monotonic() + wall_limit_s
    sim_budget_s = timeout_s * min(sim.config.speed_factor, 1e6) if sim is not None else math.inf
    sim_deadline = sim.time_s + sim_budget_s if sim is not None else math.inf
    while time.monotonic() < wall_deadline:
        if predicate():
            return
        if sim is not None and sim.time_s > sim_deadline:
            if predicate():
                return
            raise AssertionError(f"not within {sim_budget_s:.1f} s of simulated time: {what or predicate}")
        time.sleep(poll_s)
    raise AssertionError(f"timed out after {wall_limit_s:.1f} s (wall clock) waiting for {what or predicate}")


def sleep_sim(sim: Simulator, duration_s: float) -> None:
    """Sleep until the simulator has run ``duration_s`` x speed factor simulated seconds (bounded)."""
    target = sim.time_s + duration_s * sim.config.speed_factor
    wait_until(lambda: sim.time_s >= target, duration_s * 2.0, sim=sim, what=f"{duration_s} s to pass")


def sitl_config(**overrides: Any) -> SimConfig:
    """A simulator config on free ports, camera off, at :data:`SPEED_FACTOR`."""
    mavlink = MavlinkConfig(
        api_local_port=0,
        api_remote_port=free_udp_port(),
        gcs_local_port=0,
        gcs_remote_port=free_udp_port(),
    )
    base: dict[str, Any] = {"mavlink": mavlink, "speed_factor": SPEED_FACTOR, "camera": False}
    base.update(overrides)
    return SimConfig(**base)


@contextlib.contextmanager
def running_sim(**overrides: Any) -> Iterator[Simulator]:
    sim = Simulator(sitl_config(**overrides)).start()
    try:
        yield sim
    finally:
        sim.close()


class MavsdkClient:
    """A synchronous MAVSDK 4.x ground station connected to a simulator's API link."""

    def __init__(self, port: int, *, timeout_s: float = 10.0, sim: Simulator | None = None) -> None:
        self.sim = sim  # waits judge its simulated time (module docstring)
        from mavsdk import ComponentType, Configuration, Mavsdk, log_subscribe
        from mavsdk.plugins.action import Action
        from mavsdk.plugins.mission import Mission
        from mavsdk.plugins.offboard import Offboard
        from mavsdk.plugins.param import Param
        from mavsdk.plugins.telemetry import Telemetry

        self._log_handle = log_subscribe(lambda level, msg, file, line: True)  # keep pytest output quiet
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = self.mavsdk.first_autopilot(timeout_s=timeout_s)
        if system is None:
            self.close()
            raise AssertionError(f"no autopilot on udpin://127.0.0.1:{port} within {timeout_s} s")
        self.system = system
        self.action = Action(system)
        self.param = Param(system)
        self.telemetry = Telemetry(system)
        self.offboard = Offboard(system)
        self.mission = Mission(system)
        self._latest: dict[str, Any] = {}
        self._counts: dict[str, int] = {}
        self._lock = threading.Lock()
        self._handles: list[tuple[Callable[[Any], None], Any]] = []
        for name in (
            "flight_mode",
            "armed",
            "landed_state",
            "in_air",
            "position",
            "attitude_euler",
            "position_velocity_ned",
            "altitude",
            "health",
            "home",
        ):
            self._subscribe(name)

    def _subscribe(self, name: str) -> None:
        def callback(value: Any, user_data: Any = None) -> None:
            with self._lock:
                self._latest[name] = value
                self._counts[name] = self._counts.get(name, 0) + 1

        handle = getattr(self.telemetry, f"subscribe_{name}")(callback)
        self._handles.append((getattr(self.telemetry, f"unsubscribe_{name}"), handle))

    def latest(self, name: str) -> Any:
        with self._lock:
            return self._latest.get(name)

    def count(self, name: str) -> int:
        with self._lock:
            return self._counts.get(name, 0)

    def wait_for(self, name: str, predicate: Callable[[Any], bool], timeout_s: float) -> Any:
        def ok() -> bool:
            value = self.latest(name)
            return value is not None and bool(predicate(value))

        wait_until(ok, timeout_s, what=f"telemetry {name}", sim=self.sim)
        return self.latest(name)

    def close(self) -> None:
        for unsubscribe, handle in getattr(self, "_handles", []):
            with contextlib.suppress(Exception):
                unsubscribe(handle)
        for name in ("action", "param", "telemetry", "offboard", "mission"):
            plugin = getattr(self, name, None)
            if plugin is not None:
                with contextlib.suppress(Exception):
                    plugin.destroy()
        with contextlib.suppress(Exception):
            self.mavsdk.destroy()


@contextlib.contextmanager
def mavsdk_client(sim: Simulator, *, timeout_s: float = 30.0) -> Iterator[MavsdkClient]:
    assert sim.endpoint is not None
    client = MavsdkClient(sim.endpoint.config.api_remote_port, timeout_s=timeout_s, sim=sim)
    try:
        yield client
    finally:
        client.close()


def horizontal_distance_m(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


class SimProcess:
    """``uasnav sim`` run as a user runs it (a subprocess), with its output collected."""

    def __init__(self, args: list[str], env: dict[str, str] | None = None) -> None:
        command = [sys.executable, "-m", "uasnav.cli", "sim", *args]
        self.process = subprocess.Popen(
            command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.lines: list[str] = []
        stdout = self.process.stdout
        assert stdout is not None
        self._reader = threading.Thread(
            target=lambda: self.lines.extend(iter(stdout.readline, "")), daemon=True
        )
        self._reader.start()

    @property
    def output(self) -> str:
        return "".join(self.lines)

    def wait_for_banner(self, timeout_s: float = 90.0) -> str:
        """The start-up banner (it ends with "Ctrl-C to stop."); generous for a loaded machine."""
        wait_until(
            lambda: any("Ctrl-C" in line for line in self.lines), timeout_s, what="uasnav sim's banner"
        )
        return self.output

    def stop(self, signum: int = signal.SIGINT, timeout_s: float = 30.0) -> int:
        """Send ``signum`` and wait (bounded); kill it if it does not end. The exit code."""
        if self.process.poll() is None:
            self.process.send_signal(signum)
        try:
            return self.process.wait(timeout_s)
        finally:
            self.close()

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(10)
        self._reader.join(5)


@contextlib.contextmanager
def sim_process(args: list[str], env: dict[str, str] | None = None) -> Iterator[SimProcess]:
    """A :class:`SimProcess`, always ended (killed if a test left it running)."""
    sim = SimProcess(args, env)
    try:
        yield sim
    finally:
        sim.close()
