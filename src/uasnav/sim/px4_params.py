"""PX4 parameters of the simulated vehicle: names, MAVLink types, defaults, ranges and units.

The table follows PX4's own names so that MAVSDK (``get_takeoff_altitude`` reads
``MIS_TAKEOFF_ALT``), MAVProxy and QGroundControl find what they look for. Values live in a
:class:`ParamStore`, which the commander reads every cycle (a ``param set`` takes effect at
once) and the MAVLink endpoint serves over the parameter protocol.

PX4 sends INT32 parameters *bytewise* in PARAM_VALUE's float field (the four bytes of the
integer reinterpreted as a float; MAVSDK's ``Conversion::Bitwise``), REAL32 ones as plain floats:
:func:`encode_param_value` / :func:`decode_param_value` do that.
"""

from __future__ import annotations

import math
import struct
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink2

from uasnav.errors import ConfigError


class ParamType(IntEnum):
    """MAV_PARAM_TYPE values PX4 uses."""

    INT32 = mavlink2.MAV_PARAM_TYPE_INT32
    REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: PX4 name (at most 16 characters), type, default, inclusive range, unit."""

    name: str
    type: ParamType
    default: float
    min: float
    max: float
    unit: str
    description: str


_I = ParamType.INT32
_F = ParamType.REAL32

# PX4 defaults unless the comment says otherwise. Ranges are PX4's documented min/max.
PARAM_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("MIS_TAKEOFF_ALT", _F, 2.5, 0.0, 80.0, "m", "Take-off altitude above home"),
    ParamSpec("MIS_DIST_1WP", _F, 900.0, 0.0, 10000.0, "m", "Max distance home to first waypoint"),
    ParamSpec("MIS_YAW_TMT", _F, -1.0, -1.0, 20.0, "s", "Time-out for reaching mission yaw"),
    ParamSpec("NAV_ACC_RAD", _F, 2.0, 0.05, 200.0, "m", "Default waypoint acceptance radius"),
    ParamSpec("NAV_MC_ALT_RAD", _F, 0.8, 0.05, 200.0, "m", "Waypoint vertical acceptance radius"),
    ParamSpec("NAV_DLL_ACT", _I, 0, 0, 6, "", "Link-loss action: 0 off, 1 hold, 2 return, 3 land, 6 disarm"),
    ParamSpec(
        "COM_DLL_EXCEPT", _I, 0, 0, 31, "", "Link loss ignored in: 1 mission, 2 auto modes, 4 offboard"
    ),
    ParamSpec(
        "NAV_RCL_ACT", _I, 2, 0, 6, "", "Manual-control loss action: 1 hold, 2 return, 3 land, 6 disarm"
    ),
    ParamSpec("COM_DL_LOSS_T", _F, 10.0, 5.0, 300.0, "s", "Data-link loss time-out"),
    ParamSpec("COM_OF_LOSS_T", _F, 1.0, 0.0, 60.0, "s", "Offboard setpoint loss time-out"),
    # PX4's default is 0 (position mode via RC); without RC PX4 ends in Hold, which 5 says directly.
    ParamSpec("COM_OBL_RC_ACT", _I, 5, 0, 7, "", "Offboard-loss action: 0/5 hold, 3 return, 4 land"),
    ParamSpec("COM_DISARM_LAND", _F, 2.0, -1.0, 20.0, "s", "Auto-disarm delay after landing (<=0 off)"),
    ParamSpec("COM_DISARM_PRFLT", _F, 10.0, -1.0, 20.0, "s", "Auto-disarm if no take-off (<=0 off)"),
    ParamSpec("COM_ARM_WO_GPS", _I, 1, 0, 2, "", "Allow arming without GPS (1: yes)"),
    # PX4's firmware default is 3; PX4 SITL sets 1 (MAVLink manual control only: QGroundControl's
    # virtual joystick, MAVSDK's ManualControl), which is what this vehicle has.
    ParamSpec(
        "COM_RC_IN_MODE", _I, 1, 0, 4, "", "Manual control: 0 RC, 1 MAVLink, 2/3 RC or MAVLink, 4 disabled"
    ),
    ParamSpec("COM_RC_LOSS_T", _F, 0.5, 0.0, 35.0, "s", "Manual control loss time-out"),
    ParamSpec(
        "COM_RCL_EXCEPT", _I, 0, 0, 31, "", "Manual-control loss ignored in: 1 mission, 2 hold, 4 offboard"
    ),
    ParamSpec(
        "COM_FAIL_ACT_T", _F, 5.0, 0.0, 25.0, "s", "Hold before a failsafe action (manual-control loss)"
    ),
    ParamSpec("COM_LOW_BAT_ACT", _I, 0, 0, 3, "", "Low-battery action: 0 warn, 2 land, 3 return then land"),
    ParamSpec("BAT_LOW_THR", _F, 0.15, 0.12, 0.5, "", "Low battery level (fraction)"),
    ParamSpec("BAT_CRIT_THR", _F, 0.07, 0.05, 0.25, "", "Critical battery level (fraction)"),
    ParamSpec("BAT_EMERGEN_THR", _F, 0.05, 0.03, 0.1, "", "Emergency battery level (fraction)"),
    ParamSpec("GF_ACTION", _I, 2, 0, 5, "", "Geofence action: 0 none, 1 warn, 2 hold, 3 return, 5 land"),
    ParamSpec("GF_MAX_HOR_DIST", _F, 0.0, 0.0, 10000.0, "m", "Max horizontal distance from home (0 off)"),
    ParamSpec("GF_MAX_VER_DIST", _F, 0.0, 0.0, 10000.0, "m", "Max height above home (0 off)"),
    ParamSpec("RTL_RETURN_ALT", _F, 30.0, 0.0, 150.0, "m", "Return altitude above home"),
    ParamSpec("RTL_DESCEND_ALT", _F, 10.0, 2.0, 100.0, "m", "Altitude of the descent phase of return"),
    ParamSpec("RTL_LAND_DELAY", _F, 0.0, -1.0, 300.0, "s", "Hover time over home before landing"),
    ParamSpec("MPC_XY_CRUISE", _F, 5.0, 3.0, 20.0, "m/s", "Cruise speed of auto modes"),
    ParamSpec("MPC_XY_VEL_MAX", _F, 12.0, 0.0, 20.0, "m/s", "Maximum horizontal speed"),
    ParamSpec("MPC_Z_VEL_MAX_UP", _F, 3.0, 0.5, 8.0, "m/s", "Maximum climb rate"),
    ParamSpec("MPC_Z_VEL_MAX_DN", _F, 1.5, 0.5, 4.0, "m/s", "Maximum descent rate"),
    ParamSpec("MPC_TILTMAX_AIR", _F, 45.0, 20.0, 89.0, "deg", "Maximum tilt in air"),
    ParamSpec("MPC_ACC_HOR_MAX", _F, 5.0, 2.0, 15.0, "m/s^2", "Maximum horizontal acceleration"),
    ParamSpec("MPC_LAND_SPEED", _F, 0.7, 0.6, 4.0, "m/s", "Landing descent rate"),
    ParamSpec("MPC_LAND_ALT1", _F, 10.0, 0.0, 122.0, "m", "Altitude to start slowing for landing"),
    ParamSpec("MPC_LAND_ALT2", _F, 5.0, 0.0, 122.0, "m", "Altitude to reach MPC_LAND_SPEED"),
    ParamSpec("MPC_TKO_SPEED", _F, 1.5, 1.0, 5.0, "m/s", "Take-off climb rate"),
    ParamSpec("MPC_YAWRAUTO_MAX", _F, 45.0, 5.0, 360.0, "deg/s", "Maximum yaw rate in auto modes"),
    ParamSpec(
        "MPC_YAW_MODE",
        _I,
        0,
        0,
        4,
        "",
        "Auto heading: 0 to waypoint, 1 to home, 2 away from home, 3 along track",
    ),
    ParamSpec("MPC_ACC_UP_MAX", _F, 4.0, 1.0, 15.0, "m/s^2", "Maximum upwards acceleration"),
    ParamSpec("MPC_ACC_DOWN_MAX", _F, 3.0, 1.0, 15.0, "m/s^2", "Maximum downwards acceleration"),
    # Manual control (Position, Altitude, Stabilized modes), PX4's defaults.
    ParamSpec("MPC_POS_MODE", _I, 4, 0, 4, "", "Position-mode stick input (4: acceleration based)"),
    ParamSpec("MPC_VEL_MANUAL", _F, 10.0, 3.0, 20.0, "m/s", "Maximum horizontal speed in Position mode"),
    ParamSpec("MPC_ACC_HOR", _F, 3.0, 2.0, 15.0, "m/s^2", "Horizontal acceleration in Position mode"),
    ParamSpec("MPC_MAN_TILT_MAX", _F, 35.0, 0.0, 90.0, "deg", "Maximum tilt in Altitude/Stabilized"),
    ParamSpec("MPC_MAN_Y_MAX", _F, 150.0, 0.0, 400.0, "deg/s", "Maximum yaw rate from the yaw stick"),
    ParamSpec("MPC_HOLD_DZ", _F, 0.1, 0.0, 1.0, "", "Stick dead zone of Position/Altitude"),
    ParamSpec("MPC_XY_MAN_EXPO", _F, 0.6, 0.0, 1.0, "", "Roll/pitch stick expo in Position mode"),
    ParamSpec("MPC_Z_MAN_EXPO", _F, 0.6, 0.0, 1.0, "", "Throttle stick expo in Position/Altitude"),
    ParamSpec("MPC_YAW_EXPO", _F, 0.6, 0.0, 1.0, "", "Yaw stick expo"),
    ParamSpec("MPC_THR_HOVER", _F, 0.5, 0.1, 0.8, "", "Hover thrust (Stabilized: mid stick)"),
    ParamSpec("MPC_MANTHR_MIN", _F, 0.08, 0.0, 1.0, "", "Minimum thrust in Stabilized"),
    ParamSpec("MPC_THR_MAX", _F, 1.0, 0.0, 1.0, "", "Maximum collective thrust"),
    ParamSpec("MC_ROLLRATE_MAX", _F, 220.0, 0.0, 1800.0, "deg/s", "Maximum roll rate"),
    ParamSpec("MC_PITCHRATE_MAX", _F, 220.0, 0.0, 1800.0, "deg/s", "Maximum pitch rate"),
    ParamSpec("MC_YAWRATE_MAX", _F, 200.0, 0.0, 1800.0, "deg/s", "Maximum yaw rate"),
    # Orbit (MAV_CMD_DO_ORBIT).
    ParamSpec("MC_ORBIT_RAD_MAX", _F, 1000.0, 1.0, 10000.0, "m", "Maximum orbit radius"),
    ParamSpec(
        "MC_ORBIT_YAW_MOD", _I, 0, 0, 4, "", "Orbit heading: 0 to centre, 1 initial, 2 free, 3 tangent"
    ),
    # Follow target (MAVSDK's FollowMe sets these).
    ParamSpec("FLW_TGT_HT", _F, 8.0, 8.0, 1000.0, "m", "Follow height above the target (or home)"),
    ParamSpec("FLW_TGT_DST", _F, 8.0, 1.0, 1000.0, "m", "Follow distance to the target"),
    ParamSpec(
        "FLW_TGT_FA", _F, 180.0, -180.0, 180.0, "deg", "Follow angle: 0 in front, 90 right, 180 behind"
    ),
    ParamSpec(
        "FLW_TGT_ALT_M", _I, 0, 0, 2, "", "Follow altitude: 0 home + height, 1 terrain, 2 target + height"
    ),
    ParamSpec("FLW_TGT_MAX_VEL", _F, 5.0, 0.0, 20.0, "m/s", "Maximum tangential speed around the target"),
    ParamSpec("FLW_TGT_RS", _F, 0.1, 0.0, 1.0, "", "Target filter: lower is more responsive"),
    # Failure injection (MAV_CMD_INJECT_FAILURE) is refused unless this is 1.
    ParamSpec("SYS_FAILURE_EN", _I, 0, 0, 1, "", "Enable failure injection"),
    ParamSpec("EKF2_NOAID_TOUT", _I, 5_000_000, 500_000, 10_000_000, "us", "Dead reckoning after GNSS loss"),
    ParamSpec("MAV_SYS_ID", _I, 1, 1, 250, "", "MAVLink system id"),
    ParamSpec("MAV_TYPE", _I, 2, 0, 22, "", "MAVLink airframe type (2 quadrotor)"),
    ParamSpec("SYS_AUTOSTART", _I, 4001, 0, 9999999, "", "Airframe (4001: generic quadcopter x500)"),
    ParamSpec("SYS_HITL", _I, 0, -1, 2, "", "Hardware-in-the-loop (0 off)"),
    ParamSpec("SENS_EN_GPSSIM", _I, 1, 0, 1, "", "Simulated GPS enabled"),
    ParamSpec("EKF2_GPS_CTRL", _I, 7, 0, 15, "", "GNSS aiding mask (0: GPS-denied)"),
    ParamSpec("EKF2_OF_CTRL", _I, 1, 0, 1, "", "Optical-flow aiding"),
    ParamSpec("CAL_ACC0_ID", _I, 1310988, 0, 2**31 - 1, "", "Accelerometer 0 calibration id"),
    ParamSpec("CAL_GYRO0_ID", _I, 1310988, 0, 2**31 - 1, "", "Gyroscope 0 calibration id"),
    ParamSpec("CAL_MAG0_ID", _I, 197388, 0, 2**31 - 1, "", "Magnetometer 0 calibration id"),
    # Written by the gyro and level calibrations (MAV_CMD_PREFLIGHT_CALIBRATION).
    ParamSpec("CAL_GYRO0_XOFF", _F, 0.0, -1.0, 1.0, "rad/s", "Gyroscope 0 X offset"),
    ParamSpec("CAL_GYRO0_YOFF", _F, 0.0, -1.0, 1.0, "rad/s", "Gyroscope 0 Y offset"),
    ParamSpec("CAL_GYRO0_ZOFF", _F, 0.0, -1.0, 1.0, "rad/s", "Gyroscope 0 Z offset"),
    ParamSpec("SENS_BOARD_X_OFF", _F, 0.0, -90.0, 90.0, "deg", "Board roll offset (level calibration)"),
    ParamSpec("SENS_BOARD_Y_OFF", _F, 0.0, -90.0, 90.0, "deg", "Board pitch offset (level calibration)"),
    ParamSpec("SENS_BOARD_ROT", _I, 0, -1, 45, "", "Board rotation"),
    # Read by QGroundControl's set-up pages (values of PX4 SITL; listed, not acted on here).
    ParamSpec("SYS_AUTOCONFIG", _I, 0, 0, 2, "", "Reset parameters on next boot"),
    ParamSpec("MAV_COMP_ID", _I, 1, 1, 250, "", "MAVLink component id"),
    ParamSpec("MAV_PROTO_VER", _I, 2, 0, 2, "", "MAVLink protocol version (SITL: 2)"),
    ParamSpec("SDLOG_MODE", _I, 1, -1, 4, "", "Logging: 1 from boot until disarm (SITL)"),
    ParamSpec("SDLOG_PROFILE", _I, 1, 0, 4095, "", "Logged topics: 1 default"),
    ParamSpec("COM_FLTMODE1", _I, -1, -1, 13, "", "Flight mode slot 1 (-1 unassigned)"),
    ParamSpec("RC_MAP_FLTMODE", _I, 0, 0, 18, "", "Flight mode switch channel (0 none)"),
    ParamSpec("BAT1_N_CELLS", _I, 4, 1, 14, "", "Battery cells (x500: 4S)"),
    ParamSpec("BAT1_V_CHARGED", _F, 4.05, 0.0, 5.0, "V", "Battery full cell voltage"),
    ParamSpec("BAT1_V_EMPTY", _F, 3.6, 0.0, 5.0, "V", "Battery empty cell voltage"),
    ParamSpec("CBRK_SUPPLY_CHK", _I, 894281, 0, 894281, "", "Power supply check breaker (SITL: off)"),
)

_SPEC_BY_NAME = {spec.name: spec for spec in PARAM_SPECS}


def param_spec(name: str) -> ParamSpec:
    """The spec of ``name``; :class:`ConfigError` naming close valid names otherwise."""
    try:
        return _SPEC_BY_NAME[name]
    except KeyError:
        prefix = name.split("_", 1)[0]
        near = [n for n in _SPEC_BY_NAME if n.startswith(prefix)] or sorted(_SPEC_BY_NAME)[:8]
        raise ConfigError(f"unknown PX4 parameter {name!r}; known ones include {near}") from None


def encode_param_value(value: float, param_type: ParamType) -> float:
    """The float that goes in PARAM_VALUE/PARAM_SET ``param_value`` (INT32 bytewise, as PX4)."""
    if param_type is ParamType.INT32:
        return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])
    return float(value)


def decode_param_value(wire_value: float, param_type: ParamType) -> float:
    """Inverse of :func:`encode_param_value`: the parameter's value from the wire float."""
    if param_type is ParamType.INT32:
        return float(struct.unpack("<i", struct.pack("<f", wire_value))[0])
    return float(wire_value)


