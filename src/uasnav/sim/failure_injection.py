"""PX4's failure injection (``MAV_CMD_INJECT_FAILURE``; MAVSDK's ``failure.inject``).

PX4 refuses the command (``DENIED``) unless ``SYS_FAILURE_EN`` is 1. param1 is the
``FAILURE_UNIT``, param2 the ``FAILURE_TYPE``, param3 the instance (0: all, else 1-based).
What the simulated vehicle can fail, as PX4 SITL does:

* ``SENSOR_GPS`` ``OFF``: the receiver stops (``GPS_RAW_INT`` reports no fix); the estimator
  dead-reckons its global position for ``EKF2_NOAID_TOUT`` and then loses it, so modes that
  need it fall back as PX4's failsafe framework has them (Hold -> Return -> Land);
* ``SYSTEM_MOTOR`` ``OFF``: the motor's command goes to zero (instance 1..4, or 0 for all);
* ``SYSTEM_RC_SIGNAL`` ``OFF``: manual control input is dropped (the manual-control loss failsafe);
* ``OK`` of a unit clears what was injected on it. Any other unit or type: ``UNSUPPORTED``.

:class:`InjectedFailures` holds what is failed; the commander asks it, the vehicle reads the
failed motors from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink2

MOTOR_COUNT = 4


class FailureUnit(IntEnum):
    """MAVLink ``FAILURE_UNIT`` (the ones the vehicle knows by name)."""

    SENSOR_GYRO = mavlink2.FAILURE_UNIT_SENSOR_GYRO
    SENSOR_ACCEL = mavlink2.FAILURE_UNIT_SENSOR_ACCEL
    SENSOR_MAG = mavlink2.FAILURE_UNIT_SENSOR_MAG
    SENSOR_BARO = mavlink2.FAILURE_UNIT_SENSOR_BARO
    SENSOR_GPS = mavlink2.FAILURE_UNIT_SENSOR_GPS
    SYSTEM_BATTERY = mavlink2.FAILURE_UNIT_SYSTEM_BATTERY
    SYSTEM_MOTOR = mavlink2.FAILURE_UNIT_SYSTEM_MOTOR
    SYSTEM_RC_SIGNAL = mavlink2.FAILURE_UNIT_SYSTEM_RC_SIGNAL
    SYSTEM_MAVLINK_SIGNAL = mavlink2.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL


class FailureType(IntEnum):
    """MAVLink ``FAILURE_TYPE``."""

    OK = mavlink2.FAILURE_TYPE_OK
    OFF = mavlink2.FAILURE_TYPE_OFF
    STUCK = mavlink2.FAILURE_TYPE_STUCK
    GARBAGE = mavlink2.FAILURE_TYPE_GARBAGE
    WRONG = mavlink2.FAILURE_TYPE_WRONG
    SLOW = mavlink2.FAILURE_TYPE_SLOW
    DELAYED = mavlink2.FAILURE_TYPE_DELAYED
    INTERMITTENT = mavlink2.FAILURE_TYPE_INTERMITTENT


@dataclass(frozen=True)
class InjectionResult:
    """Whether the injection is supported, and the STATUSTEXT that says what happened."""

    supported: bool
    text: str


def _name(enum: type[IntEnum], value: int) -> str:
    try:
        return enum(value).name
    except ValueError:
        return str(value)


class InjectedFailures:
    """What is failed now. Times are simulation seconds."""

    def __init__(self) -> None:
        self.gps_off_since_s = math.nan
        self.motors_off: frozenset[int] = frozenset()  # 0-based motor indices
        self.rc_signal_off = False

    @property
    def gps_off(self) -> bool:
        return not math.isnan(self.gps_off_since_s)

    def clear(self) -> None:
        self.__init__()  # type: ignore[misc]

    def inject(self, unit: int, failure: int, instance: int, *, time_s: float) -> InjectionResult:
        """Apply one ``INJECT_FAILURE`` (already checked: ``SYS_FAILURE_EN`` on, numbers finite)."""
        label = f"{_name(FailureUnit, unit)} {_name(FailureType, failure)}"
        if failure not in (FailureType.OK, FailureType.OFF):
            return InjectionResult(False, f"Failure injection: {label} not supported (only OFF and OK)")
        off = failure == FailureType.OFF
        if unit == FailureUnit.SENSOR_GPS:
            if instance not in (0, 1):
                return InjectionResult(False, f"Failure injection: GPS instance {instance} does not exist")
            self.gps_off_since_s = (self.gps_off_since_s if self.gps_off else time_s) if off else math.nan
            return InjectionResult(True, f"Failure injected: {label}" if off else "Failure cleared: GPS")
        if unit == FailureUnit.SYSTEM_MOTOR:
            if not 0 <= instance <= MOTOR_COUNT:
                return InjectionResult(
                    False, f"Failure injection: motor instance {instance} (0 all, 1..{MOTOR_COUNT})"
                )
            chosen = frozenset(range(MOTOR_COUNT)) if instance == 0 else frozenset({instance - 1})
            self.motors_off = self.motors_off | chosen if off else self.motors_off - chosen
            which = "all motors" if instance == 0 else f"motor {instance}"
            return InjectionResult(
                True, f"Failure injected: {which} off" if off else f"Failure cleared: {which}"
            )
        if unit == FailureUnit.SYSTEM_RC_SIGNAL:
            self.rc_signal_off = off
            return InjectionResult(
                True, f"Failure injected: {label}" if off else "Failure cleared: RC signal"
            )
        return InjectionResult(False, f"Failure injection: {label} not supported in this simulator")


__all__ = ["MOTOR_COUNT", "FailureType", "FailureUnit", "InjectedFailures", "InjectionResult"]
