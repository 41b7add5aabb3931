"""Quadrotor airframe presets: mass, geometry, inertia, rotor and drag constants, battery.

Two presets, as frozen records with units in every name:

* ``x500`` — the class of PX4's default SITL airframe (Holybro X500 as modelled in PX4's
  Gazebo ``x500`` model: 2.0 kg, motors at (+-0.174, +-0.174) m, ``motorConstant``
  8.54858e-06 N/(rad/s)^2, ``momentConstant`` 0.016 m, 1000 rad/s maximum rotor speed).
* ``cf2x`` — a 27 g Crazyflie 2.x, with the public constants of gym-pybullet-drones'
  ``cf2x.urdf`` (kf 3.16e-10 N/rpm^2, km 7.94e-12 N m/rpm^2, arm 0.0397 m, thrust-to-weight
  2.25), converted from rpm to rad/s.

Motor order and spin directions (PX4 "Quadrotor X" numbering, shifted to start at 0; body FLU
frame, x forward, y left, z up; spin seen from above):

====  ============  =======  ===================
idx   position      spin     reaction torque (z)
====  ============  =======  ===================
0     front right   CCW      negative (CW)
1     rear left     CCW      negative (CW)
2     front left    CW       positive (CCW)
3     rear right    CW       positive (CCW)
====  ============  =======  ===================

A rotor spinning CCW pushes the air CCW and the body CW (Newton's third law), so speeding up
the CCW pair yaws the body clockwise seen from above: the ENU yaw decreases, the compass
heading (NED yaw) increases — PX4's positive yaw command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from uasnav.errors import ConfigError
from uasnav.sim.environment import BatteryParams

STANDARD_GRAVITY_M_S2 = 9.80665
"""Gravity used by the physics (PyBullet) and by the controller's hover thrust alike."""

# Spin direction of motors 0..3 seen from above: +1 counter-clockwise, -1 clockwise.
MOTOR_SPIN_CCW: tuple[int, int, int, int] = (1, 1, -1, -1)
# Unit direction (x forward, y left) of each motor arm in the body FLU frame, quad X at 45 deg.
_D = math.sqrt(0.5)
MOTOR_ARM_DIRECTIONS_FLU: tuple[tuple[float, float], ...] = ((_D, -_D), (-_D, _D), (_D, _D), (-_D, -_D))


@dataclass(frozen=True)
class Airframe:
    """Physical constants of a quad-X multirotor (validated at construction).

    ``k_thrust`` and ``k_torque`` relate a rotor speed ``w`` (rad/s) to its thrust ``k_thrust w^2``
    (N) and to the aerodynamic reaction torque ``k_torque w^2`` (N m). Drag acts on the body's
    air velocity ``v`` (body FLU, m/s), per axis: ``-(linear v + quadratic |v| v)``.
    """

    name: str
    mass_kg: float
    arm_length_m: float  # centre to motor axis
    inertia_xx_kg_m2: float
    inertia_yy_kg_m2: float
    inertia_zz_kg_m2: float
    k_thrust_n_per_rad2_s2: float
    k_torque_n_m_per_rad2_s2: float
    max_rotor_speed_rad_s: float
    idle_rotor_speed_rad_s: float  # armed, no thrust demanded (PX4's idle spin)
    motor_time_constant_s: float
    drag_linear_n_s_per_m: tuple[float, float, float]  # body x, y, z
    drag_quadratic_n_s2_per_m2: tuple[float, float, float]  # body x, y, z
    collision_half_extents_m: tuple[float, float, float]  # box around the frame and legs
    battery: BatteryParams = field(default_factory=BatteryParams)

    def __post_init__(self) -> None:
        positive = {
            "mass_kg": self.mass_kg,
            "arm_length_m": self.arm_length_m,
            "inertia_xx_kg_m2": self.inertia_xx_kg_m2,
            "inertia_yy_kg_m2": self.inertia_yy_kg_m2,
            "inertia_zz_kg_m2": self.inertia_zz_kg_m2,
            "k_thrust_n_per_rad2_s2": self.k_thrust_n_per_rad2_s2,
            "k_torque_n_m_per_rad2_s2": self.k_torque_n_m_per_rad2_s2,
            "max_rotor_speed_rad_s": self.max_rotor_speed_rad_s,
            "motor_time_constant_s": self.motor_time_constant_s,
        }
        for key, value in positive.items():
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"airframe {self.name!r}: {key} must be finite and > 0, got {value!r}")
        for key, vec in (
            ("drag_linear_n_s_per_m", self.drag_linear_n_s_per_m),
            ("drag_quadratic_n_s2_per_m2", self.drag_quadratic_n_s2_per_m2),
            ("collision_half_extents_m", self.collision_half_extents_m),
        ):
            if len(vec) != 3 or not all(math.isfinite(v) and v >= 0.0 for v in vec):
                raise ConfigError(f"airframe {self.name!r}: {key} must be 3 finite values >= 0, got {vec!r}")
        if min(self.collision_half_extents_m) <= 0.0:
            raise ConfigError(
                f"airframe {self.name!r}: collision_half_extents_m must be > 0, got {self.collision_half_extents_m!r}"
            )
        if not 0.0 <= self.idle_rotor_speed_rad_s < self.max_rotor_speed_rad_s:
            raise ConfigError(
                f"airframe {self.name!r}: idle_rotor_speed_rad_s must be in [0, max_rotor_speed_rad_s="
                f"{self.max_rotor_speed_rad_s}), got {self.idle_rotor_speed_rad_s!r}"
            )
        # Triangle inequality of a rigid body's principal moments.
        ixx, iyy, izz = self.inertia_xx_kg_m2, self.inertia_yy_kg_m2, self.inertia_zz_kg_m2
        if ixx + iyy < izz or iyy + izz < ixx or izz + ixx < iyy:
            raise ConfigError(
                f"airframe {self.name!r}: inertia ({ixx}, {iyy}, {izz}) kg m^2 violates the triangle "
                "inequality of principal moments; check the values"
            )
        if self.thrust_to_weight < 1.5:
            raise ConfigError(
                f"airframe {self.name!r}: thrust-to-weight {self.thrust_to_weight:.3f} is below 1.5 "
                "(too little margin to control); raise max_rotor_speed_rad_s or k_thrust_n_per_rad2_s2, "
                "or lower mass_kg"
            )

    @property
    def weight_n(self) -> float:
        return self.mass_kg * STANDARD_GRAVITY_M_S2

    @property
    def max_thrust_per_motor_n(self) -> float:
        return self.k_thrust_n_per_rad2_s2 * self.max_rotor_speed_rad_s**2

    @property
    def thrust_to_weight(self) -> float:
        return 4.0 * self.max_thrust_per_motor_n / self.weight_n

    @property
    def hover_rotor_speed_rad_s(self) -> float:
        """Rotor speed at which four motors carry the weight."""
        return math.sqrt(self.weight_n / (4.0 * self.k_thrust_n_per_rad2_s2))

    @property
    def torque_per_thrust_m(self) -> float:
        """Reaction torque per newton of thrust (k_torque / k_thrust), metres."""
        return self.k_torque_n_m_per_rad2_s2 / self.k_thrust_n_per_rad2_s2

    @property
    def inertia_kg_m2(self) -> tuple[float, float, float]:
        return (self.inertia_xx_kg_m2, self.inertia_yy_kg_m2, self.inertia_zz_kg_m2)

    @property
    def rest_height_m(self) -> float:
        """Height of the body origin (centre of mass) above flat ground when landed."""
        return self.collision_half_extents_m[2]

    def motor_positions_flu_m(self) -> tuple[tuple[float, float, float], ...]:
        """Positions of motors 0..3 in the body FLU frame (metres), in the documented order."""
        return tuple(
            (self.arm_length_m * dx, self.arm_length_m * dy, 0.0) for dx, dy in MOTOR_ARM_DIRECTIONS_FLU
        )


_RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)

X500 = Airframe(
    name="x500",
    mass_kg=2.0,
    arm_length_m=math.hypot(0.174, 0.174),
    inertia_xx_kg_m2=0.0216666,
    inertia_yy_kg_m2=0.0216666,
    inertia_zz_kg_m2=0.04,
    k_thrust_n_per_rad2_s2=8.54858e-06,
    k_torque_n_m_per_rad2_s2=8.54858e-06 * 0.016,
    max_rotor_speed_rad_s=1000.0,
    idle_rotor_speed_rad_s=100.0,
    # Between the Gazebo model's spin-up (12.5 ms) and spin-down (25 ms) constants.
    motor_time_constant_s=0.02,
    # Linear: rotor-induced (blade-flapping) drag; quadratic: 0.5 rho Cd A of the frame.
    drag_linear_n_s_per_m=(0.25, 0.25, 0.3),
    drag_quadratic_n_s2_per_m2=(0.03, 0.03, 0.06),
    collision_half_extents_m=(0.2, 0.2, 0.1),
    battery=BatteryParams(cell_count=4, capacity_ah=5.0, internal_resistance_ohm=0.025, avionics_power_w=8.0),
)

CF2X = Airframe(
    name="cf2x",
    mass_kg=0.027,
    arm_length_m=0.0397,
    inertia_xx_kg_m2=1.4e-5,
    inertia_yy_kg_m2=1.4e-5,
    inertia_zz_kg_m2=2.17e-5,
    k_thrust_n_per_rad2_s2=3.16e-10 * _RPM_PER_RAD_S**2,
    k_torque_n_m_per_rad2_s2=7.94e-12 * _RPM_PER_RAD_S**2,
    # gym-pybullet-drones' max rpm: sqrt(thrust2weight * m g / (4 kf)) with thrust2weight 2.25.
    max_rotor_speed_rad_s=math.sqrt(2.25 * 0.027 * STANDARD_GRAVITY_M_S2 / (4.0 * 3.16e-10)) / _RPM_PER_RAD_S,
    idle_rotor_speed_rad_s=200.0,
    motor_time_constant_s=0.02,
    # Rotor drag of gym-pybullet-drones (9.1785e-7 / 10.311e-7 N s/m per rad/s of summed rotor
    # speed) at hover (4 x 1516 rad/s); quadratic: 0.5 rho Cd A with A ~ 25 cm^2.
    drag_linear_n_s_per_m=(0.0056, 0.0056, 0.0063),
    drag_quadratic_n_s2_per_m2=(0.0015, 0.0015, 0.003),
    collision_half_extents_m=(0.06, 0.06, 0.0125),
    battery=BatteryParams(cell_count=1, capacity_ah=0.25, internal_resistance_ohm=0.12, avionics_power_w=0.3),
)

AIRFRAMES: dict[str, Airframe] = {X500.name: X500, CF2X.name: CF2X}


def airframe_preset(name: str) -> Airframe:
    """The named preset (``"x500"`` or ``"cf2x"``)."""
    try:
        return AIRFRAMES[name]
    except KeyError:
        raise ConfigError(f"unknown airframe {name!r}; valid names: {', '.join(sorted(AIRFRAMES))}") from None


__all__ = [
    "AIRFRAMES",
    "CF2X",
    "MOTOR_ARM_DIRECTIONS_FLU",
    "MOTOR_SPIN_CCW",
    "STANDARD_GRAVITY_M_S2",
    "X500",
    "Airframe",
    "airframe_preset",
]
