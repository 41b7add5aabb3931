"""Sensor calibration as PX4 SITL runs it (``MAV_CMD_PREFLIGHT_CALIBRATION``), reported in STATUSTEXT.

PX4 acknowledges the command (``ACCEPTED``) and reports the run in STATUSTEXTs that QGroundControl
and MAVSDK's ``calibration`` plugin parse (PX4's ``calibration_messages.h``):
``[cal] calibration started: 2 <sensor>``, ``[cal] progress <N>`` (percent), and
``[cal] calibration done: <sensor>`` or ``[cal] calibration failed: <reason>``.

Two calibrations need nothing but a vehicle at rest, and run here:

* **gyro** (param1 = 1): the body rates are averaged for :data:`GYRO_DURATION_S` and written
  to ``CAL_GYRO0_XOFF/YOFF/ZOFF`` (FRD, rad/s: the simulated gyro has no bias, so they are the
  residual motion); a vehicle that turns faster than :data:`MOTION_LIMIT_RAD_S` fails;
* **level horizon** (param5 = 2): the mean roll and pitch go to ``SENS_BOARD_X_OFF/Y_OFF`` (deg).

The accelerometer and magnetometer calibrations need the vehicle turned by hand through six
orientations, which no one can do to a simulated vehicle: they are refused with a STATUSTEXT
(*[cal] calibration failed: accel, not in simulation*: one STATUSTEXT chunk, as calibration
parsers read them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

from uasnav.frames import euler_rpy_from_quat_wxyz
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.state import VehicleState

GYRO_DURATION_S = 2.0
LEVEL_DURATION_S = 1.0
MOTION_LIMIT_RAD_S = 0.3
PROGRESS_STEP_PERCENT = 10
CAL_VERSION = 2  # "[cal] calibration started: 2 gyro": PX4's protocol version


class CalibrationKind(Enum):
    GYRO = "gyro"
    LEVEL = "level"


@dataclass
class _Run:
    kind: CalibrationKind
    started_s: float
    duration_s: float
    last_percent: int = -1
    rates_sum_frd: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    roll_pitch_sum_rad: list[float] = field(default_factory=lambda: [0.0, 0.0])
    samples: int = 0
    peak_rate_rad_s: float = 0.0


class Calibrations:
    """The calibration in progress, if any; :meth:`tick` each control cycle returns its texts."""

    def __init__(self, params: ParamStore) -> None:
        self.params = params
        self._run: _Run | None = None

    @property
    def running(self) -> bool:
        return self._run is not None

    def start(self, kind: CalibrationKind, time_s: float) -> str:
        """Begin ``kind``; the ``started`` STATUSTEXT."""
        duration = GYRO_DURATION_S if kind is CalibrationKind.GYRO else LEVEL_DURATION_S
        self._run = _Run(kind, time_s, duration)
        return f"[cal] calibration started: {CAL_VERSION} {kind.value}"

    def cancel(self) -> str | None:
        if self._run is None:
            return None
        self._run = None
        return "[cal] calibration cancelled"

    def tick(self, state: VehicleState) -> list[str]:
        run = self._run
        if run is None:
            return []
        texts: list[str] = []
        p, q, r = state.angular_velocity_flu_rad_s
        rates_frd = (p, -q, -r)
        roll, pitch, _ = euler_rpy_from_quat_wxyz(state.quat_enu_flu_wxyz)
        for k in range(3):
            run.rates_sum_frd[k] += rates_frd[k]
        # FLU pitch is nose down positive; PX4's FRD pitch is nose up positive.
        run.roll_pitch_sum_rad[0] += roll
        run.roll_pitch_sum_rad[1] -= pitch
        run.samples += 1
        run.peak_rate_rad_s = max(run.peak_rate_rad_s, math.sqrt(p * p + q * q + r * r))
        if run.peak_rate_rad_s > MOTION_LIMIT_RAD_S:
            self._run = None
            return [f"[cal] calibration failed: {run.kind.value} motion detected, keep the vehicle still"]
        fraction = min(1.0, (state.time_s - run.started_s) / run.duration_s)
        percent = int(fraction * 100) // PROGRESS_STEP_PERCENT * PROGRESS_STEP_PERCENT
        if percent > run.last_percent:
            run.last_percent = percent
            texts.append(f"[cal] progress <{percent}>")
        if fraction >= 1.0:
            self._finish(run)
            texts.append(f"[cal] calibration done: {run.kind.value}")
            self._run = None
        return texts

    def _finish(self, run: _Run) -> None:
        n = max(run.samples, 1)
        if run.kind is CalibrationKind.GYRO:
            for axis, total in zip("XYZ", run.rates_sum_frd, strict=True):
                self.params.set(f"CAL_GYRO0_{axis}OFF", total / n)
        else:
            self.params.set("SENS_BOARD_X_OFF", math.degrees(run.roll_pitch_sum_rad[0] / n))
            self.params.set("SENS_BOARD_Y_OFF", math.degrees(run.roll_pitch_sum_rad[1] / n))


__all__ = ["CAL_VERSION", "CalibrationKind", "Calibrations"]
