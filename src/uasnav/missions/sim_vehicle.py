"""`SimVehicle`: the :class:`~uasnav.link.vehicle.Vehicle` protocol in-process, lockstep with
the :class:`~uasnav.sim.simulator.Simulator`.

Commands go straight to the simulator's PX4-like commander (the same mode machine, offboard
admission and failsafes that MAVLink clients meet), and :meth:`SimVehicle.wait` advances the
simulation: nothing runs unless the agent waits, so a lockstep mission is deterministic for a
seed and runs as fast as the CPU allows.

Like MAVSDK, the adapter re-sends the current offboard setpoint every control cycle while
velocity control is active; :meth:`SimVehicle.cut_link` stops that stream and the telemetry
(the link-loss fault), after which the commander's offboard-loss failsafe engages on its own.

Telemetry exposes no horizontal position, exactly like :class:`~uasnav.link.mavsdk_vehicle.MavsdkVehicle`;
the lockstep backend reads the simulator's ground truth separately, for evaluation only.

It lives in :mod:`uasnav.missions` because it imports both sides: the agent's link protocol and
the simulator (``tests/test_architecture.py``: only missions may).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

from uasnav.errors import ConfigError, LinkError
from uasnav.frames import (
    enu_from_ned,
    euler_rpy_from_quat_wxyz,
    quat_ned_frd_from_enu_flu,
    yaw_enu_from_ned,
)
from uasnav.link.vehicle import FlightMode, LandedState, Telemetry, VelocityCommand, holding_after_takeoff
from uasnav.missions.px4_modes import FLIGHT_MODES, LANDED_STATES
from uasnav.sim.commander import CommandOutcome, OffboardSetpoint
from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.simulator import Simulator

_log = logging.getLogger(__name__)


class SimVehicle:
    """A vehicle that is the in-process :class:`~uasnav.sim.simulator.Simulator` (lockstep)."""

    def __init__(self, simulator: Simulator) -> None:
        self.sim = simulator
        self.commander = simulator.commander
        self._setpoint: OffboardSetpoint | None = None
        self._streaming = False
        self._link_cut = False
        self._frozen: Telemetry | None = None
        self.commands_sent = 0

    # --- link -----------------------------------------------------------------------------------

    def connect(self, *, timeout_s: float = 20.0) -> None:
        return None

    def close(self) -> None:
        self._streaming = False

    @property
    def link_cut(self) -> bool:
        return self._link_cut

    def cut_link(self) -> None:
        """The link-loss fault: no more setpoints reach the vehicle, no more telemetry arrives."""
        if not self._link_cut:
            self._frozen = self.telemetry()
            self._link_cut = True
            self._streaming = False
            _log.info("t=%.2f s: link to the vehicle cut", self.now_s())

    # --- clock ------------------------------------------------------------------------------------

    def now_s(self) -> float:
        return float(self.sim.time_s)

    def _cycle(self) -> None:
        if self._streaming and self._setpoint is not None and not self._link_cut:
            self.commander.offboard_setpoint(self._setpoint, link_time_s=self.sim.time_s)
        self.sim.step()

    def wait(self, duration_s: float) -> None:
        cycles = max(1, round(duration_s * self.sim.config.control_rate_hz)) if duration_s > 0 else 0
        for _ in range(cycles):
            self._cycle()

    def _wait_until(self, condition: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = self.now_s() + timeout_s
        while not condition():
            if self.now_s() >= deadline:
                t = self.telemetry()
                raise LinkError(
                    f"timed out after {timeout_s:.1f} s (simulated) waiting for {what} "
                    f"(mode {t.flight_mode.value}, altitude {t.altitude_m:.1f} m)",
                    result="TIMEOUT",
                )
            self._cycle()

    # --- telemetry --------------------------------------------------------------------------------

    def telemetry(self) -> Telemetry:
        if self._link_cut and self._frozen is not None:
            frozen = self._frozen
            return Telemetry(
                time_s=self.now_s(),
                connected=False,
                armed=frozen.armed,
                flight_mode=frozen.flight_mode,
                landed_state=frozen.landed_state,
                altitude_m=frozen.altitude_m,
                heading_ned_rad=frozen.heading_ned_rad,
                roll_rad=frozen.roll_rad,
                pitch_rad=frozen.pitch_rad,
                yaw_ned_rad=frozen.yaw_ned_rad,
                battery_remaining=frozen.battery_remaining,
            )
        state = self.sim.state
        status = self.commander.status()
        roll, pitch, yaw = euler_rpy_from_quat_wxyz(quat_ned_frd_from_enu_flu(state.quat_enu_flu_wxyz))
        return Telemetry(
            time_s=state.time_s,
            connected=True,
            armed=status.armed,
            flight_mode=FLIGHT_MODES.get(status.mode, FlightMode.UNKNOWN),
            landed_state=LANDED_STATES.get(status.landed_state, LandedState.UNKNOWN),
            altitude_m=state.position_enu_m[2] - status.home_enu_m[2],
            heading_ned_rad=yaw,
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_ned_rad=yaw,
            battery_remaining=state.battery_remaining,
        )

    def telemetry_at(self, time_s: float, *, on_vehicle_clock: bool = False) -> Telemetry:
        """The current telemetry: in lockstep a frame is rendered and recognised while simulated
        time stands still, so the attitude at the frame's time is the one now."""
        return self.telemetry()

    # --- commands ---------------------------------------------------------------------------------

    def _check(self, name: str, outcome: CommandOutcome) -> None:
        self.commands_sent += 1
        if self._link_cut:
            raise LinkError(f"{name}: the link to the vehicle is down", result="CONNECTION_ERROR")
        if not outcome.accepted:
            raise LinkError(
                f"{name} refused by the vehicle: {outcome.result.name} {outcome.text}".strip(),
                result=outcome.result,
            )

    def arm(self, *, timeout_s: float = 5.0) -> None:
        if self._link_cut:
            raise LinkError("arm: the link to the vehicle is down", result="CONNECTION_ERROR")
        self._check("arm", self.commander.arm())

    def takeoff(self, altitude_m: float, *, timeout_s: float = 60.0) -> None:
        if not (math.isfinite(altitude_m) and altitude_m > 0.0):
            raise ConfigError(f"takeoff altitude_m must be a positive number, got {altitude_m!r}")
        # PX4's order: Takeoff mode, then arm (Vehicle.takeoff).
        self._check("takeoff", self.commander.takeoff(self.commander.home_amsl_m + altitude_m))
        if not self.commander.armed:
            self.arm(timeout_s=timeout_s)
        self._wait_until(
            lambda: (
                self.telemetry().altitude_m >= altitude_m - 1.0 and holding_after_takeoff(self.telemetry())
            ),
            timeout_s,
            f"the climb to {altitude_m:.1f} m",
        )

    def start_velocity_control(self, *, timeout_s: float = 5.0) -> None:
        yaw_ned = self.telemetry().yaw_ned_rad
        self._setpoint = OffboardSetpoint(
            velocity_enu_m_s=(0.0, 0.0, 0.0), yaw_enu_rad=yaw_enu_from_ned(yaw_ned)
        )
        self._streaming = True
        # PX4 admits offboard only once setpoints stream (> 2 Hz): stream a few cycles first.
        self.wait(0.2)
        self._check("offboard start", self.commander.set_mode(Px4Mode.OFFBOARD))
        self._wait_until(
            lambda: self.telemetry().flight_mode is FlightMode.OFFBOARD, timeout_s, "the offboard mode"
        )

    def set_velocity_ned(self, command: VelocityCommand) -> None:
        if self._link_cut:
            return  # like a radio that is out of range: the packet is sent, nobody hears it
        east, north, up = (
            float(v) for v in enu_from_ned((command.north_m_s, command.east_m_s, command.down_m_s))
        )
        self._setpoint = OffboardSetpoint(
            velocity_enu_m_s=(east, north, up), yaw_enu_rad=yaw_enu_from_ned(command.yaw_ned_rad)
        )
        self.commands_sent += 1

    def _leave_offboard(self) -> None:
        self._streaming = False

    def hold(self, *, timeout_s: float = 5.0) -> None:
        self._leave_offboard()
        self._check("hold", self.commander.set_mode(Px4Mode.AUTO_LOITER))

    def land(self, *, timeout_s: float = 5.0) -> None:
        self._leave_offboard()
        self._check("land", self.commander.land())

    def return_to_launch(self, *, timeout_s: float = 5.0) -> None:
        self._leave_offboard()
        self._check("return", self.commander.return_to_launch())


__all__ = ["SimVehicle"]
