"""`MavsdkVehicle`: the :class:`~uasnav.link.vehicle.Vehicle` protocol over MAVSDK 4.x.

Uses the synchronous API of PyPI ``mavsdk`` 4.x (ctypes over libcmavsdk; no mavsdk_server, no
gRPC). Every request goes through the ``*_async`` twin with a callback, and the caller waits on
an event with a ``time.monotonic()`` deadline, so that no call can hang longer than its
``timeout_s`` whatever the link does. A failed request raises
:class:`~uasnav.errors.LinkError` whose ``result`` is the MAVSDK result enum.

Any MAVSDK connection URL works: ``udpin://127.0.0.1:14540`` (the simulator, PX4 SITL),
``udpout://192.168.1.10:14580``, ``serial:///dev/ttyUSB0:57600``, ``tcpout://...``.

**A lost vehicle ends every wait.** A take-off (or any other wait on the vehicle's state) ends
with a ``LinkError`` once no heartbeat has been heard for ``link_loss_grace_s`` after MAVSDK
declared the link lost, as the navigator's own rule in flight, instead of waiting out its
timeout. A host that knows more can say so at once: ``vehicle_gone`` (the SITL backend's check
that the simulator process has exited) is polled during every wait, and its answer ends the wait
with that reason.

Telemetry is cached from subscriptions (callbacks on MAVSDK's thread, guarded by a lock). No
position stream is subscribed at all: altitude comes from the ALTITUDE message (barometer,
``altitude_relative_m``) and heading from the attitude, both of which a GPS-denied PX4 still
sends; the navigator must fly by the camera alone.

Degrees exist only here: MAVSDK's ``VelocityNedYaw`` and ``EulerAngle`` are in degrees.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from uasnav.errors import ConfigError, LinkError
from uasnav.link.vehicle import FlightMode, LandedState, Telemetry, VelocityCommand, holding_after_takeoff

_log = logging.getLogger(__name__)

_URL_SCHEMES = (
    "udpin://",
    "udpout://",
    "udp://",
    "tcpin://",
    "tcpout://",
    "tcp://",
    "serial://",
    "serial_flowcontrol://",
)

# MAVSDK telemetry FlightMode (IntEnum values) -> ours.
_FLIGHT_MODES = {
    0: FlightMode.UNKNOWN,
    1: FlightMode.READY,
    2: FlightMode.TAKEOFF,
    3: FlightMode.HOLD,
    4: FlightMode.MISSION,
    5: FlightMode.RETURN,
    6: FlightMode.LAND,
    7: FlightMode.OFFBOARD,
    8: FlightMode.FOLLOW_ME,
    9: FlightMode.MANUAL,
    10: FlightMode.ALTCTL,
    11: FlightMode.POSCTL,
    12: FlightMode.ACRO,
    13: FlightMode.STABILIZED,
}
_LANDED_STATES = {
    0: LandedState.UNKNOWN,
    1: LandedState.ON_GROUND,
    2: LandedState.IN_AIR,
    3: LandedState.TAKING_OFF,
    4: LandedState.LANDING,
}


_mavsdk_log_hooked = False
#: how often a wait looks at the vehicle's state and at ``vehicle_gone`` (seconds)
_POLL_S = 0.05


def _route_mavsdk_log() -> None:
    """Send libmavsdk's console output to this module's logger (once per process)."""
    global _mavsdk_log_hooked
    if _mavsdk_log_hooked:
        return
    from mavsdk import log_subscribe

    def forward(level: Any, message: str, file: str, line: int) -> bool:
        _log.debug("mavsdk: %s (%s:%s)", message, file, line)
        return True  # suppress MAVSDK's own printing

    log_subscribe(forward)
    _mavsdk_log_hooked = True


def validate_connection_url(url: str) -> str:
    """The URL if MAVSDK can open it; a ConfigError naming the accepted forms otherwise."""
    if not url.startswith(_URL_SCHEMES):
        raise ConfigError(
            f"MAVSDK connection URL {url!r} is not of a known form; use e.g. udpin://127.0.0.1:14540 "
            "(simulator or PX4 SITL), udpout://IP:PORT, tcpout://IP:PORT or serial:///dev/ttyUSB0:57600"
        )
    return url


@dataclass(frozen=True)
class AttitudeSample:
    """One attitude report, kept so that a frame's fix uses the attitude it was taken at."""

    #: ``time.monotonic()`` when the report arrived (the agent's clock)
    arrival_time_s: float
    roll_rad: float
    pitch_rad: float
    yaw_ned_rad: float
    #: the latest altitude report at that moment (m above home)
    altitude_m: float
    #: the vehicle's own timestamp of the report (ATTITUDE time_boot_ms); NaN when absent
    vehicle_time_s: float


