"""What the vehicle's IMU, magnetometer and barometer read, from the true state (noise-free).

The readings of PX4's ``sensor_combined`` and MAVLink's ``HIGHRES_IMU``, in the body FRD frame:

* accelerometer: the specific force ``a - g`` (at rest: 0, 0, -9.81 m/s^2);
* gyroscope: the body rates;
* magnetometer: the Earth's field rotated into the body, from a centred dipole (declination 0,
  inclination ``atan(2 tan(latitude))``, strength ``B0 sqrt(1 + 3 sin^2(latitude))``, B0 0.3 gauss):
  about 0.49 gauss, 65 degrees down at Zurich, close to the World Magnetic Model there;
* barometer: the International Standard Atmosphere at the altitude (AMSL), with its temperature.
"""

from __future__ import annotations

import math

import numpy as np

from uasnav.frames import frd_from_flu, rotation_matrix_from_quat_wxyz
from uasnav.sim.airframe import STANDARD_GRAVITY_M_S2
from uasnav.sim.state import VehicleState

Vec3 = tuple[float, float, float]
DIPOLE_EQUATOR_GAUSS = 0.30
SEA_LEVEL_PRESSURE_HPA = 1013.25
SEA_LEVEL_TEMPERATURE_K = 288.15
LAPSE_RATE_K_PER_M = 0.0065


def _body_frd(state: VehicleState, vector_enu: Vec3) -> Vec3:
    r_world_from_body = rotation_matrix_from_quat_wxyz(state.quat_enu_flu_wxyz)
    flu = r_world_from_body.T @ np.asarray(vector_enu, dtype=float)
    x, y, z = (float(v) for v in frd_from_flu(flu))
    return (x, y, z)


def specific_force_frd_m_s2(state: VehicleState) -> Vec3:
    """What an accelerometer reads (FRD, m/s^2): the acceleration minus gravity."""
    # Resting on the ground the contact solver's jitter is not what a real IMU feels: read it at rest.
    ax, ay, az = (0.0, 0.0, 0.0) if state.on_ground else state.acceleration_enu_m_s2
    return _body_frd(state, (ax, ay, az + STANDARD_GRAVITY_M_S2))


def gyro_frd_rad_s(state: VehicleState) -> Vec3:
    x, y, z = (float(v) for v in frd_from_flu(state.angular_velocity_flu_rad_s))
    return (x, y, z)


def magnetic_field_enu_gauss(latitude_deg: float) -> Vec3:
    """The dipole's field at ``latitude_deg`` (ENU, gauss): north and down in the northern hemisphere."""
    lat = math.radians(latitude_deg)
    strength = DIPOLE_EQUATOR_GAUSS * math.sqrt(1.0 + 3.0 * math.sin(lat) ** 2)
    inclination = math.atan(2.0 * math.tan(lat))
    return (0.0, strength * math.cos(inclination), -strength * math.sin(inclination))


def magnetic_field_frd_gauss(state: VehicleState, latitude_deg: float) -> Vec3:
    return _body_frd(state, magnetic_field_enu_gauss(latitude_deg))


def pressure_hpa(altitude_amsl_m: float) -> float:
    """ISA static pressure (hPa) at an altitude below 11 km."""
    ratio = 1.0 - LAPSE_RATE_K_PER_M * altitude_amsl_m / SEA_LEVEL_TEMPERATURE_K
    return SEA_LEVEL_PRESSURE_HPA * max(ratio, 1e-6) ** 5.25588


def temperature_degc(altitude_amsl_m: float) -> float:
    return SEA_LEVEL_TEMPERATURE_K - LAPSE_RATE_K_PER_M * altitude_amsl_m - 273.15


__all__ = [
    "gyro_frd_rad_s",
    "magnetic_field_enu_gauss",
    "magnetic_field_frd_gauss",
    "pressure_hpa",
    "specific_force_frd_m_s2",
    "temperature_degc",
]
