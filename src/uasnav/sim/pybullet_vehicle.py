"""The PyBullet adapter of the quadrotor: rigid body, ground contact, one physics tick at a time.

PyBullet integrates the rigid body (gravity, contacts); everything else — rotor thrust and
torque, motor lag, drag, wind, battery, the cascaded controller — is computed here from the
pure functions of :mod:`uasnav.sim.dynamics` and :mod:`uasnav.sim.control`. Per tick the
adapter makes six PyBullet calls: read pose, read velocity, apply the summed body force and the
summed body torque once (``LINK_FRAME``), step, read contacts. Every call passes
``physicsClientId``, so several simulations can live in one process.

The battery's terminal voltage caps the rotor speed (``max_rotor_speed_rad_s`` of the airframe at
full charge, proportionally less as the pack sags), so a depleted pack loses thrust margin.

The body has no visual shape (the downward camera sits at its centre and must not see it) and a
box collision shape around frame and legs. Its reported position is the centre of mass, which
rests ``airframe.rest_height_m`` above flat ground when landed.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pybullet as p

from uasnav.errors import SimError
from uasnav.sim.airframe import STANDARD_GRAVITY_M_S2, X500, Airframe, airframe_preset
from uasnav.sim.control import CascadedController, ControlGains
from uasnav.sim.dynamics import (
    Mat3,
    Quat,
    Vec3,
    Vec4,
    body_drag_flu_n,
    motor_lag_factor,
    motor_lag_step,
    quad_geometry,
    rotate_transposed,
    rotation_matrix_from_quat,
    rotor_shaft_power_w,
    tilt_from_rotation_matrix,
    wrench_from_thrusts,
    yaw_from_rotation_matrix,
)
from uasnav.sim.environment import Battery, BatteryParams, WindModel, WindParams
from uasnav.sim.pybullet_scene import invisible_visual_shape
from uasnav.sim.state import ControlLimits, TrajectorySetpoint, VehicleState

logger = logging.getLogger(__name__)

CONTACT_DISTANCE_M = 0.002  # closer than this to another body counts as touching it
_ZERO4: Vec4 = (0.0, 0.0, 0.0, 0.0)
_ORIGIN: Vec3 = (0.0, 0.0, 0.0)


def _seed_sequence(seed: int | np.random.SeedSequence | None) -> np.random.SeedSequence:
    return seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)


def _finite_vec3(value: Vec3, name: str) -> Vec3:
    if len(value) != 3 or not all(math.isfinite(v) for v in value):
        raise SimError(f"{name} must be 3 finite metres (ENU), got {value!r}")
    return (float(value[0]), float(value[1]), float(value[2]))


def add_ground_plane(client_id: int, *, lateral_friction: float = 0.8) -> int:
    """Add an infinite collision plane at z = 0 (normal +z, invisible); its body id.

    The visual ground (the textured world mosaic) has no collision shape; this plane is what
    the vehicle lands on. It gets an invisible visual shape rather than none: both renderers
    draw the collision shape of a body without one (see ``invisible_visual_shape``).
    """
    shape = p.createCollisionShape(p.GEOM_PLANE, planeNormal=[0.0, 0.0, 1.0], physicsClientId=client_id)
    if shape < 0:
        raise SimError(f"PyBullet client {client_id} could not create the ground plane (is it connected?)")
    body = p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=shape,
        baseVisualShapeIndex=invisible_visual_shape(client_id),
        basePosition=[0.0, 0.0, 0.0],
        physicsClientId=client_id,
    )
    p.changeDynamics(body, -1, lateralFriction=lateral_friction, restitution=0.0, physicsClientId=client_id)
    return body


class PyBulletQuadrotor:
    """A quadrotor body in a PyBullet client, with its controller, wind and battery.

    ``step(setpoint, armed=...)`` advances the physics one tick (``1 / physics_rate_hz``) and
    returns the true state; disarmed, the motors are commanded to stop (the rotors spin down
    with the motor lag). The vehicle sets the client's gravity and time step; a client holds
    one vehicle.
    """

    def __init__(
        self,
        client_id: int,
        airframe: Airframe | str = X500,
        *,
        physics_rate_hz: float = 240.0,
        position_rate_hz: float | None = None,
        limits: ControlLimits | None = None,
        gains: ControlGains | None = None,
        wind: WindParams | None = None,
        battery: BatteryParams | None = None,
        seed: int | np.random.SeedSequence | None = 0,
        initial_position_enu_m: Vec3 = (0.0, 0.0, 0.0),
        initial_yaw_enu_rad: float = 0.0,
    ) -> None:
        self.airframe = airframe_preset(airframe) if isinstance(airframe, str) else airframe
        self.client_id = int(client_id)
        if not p.isConnected(physicsClientId=self.client_id):
            raise SimError(
                f"PyBullet client {client_id} is not connected; connect it before adding the vehicle"
            )
        self.controller = CascadedController(
            self.airframe,
            physics_rate_hz=physics_rate_hz,
            position_rate_hz=position_rate_hz,
            limits=limits,
            gains=gains,
        )
        self.physics_rate_hz = float(physics_rate_hz)
        self.dt_s = 1.0 / self.physics_rate_hz
        self._battery_every = self.controller.position_every
        self.wind_params = wind if wind is not None else WindParams()
        self.battery = Battery(battery if battery is not None else self.airframe.battery)
        # Converted once, so that seed=None (fresh entropy) still replays on every reset().
        self._root_seed = _seed_sequence(seed)
        self._geometry = quad_geometry(self.airframe)
        self._lag = motor_lag_factor(self.airframe.motor_time_constant_s, self.dt_s)
        self._initial_position = _finite_vec3(initial_position_enu_m, "initial_position_enu_m")
        if not math.isfinite(initial_yaw_enu_rad):
            raise SimError(f"initial_yaw_enu_rad must be finite, got {initial_yaw_enu_rad!r}")
        self._initial_yaw = float(initial_yaw_enu_rad)

        cid = self.client_id
        p.setGravity(0.0, 0.0, -STANDARD_GRAVITY_M_S2, physicsClientId=cid)
        p.setPhysicsEngineParameter(
            fixedTimeStep=self.dt_s, numSubSteps=0, deterministicOverlappingPairs=1, physicsClientId=cid
        )
        a = self.airframe
        shape = p.createCollisionShape(
            p.GEOM_BOX, halfExtents=list(a.collision_half_extents_m), physicsClientId=cid
        )
        self.body_id = p.createMultiBody(
            baseMass=a.mass_kg,
            baseCollisionShapeIndex=shape,
            # Invisible, not absent: a body with no visual shape has its collision box drawn.
            baseVisualShapeIndex=invisible_visual_shape(cid),
            basePosition=[0.0, 0.0, a.rest_height_m],
            physicsClientId=cid,
        )
        # PyBullet damps velocities by default (0.04); drag is modelled here instead.
        p.changeDynamics(
            self.body_id,
            -1,
            linearDamping=0.0,
            angularDamping=0.0,
            localInertiaDiagonal=list(a.inertia_kg_m2),
            lateralFriction=0.8,
            restitution=0.0,
            physicsClientId=cid,
        )
        self.reset()

    # --- lifecycle ---------------------------------------------------------------------------

    def reset(
        self,
        initial_position_enu_m: Vec3 | None = None,
        initial_yaw_enu_rad: float | None = None,
        *,
        seed: int | np.random.SeedSequence | None = None,
        attitude_wxyz: Quat | None = None,
    ) -> VehicleState:
        """Put the vehicle at rest (motors stopped, battery full, wind reseeded); its state.

        A position below the rest height is raised to it (``z = 0`` means landed).
        ``attitude_wxyz`` (ENU <- FLU, this reset only) replaces the level, yawed start, e.g.
        to test recovery from an upset.
        """
        if initial_position_enu_m is not None:
            self._initial_position = _finite_vec3(initial_position_enu_m, "initial_position_enu_m")
        if initial_yaw_enu_rad is not None:
            if not math.isfinite(initial_yaw_enu_rad):
                raise SimError(f"initial_yaw_enu_rad must be finite, got {initial_yaw_enu_rad!r}")
            self._initial_yaw = float(initial_yaw_enu_rad)
        if seed is not None:
            self._root_seed = _seed_sequence(seed)
        self._wind_changes = 0
        self.failed_motors: frozenset[int] = frozenset()  # failure injection: these motors get no command
        self.wind = self._make_wind()
        self.battery.reset()
        self._update_rotor_ceiling(self.battery.voltage_v)
        x, y, z = self._initial_position
        z = max(z, self.airframe.rest_height_m)
        yaw = self._initial_yaw
        quat_xyzw = (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
        if attitude_wxyz is not None:
            qw, qx, qy, qz = attitude_wxyz
            norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            if not (math.isfinite(norm) and norm > 1e-9):
                raise SimError(f"attitude_wxyz must be a finite, non-zero quaternion, got {attitude_wxyz!r}")
            quat_xyzw = (qx / norm, qy / norm, qz / norm, qw / norm)  # PyBullet order
            yaw = yaw_from_rotation_matrix(
                rotation_matrix_from_quat(qw / norm, qx / norm, qy / norm, qz / norm)
            )
        cid = self.client_id
        p.resetBasePositionAndOrientation(self.body_id, [x, y, z], quat_xyzw, physicsClientId=cid)
        p.resetBaseVelocity(self.body_id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=cid)
        self.controller.reset(yaw)
        self.time_s = 0.0
        self.tick = 0
        self.motor_speeds_rad_s: Vec4 = _ZERO4
        self.thrust_n = 0.0
        self.torque_flu_n_m: Vec3 = _ORIGIN
        self.drag_flu_n: Vec3 = _ORIGIN
        self.wind_enu_m_s: Vec3 = self.wind.velocity_enu_m_s
        self._was_armed = False
        self._velocity: Vec3 = _ORIGIN
        self._rate_b: Vec3 = _ORIGIN
        self._acceleration: Vec3 = _ORIGIN
        self._angular_accel_b: Vec3 = _ORIGIN
        # Contacts are only known after a collision pass; run one so on_ground is right at t = 0.
        p.performCollisionDetection(physicsClientId=cid)
        self._read_state(first=True)
        return self.state

    def _update_rotor_ceiling(self, voltage_v: float) -> None:
        # The airframe's maximum rotor speed holds at the full-charge voltage; the top speed of a
        # motor scales with its supply voltage (back-EMF), so a sagging pack lowers the ceiling.
        self.max_rotor_speed_rad_s = self.airframe.max_rotor_speed_rad_s * min(
            1.0, voltage_v / self.battery.params.full_voltage_v
        )
        self.controller.set_max_rotor_speed(self.max_rotor_speed_rad_s)

    def _make_wind(self) -> WindModel:
        # Child k built explicitly (not spawn(), which advances the parent) so every reset with
        # the same seed replays the same gusts, and each set_wind() gets fresh, reproducible ones.
        root = self._root_seed
        child = np.random.SeedSequence(root.entropy, spawn_key=(*root.spawn_key, self._wind_changes))
        return WindModel(self.wind_params, self.dt_s, np.random.default_rng(child))

    def set_wind(self, wind: WindParams) -> None:
        """Change the wind from the next tick on (gusts from a new, seeded stream)."""
        self.wind_params = wind
        self._wind_changes += 1
        self.wind = self._make_wind()
        self.wind_enu_m_s = self.wind.velocity_enu_m_s

    def set_limits(self, limits: ControlLimits) -> None:
        """Change the controller's PX4-like limits (validated) from the next tick on."""
        self.controller.set_limits(limits)

    @property
    def limits(self) -> ControlLimits:
        return self.controller.limits

    # --- the tick ----------------------------------------------------------------------------

    def step(self, setpoint: TrajectorySetpoint | None, *, armed: bool) -> VehicleState:
        """Advance one physics tick; the state at its end."""
        self._tick(setpoint, armed)
        return self.state

    def advance(
        self,
        setpoint: TrajectorySetpoint | None,
        *,
        armed: bool,
        ticks: int,
        tick_states: list[VehicleState] | None = None,
    ) -> VehicleState:
        """``ticks`` physics ticks with the same setpoint; the state at the end (lockstep use).

        ``tick_states``, when given, receives the state after every tick (the last one is the
        state returned): what the logs and the sensor streams faster than the control rate sample.
        """
        if ticks < 1:
            raise SimError(f"ticks must be >= 1, got {ticks!r}")
        # The state after a tick is the controller's input for the next: built once, shared.
        keep = tick_states is not None
        state = self.state if armed else None
        for _ in range(ticks):
            self._tick(setpoint, armed, state)
            state = self.state if armed or keep else None
            if tick_states is not None and state is not None:
                tick_states.append(state)
        return state if state is not None else self.state

    def step_motor_commands(self, rotor_speeds_rad_s: Vec4) -> VehicleState:
        """One tick with the rotor speeds commanded directly (controller bypassed; actuator tests).

        Commands are clamped to ``[0, max_rotor_speed_rad_s]`` (the airframe's, lowered by battery
        sag) and pass through the motor lag.
        """
        w_max = self.max_rotor_speed_rad_s
        if len(rotor_speeds_rad_s) != 4 or not all(math.isfinite(w) for w in rotor_speeds_rad_s):
            raise SimError(f"rotor_speeds_rad_s must be 4 finite values, got {rotor_speeds_rad_s!r}")
        c0, c1, c2, c3 = (min(w_max, max(0.0, float(w))) for w in rotor_speeds_rad_s)
        if self._was_armed:
            self.controller.reset(yaw_from_rotation_matrix(self._r))
            self._was_armed = False
        self._physics((c0, c1, c2, c3))
        return self.state

    def _tick(
        self, setpoint: TrajectorySetpoint | None, armed: bool, state: VehicleState | None = None
    ) -> None:
        """One physics tick; ``state``: the state now when the caller has it (else built here)."""
        if armed:
            command = self.controller.update(setpoint, state if state is not None else self.state)
            self._was_armed = True
        else:
            if self._was_armed:
                self.controller.reset(yaw_from_rotation_matrix(self._r))
                self._was_armed = False
            command = _ZERO4
        self._physics(command)

    def _physics(self, command: Vec4) -> None:
        a = self.airframe
        r = self._r
        failed = self.failed_motors
        if failed:
            c0, c1, c2, c3 = (0.0 if i in failed else c for i, c in enumerate(command))
            command = (c0, c1, c2, c3)
        w_max = self.max_rotor_speed_rad_s
        if command[0] > w_max or command[1] > w_max or command[2] > w_max or command[3] > w_max:
            command = (
                min(command[0], w_max),
                min(command[1], w_max),
                min(command[2], w_max),
                min(command[3], w_max),
            )
        w = motor_lag_step(self.motor_speeds_rad_s, command, self._lag)
        self.motor_speeds_rad_s = w
        k = a.k_thrust_n_per_rad2_s2
        thrust, tx, ty, tz = wrench_from_thrusts(
            self._geometry, (k * w[0] * w[0], k * w[1] * w[1], k * w[2] * w[2], k * w[3] * w[3])
        )
        wind = self.wind.step()
        self.wind_enu_m_s = wind
        v = self._velocity
        air_b = rotate_transposed(r, (v[0] - wind[0], v[1] - wind[1], v[2] - wind[2]))
        drag = body_drag_flu_n(air_b, a.drag_linear_n_s_per_m, a.drag_quadratic_n_s2_per_m2)
        self.thrust_n = thrust
        self.torque_flu_n_m = (tx, ty, tz)
        self.drag_flu_n = drag
        cid, body = self.client_id, self.body_id
        p.applyExternalForce(
            body, -1, (drag[0], drag[1], thrust + drag[2]), _ORIGIN, p.LINK_FRAME, physicsClientId=cid
        )
        p.applyExternalTorque(body, -1, (tx, ty, tz), p.LINK_FRAME, physicsClientId=cid)
        p.stepSimulation(physicsClientId=cid)
        self.tick += 1
        self.time_s = self.tick * self.dt_s
        if self.tick % self._battery_every == 0:
            voltage = self.battery.update(
                rotor_shaft_power_w(a.k_torque_n_m_per_rad2_s2, w), self.dt_s * self._battery_every
            )
            self._update_rotor_ceiling(voltage)
        self._read_state()

    def _read_state(self, *, first: bool = False) -> None:
        cid, body = self.client_id, self.body_id
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
        vel, ang_world = p.getBaseVelocity(body, physicsClientId=cid)
        qx, qy, qz, qw = orn  # PyBullet orders quaternions (x, y, z, w)
        r = rotation_matrix_from_quat(qw, qx, qy, qz)
        rate_b = rotate_transposed(r, ang_world)
        if not first:
            inv_dt = self.physics_rate_hz
            v0, w0 = self._velocity, self._rate_b
            self._acceleration = (
                (vel[0] - v0[0]) * inv_dt,
                (vel[1] - v0[1]) * inv_dt,
                (vel[2] - v0[2]) * inv_dt,
            )
            self._angular_accel_b = (
                (rate_b[0] - w0[0]) * inv_dt,
                (rate_b[1] - w0[1]) * inv_dt,
                (rate_b[2] - w0[2]) * inv_dt,
            )
        self._position: Vec3 = pos
        self._velocity = vel
        self._quat_wxyz = (qw, qx, qy, qz)
        self._r: Mat3 = r
        self._rate_b = rate_b
        # PyBullet also reports points a few mm apart (within its contact margin): only count
        # touching ones (field 8 is the signed contact distance, m).
        on_ground = False
        for point in p.getContactPoints(bodyA=body, physicsClientId=cid):
            if point[8] <= CONTACT_DISTANCE_M:
                on_ground = True
                break
        self._on_ground = on_ground

    # --- read-out ----------------------------------------------------------------------------

    @property
    def state(self) -> VehicleState:
        """The true state now (built on demand)."""
        return VehicleState(
            time_s=self.time_s,
            position_enu_m=self._position,
            velocity_enu_m_s=self._velocity,
            quat_enu_flu_wxyz=self._quat_wxyz,
            angular_velocity_flu_rad_s=self._rate_b,
            acceleration_enu_m_s2=self._acceleration,
            motor_speeds_rad_s=self.motor_speeds_rad_s,
            on_ground=self._on_ground,
            battery_voltage_v=self.battery.voltage_v,
            battery_remaining=self.battery.charge_fraction,
            battery_current_a=self.battery.current_a,
            angular_acceleration_flu_rad_s2=self._angular_accel_b,
        )

    @property
    def on_ground(self) -> bool:
        return self._on_ground

    @property
    def tilt_rad(self) -> float:
        """Angle between body z and world z now."""
        return tilt_from_rotation_matrix(self._r)

    @property
    def yaw_enu_rad(self) -> float:
        return yaw_from_rotation_matrix(self._r)

    def remove(self) -> None:
        """Remove the body from its client (the client stays connected)."""
        if p.isConnected(physicsClientId=self.client_id):
            p.removeBody(self.body_id, physicsClientId=self.client_id)


__all__ = ["PyBulletQuadrotor", "add_ground_plane"]