class _Pending:
    """One outstanding MAVSDK request: the callback stores the result and wakes the waiter."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.result: Any = None

    def callback(self, result: Any, user_data: Any = None) -> None:
        self.result = result
        self.event.set()


class MavsdkVehicle:
    """A vehicle reached through MAVSDK (see the module docstring)."""

    def __init__(
        self,
        url: str = "udpin://127.0.0.1:14540",
        *,
        velocity_rate_hz: float = 20.0,
        link_loss_grace_s: float = 3.0,
        vehicle_gone: Callable[[], str | None] | None = None,
    ) -> None:
        """``link_loss_grace_s``: how long after MAVSDK declared the link lost a wait gives up;
        ``vehicle_gone``: why the vehicle is gone for good, or None (module docstring)."""
        self.url = validate_connection_url(url)
        self._lock = threading.Lock()
        self._mavsdk: Any = None
        self._system: Any = None
        self._action: Any = None
        self._offboard: Any = None
        self._telemetry: Any = None
        self._connected = False
        #: when MAVSDK declared the link lost (``time.monotonic()``), None while connected
        self._lost_since_s: float | None = None
        self._link_loss_grace_s = link_loss_grace_s
        self._vehicle_gone = vehicle_gone
        self._armed = False
        self._mode = FlightMode.UNKNOWN
        self._landed = LandedState.UNKNOWN
        self._altitude_m = math.nan
        self._heading_rad = math.nan
        self._rpy_rad = (math.nan, math.nan, math.nan)
        self._battery = math.nan
        self._last_update_s = math.nan
        self._subscriptions: list[tuple[Callable[[Any], None], Any]] = []
        self._history: deque[AttitudeSample] = deque(maxlen=400)
        self.velocity_rate_hz = velocity_rate_hz

    # --- connection ------------------------------------------------------------------------------

    def connect(self, *, timeout_s: float = 20.0) -> None:
        from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
        from mavsdk.plugins.action import Action
        from mavsdk.plugins.offboard import Offboard
        from mavsdk.plugins.telemetry import Telemetry as MavsdkTelemetry

        deadline = time.monotonic() + timeout_s
        _route_mavsdk_log()
        self._mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        result = self._mavsdk.add_any_connection(self.url)
        if result != ConnectionResult.SUCCESS:
            raise LinkError(
                f"MAVSDK could not open {self.url!r}: {ConnectionResult(result).name}", result=result
            )
        system = None
        while system is None:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                raise LinkError(
                    f"no autopilot heartbeat on {self.url} within {timeout_s:.1f} s; is the vehicle (or "
                    "`uasnav sim`) running and sending to this port?",
                    result="NO_SYSTEM",
                )
            system = self._mavsdk.first_autopilot(timeout_s=min(1.0, remaining))
        self._system = system
        self._action = Action(system)
        self._offboard = Offboard(system)
        self._telemetry = MavsdkTelemetry(system)
        self._connected = bool(system.is_connected())
        self._subscribe()
        _log.info("connected to system %d on %s", system.get_system_id(), self.url)
        # Wait for the first heartbeat-derived fields so telemetry() is meaningful at once.
        self._wait_for(
            lambda t: t.flight_mode is not FlightMode.UNKNOWN, deadline, "the first flight-mode report"
        )

    def _subscribe(self) -> None:
        tel = self._telemetry

        def on_connected(value: Any, user_data: Any = None) -> None:
            with self._lock:
                self._connected = bool(value)
                if not value and self._lost_since_s is None:
                    self._lost_since_s = time.monotonic()
                elif value:
                    self._lost_since_s = None
            if not value:
                _log.warning("MAVSDK: heartbeats from the vehicle timed out")

        def on_armed(value: Any, user_data: Any = None) -> None:
            with self._lock:
                self._armed = bool(value)
                self._last_update_s = time.monotonic()

        def on_mode(value: Any, user_data: Any = None) -> None:
            with self._lock:
                self._mode = _FLIGHT_MODES.get(int(value), FlightMode.UNKNOWN)

        def on_landed(value: Any, user_data: Any = None) -> None:
            with self._lock:
                self._landed = _LANDED_STATES.get(int(value), LandedState.UNKNOWN)

        def on_altitude(value: Any, user_data: Any = None) -> None:
            with self._lock:
                self._altitude_m = float(value.altitude_relative_m)

        def on_attitude(value: Any, user_data: Any = None) -> None:
            rpy = (math.radians(value.roll_deg), math.radians(value.pitch_deg), math.radians(value.yaw_deg))
            vehicle_time_s = float(value.timestamp_us) / 1e6 if value.timestamp_us else math.nan
            with self._lock:
                self._rpy_rad = rpy
                self._history.append(AttitudeSample(time.monotonic(), *rpy, self._altitude_m, vehicle_time_s))

        def on_battery(value: Any, user_data: Any = None) -> None:
            remaining = float(value.remaining_percent)
            with self._lock:
                self._battery = remaining / 100.0 if remaining > 1.0 else remaining

        self._system.subscribe_is_connected(on_connected)
        for name, callback in (
            ("armed", on_armed),
            ("flight_mode", on_mode),
            ("landed_state", on_landed),
            ("altitude", on_altitude),
            ("attitude_euler", on_attitude),
            ("battery", on_battery),
        ):
            handle = getattr(tel, f"subscribe_{name}")(callback)
            self._subscriptions.append((getattr(tel, f"unsubscribe_{name}"), handle))

    def close(self) -> None:
        try:
            for unsubscribe, handle in self._subscriptions:
                try:
                    unsubscribe(handle)
                except Exception as error:  # teardown must never raise
                    _log.debug("unsubscribe failed: %s", error)
            self._subscriptions.clear()
            if self._mavsdk is not None:
                self._mavsdk.destroy()
        except Exception as error:
            _log.warning("closing MAVSDK failed: %s", error)
        finally:
            self._mavsdk = None
            self._system = None

    def __enter__(self) -> MavsdkVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- telemetry and clock -----------------------------------------------------------------------

    def telemetry(self) -> Telemetry:
        with self._lock:
            yaw = self._rpy_rad[2]
            return Telemetry(
                time_s=time.monotonic(),
                connected=self._connected,
                armed=self._armed,
                flight_mode=self._mode,
                landed_state=self._landed,
                altitude_m=self._altitude_m,
                heading_ned_rad=self._heading_rad if math.isfinite(self._heading_rad) else yaw,
                roll_rad=self._rpy_rad[0],
                pitch_rad=self._rpy_rad[1],
                yaw_ned_rad=yaw,
                battery_remaining=self._battery,
            )

    def telemetry_at(self, time_s: float, *, on_vehicle_clock: bool = False) -> Telemetry:
        """The latest snapshot, with attitude and altitude from the report nearest ``time_s``.

        ``time_s`` is ``time.monotonic()`` (a frame's arrival), or, with ``on_vehicle_clock``, the
        vehicle's clock (ATTITUDE's time_boot_ms): exact for frames the camera stamps with it
        (the simulator's stream).
        """
        current = self.telemetry()
        with self._lock:
            if on_vehicle_clock:
                samples = [(s.vehicle_time_s, s) for s in self._history if math.isfinite(s.vehicle_time_s)]
            else:
                samples = [(s.arrival_time_s, s) for s in self._history]
        if not samples:
            return current
        _, best = min(samples, key=lambda pair: abs(pair[0] - time_s))
        return dataclasses.replace(
            current,
            roll_rad=best.roll_rad,
            pitch_rad=best.pitch_rad,
            yaw_ned_rad=best.yaw_ned_rad,
            heading_ned_rad=best.yaw_ned_rad,
            altitude_m=best.altitude_m,
        )

    def now_s(self) -> float:
        return time.monotonic()

    def wait(self, duration_s: float) -> None:
        if duration_s > 0.0:
            time.sleep(duration_s)

    def _check_link(self, what: str) -> None:
        """LinkError when the vehicle is gone (``vehicle_gone``) or its link has been lost for longer
        than the grace: a wait for ``what`` would only run out its timeout."""
        if self._vehicle_gone is not None:
            gone = self._vehicle_gone()
            if gone is not None:
                raise LinkError(f"{what}: {gone}", result="VEHICLE_GONE")
        with self._lock:
            lost_since_s = self._lost_since_s
        if lost_since_s is not None and time.monotonic() - lost_since_s >= self._link_loss_grace_s:
            raise LinkError(
                f"{what}: link to the vehicle lost (no heartbeat for {time.monotonic() - lost_since_s:.1f} s "
                "since MAVSDK declared it lost)",
                result="CONNECTION_LOST",
            )

    def _wait_for(self, condition: Callable[[Telemetry], bool], deadline: float, what: str) -> Telemetry:
        while True:
            telemetry = self.telemetry()
            if condition(telemetry):
                return telemetry
            self._check_link(f"waiting for {what}")
            if time.monotonic() >= deadline:
                raise LinkError(
                    f"timed out waiting for {what} (mode {telemetry.flight_mode.value}, armed {telemetry.armed}, "
                    f"altitude {telemetry.altitude_m:.1f} m, connected {telemetry.connected})",
                    result="TIMEOUT",
                )
            time.sleep(_POLL_S)

    # --- requests ------------------------------------------------------------------------------------

    def _require(self) -> None:
        if self._system is None:
            raise LinkError("vehicle is not connected; call connect() first", result="NO_SYSTEM")

    def _request(
        self, name: str, start: Callable[..., None], *args: Any, success: Any, timeout_s: float
    ) -> None:
        """Start ``start(*args, callback)`` and wait for its result until the deadline."""
        self._require()
        pending = _Pending()
        start(*args, pending.callback)
        deadline = time.monotonic() + timeout_s
        while not pending.event.wait(min(_POLL_S, max(0.0, deadline - time.monotonic()))):
            if time.monotonic() >= deadline:
                raise LinkError(
                    f"{name}: no answer from the vehicle within {timeout_s:.1f} s", result="TIMEOUT"
                )
            self._check_link(name)
        if pending.result != success:
            result_name = getattr(pending.result, "name", str(pending.result))
            raise LinkError(f"{name} refused by the vehicle: {result_name}", result=pending.result)

    def _action_request(self, name: str, *args: Any, timeout_s: float) -> None:
        from mavsdk.plugins.action import ActionResult

        self._request(
            name,
            getattr(self._action, f"{name}_async"),
            *args,
            success=ActionResult.SUCCESS,
            timeout_s=timeout_s,
        )

    def arm(self, *, timeout_s: float = 5.0) -> None:
        deadline = time.monotonic() + timeout_s
        self._action_request("arm", timeout_s=timeout_s)
        self._wait_for(lambda t: t.armed, deadline, "the armed state")

    def takeoff(self, altitude_m: float, *, timeout_s: float = 60.0) -> None:
        if not (math.isfinite(altitude_m) and altitude_m > 0.0):
            raise ConfigError(f"takeoff altitude_m must be a positive number, got {altitude_m!r}")
        deadline = time.monotonic() + timeout_s
        step_s = min(5.0, timeout_s)
        # PX4's takeoff climbs to MIS_TAKEOFF_ALT: set it to the mission altitude first.
        self._action_request("set_takeoff_altitude", float(altitude_m), timeout_s=step_s)
        if self.telemetry().armed:
            self._action_request("takeoff", timeout_s=step_s)
        else:
            # PX4's order (its `commander takeoff`): Takeoff mode, then arm; a GPS-denied vehicle
            # can arm in no other mode it could take off in. An older PX4 refuses a take-off
            # while disarmed: then arm first.
            try:
                self._action_request("takeoff", timeout_s=step_s)
                self.arm(timeout_s=step_s)
            except LinkError:
                if self.telemetry().armed:
                    raise
                self.arm(timeout_s=step_s)
                self._action_request("takeoff", timeout_s=step_s)
        self._wait_for(
            lambda t: t.altitude_m >= altitude_m - 1.0 and holding_after_takeoff(t),
            deadline,
            f"the climb to {altitude_m:.1f} m and the hold at the top",
        )

    def start_velocity_control(self, *, timeout_s: float = 5.0) -> None:
        from mavsdk.plugins.offboard import OffboardResult, VelocityNedYaw

        self._require()
        deadline = time.monotonic() + timeout_s
        yaw = self.telemetry().yaw_ned_rad
        # Offboard needs a setpoint first (MAVSDK refuses start() without one).
        self._offboard.set_velocity_ned(
            VelocityNedYaw(0.0, 0.0, 0.0, math.degrees(yaw) if math.isfinite(yaw) else 0.0)
        )
        self._request(
            "offboard start", self._offboard.start_async, success=OffboardResult.SUCCESS, timeout_s=timeout_s
        )
        self._wait_for(lambda t: t.flight_mode is FlightMode.OFFBOARD, deadline, "the offboard mode")

    def set_velocity_ned(self, command: VelocityCommand) -> None:
        from mavsdk.plugins.offboard import OffboardError, VelocityNedYaw

        self._require()
        try:
            self._offboard.set_velocity_ned(
                VelocityNedYaw(
                    command.north_m_s, command.east_m_s, command.down_m_s, math.degrees(command.yaw_ned_rad)
                )
            )
        except OffboardError as error:
            raise LinkError(f"velocity setpoint refused: {error.result.name}", result=error.result) from None

    def _stop_offboard(self, timeout_s: float) -> None:
        from mavsdk.plugins.offboard import OffboardResult

        if self._offboard is not None and self._offboard.is_active():
            try:
                self._request(
                    "offboard stop",
                    self._offboard.stop_async,
                    success=OffboardResult.SUCCESS,
                    timeout_s=timeout_s,
                )
            except LinkError as error:
                _log.warning("%s", error)

    def hold(self, *, timeout_s: float = 5.0) -> None:
        self._stop_offboard(timeout_s)
        self._action_request("hold", timeout_s=timeout_s)

    # Land and Return are asked for straight from Offboard, as PX4 allows: MAVSDK's offboard stop
    # asks for Hold first, which PX4 refuses without a global position (a GPS-denied flight), so
    # every landing logged a COMMAND_DENIED. MAVSDK stops its setpoint stream by itself once the
    # heartbeat shows the vehicle out of Offboard.
    def land(self, *, timeout_s: float = 5.0) -> None:
        self._action_request("land", timeout_s=timeout_s)

    def return_to_launch(self, *, timeout_s: float = 5.0) -> None:
        self._action_request("return_to_launch", timeout_s=timeout_s)

    def disarm(self, *, timeout_s: float = 5.0) -> None:
        self._action_request("disarm", timeout_s=timeout_s)


__all__ = ["AttitudeSample", "MavsdkVehicle", "validate_connection_url"]