class ParamStore:
    """Thread-safe current values of all parameters, in :data:`PARAM_SPECS` order.

    ``overrides`` replaces defaults at construction (validated like a ``set``).
    """

    def __init__(self, overrides: dict[str, float] | None = None) -> None:
        self._lock = threading.Lock()
        self._values: dict[str, float] = {spec.name: float(spec.default) for spec in PARAM_SPECS}
        for name, value in (overrides or {}).items():
            self.set(name, value)

    def __len__(self) -> int:
        return len(PARAM_SPECS)

    def __iter__(self) -> Iterator[tuple[int, ParamSpec, float]]:
        """(index, spec, value) for every parameter, a consistent snapshot."""
        with self._lock:
            values = dict(self._values)
        for index, spec in enumerate(PARAM_SPECS):
            yield index, spec, values[spec.name]

    def get(self, name: str) -> float:
        param_spec(name)
        with self._lock:
            return self._values[name]

    def get_int(self, name: str) -> int:
        return int(self.get(name))

    def index_of(self, name: str) -> int:
        param_spec(name)
        return next(i for i, spec in enumerate(PARAM_SPECS) if spec.name == name)

    def spec_at(self, index: int) -> ParamSpec:
        if not 0 <= index < len(PARAM_SPECS):
            raise ConfigError(f"parameter index {index} out of range 0..{len(PARAM_SPECS) - 1}")
        return PARAM_SPECS[index]

    def set(self, name: str, value: float) -> float:
        """Set ``name`` to ``value`` (rounded for INT32); raises :class:`ConfigError` out of range.

        Returns the value stored.
        """
        spec = param_spec(name)
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"parameter {name} must be finite, got {value!r}")
        if spec.type is ParamType.INT32:
            value = float(round(value))
        if not spec.min <= value <= spec.max:
            raise ConfigError(
                f"parameter {name}={value:g} out of range [{spec.min:g}, {spec.max:g}] {spec.unit}".rstrip()
            )
        with self._lock:
            self._values[name] = value
        return value


__all__ = [
    "PARAM_SPECS",
    "ParamSpec",
    "ParamStore",
    "ParamType",
    "decode_param_value",
    "encode_param_value",
    "param_spec",
]
