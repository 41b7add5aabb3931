"""PX4's Follow-target mode: track a moving target from ``FOLLOW_TARGET`` messages (MAVSDK's FollowMe).

MAVSDK's ``follow_me`` sets the ``FLW_TGT_*`` parameters, switches to Follow target (AUTO
sub-mode 8) and sends the target's position and velocity in ``FOLLOW_TARGET`` about once a
second. PX4 (``FlightTaskAutoFollowTarget`` with its ``TargetEstimator``) filters the target,
places the vehicle ``FLW_TGT_DST`` metres from it at the follow angle ``FLW_TGT_FA`` (0 in front
of the target's course, 90 on its right, 180 behind), turning round the target no faster than
``FLW_TGT_MAX_VEL``, at ``FLW_TGT_HT`` above home (``FLW_TGT_ALT_M`` 0), the ground (1) or the
target's altitude (2), facing the target (:func:`follow_altitude_enu_m`). It first reaches the
follow altitude, then moves horizontally. Below :data:`MINIMUM_SAFETY_HEIGHT_M` above home it
stops moving horizontally and climbs at :data:`EMERGENCY_ASCENT_SPEED_M_S` (PX4's emergency
ascent): a target reported below the ground (MAVSDK's ``follow_me_example.py`` sends 480 m
AMSL to PX4 SITL's 488 m home, with ``FLW_TGT_HT`` 8 m in mode 2) is followed about 1 m up, as
on PX4. Without a target (none yet, or none for :data:`TARGET_TIMEOUT_S`) it holds its position.

The filter here, after PX4's: each fix is carried forward by its velocity to now (the target
estimator's prediction), then a second-order filter with the fix's velocity as its rate
reference (so a target moving steadily is tracked without lag), damping
:data:`POSE_FILTER_DAMPING`, natural frequency ``0.1 / FLW_TGT_RS`` rad/s (1 rad/s at PX4's
default 0.1, :data:`POSE_FILTER_NATURAL_FREQUENCY_RAD_S`; lower ``FLW_TGT_RS`` is more
responsive). All ENU metres, link time for the target's age.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uasnav.sim.px4_params import ParamStore
from uasnav.sim.state import TrajectorySetpoint, VehicleState

NAN = math.nan
TARGET_TIMEOUT_S = 3.0
POSE_FILTER_NATURAL_FREQUENCY_RAD_S = 1.0
POSE_FILTER_DAMPING = 0.7
#: the target's course is tracked only when it moves faster than this
ORIENTATION_DEADZONE_M_S = 1.0
ALTITUDE_ACCEPTANCE_M = 3.0
MINIMUM_SAFETY_HEIGHT_M = 1.0
EMERGENCY_ASCENT_SPEED_M_S = 0.5
MIN_DISTANCE_FOR_YAW_M = 1.0


@dataclass(frozen=True)
class TargetFix:
    """One ``FOLLOW_TARGET``: the target's position (up NaN: unknown) and velocity, ENU."""

    position_enu_m: tuple[float, float, float]
    velocity_enu_m_s: tuple[float, float, float]
    link_time_s: float


class FollowTarget:
    """The mode's memory (filters, orbit angle) and its setpoint (see the module docstring)."""

    def __init__(self) -> None:
        self.fix: TargetFix | None = None
        self._filtered: list[float] | None = None
        self._filtered_rate: list[float] = [0.0, 0.0, 0.0]
        self._orientation_rad = 0.0  # the target's course (ENU); north until it moves
        self._orbit_angle_rad: float | None = None
        self._hold_enu_m: tuple[float, float] | None = None

    def reset(self) -> None:
        self.__init__()  # type: ignore[misc]

    def observe(self, fix: TargetFix) -> None:
        self.fix = fix

    @property
    def target_enu_m(self) -> tuple[float, float, float] | None:
        """The filtered target position, once there is one."""
        return None if self._filtered is None else (self._filtered[0], self._filtered[1], self._filtered[2])

    def _filter(self, fix: TargetFix, responsiveness: float, link_time_s: float, dt_s: float) -> None:
        velocity = [v if math.isfinite(v) else 0.0 for v in fix.velocity_enu_m_s]
        age_s = max(0.0, link_time_s - fix.link_time_s)
        raw = [
            (p if math.isfinite(p) else 0.0) + v * age_s
            for p, v in zip(fix.position_enu_m, velocity, strict=True)
        ]
        if self._filtered is None:
            self._filtered = list(raw)
            self._filtered_rate = list(velocity)
            return
        w = POSE_FILTER_NATURAL_FREQUENCY_RAD_S * 0.1 / max(responsiveness, 0.01)
        w = min(w, 0.5 / max(dt_s, 1e-3))  # stable for the step (semi-implicit Euler)
        zeta = POSE_FILTER_DAMPING
        for k in range(3):
            accel = w * w * (raw[k] - self._filtered[k]) + 2.0 * zeta * w * (
                velocity[k] - self._filtered_rate[k]
            )
            self._filtered_rate[k] += accel * dt_s
            self._filtered[k] += self._filtered_rate[k] * dt_s

    def setpoint(
        self,
        params: ParamStore,
        state: VehicleState,
        *,
        home_up_m: float,
        link_time_s: float,
        dt_s: float,
        yaw_enu_rad: float,
    ) -> TrajectorySetpoint:
        p = params
        px, py, pz = state.position_enu_m
        fix = self.fix
        if fix is None or link_time_s - fix.link_time_s > TARGET_TIMEOUT_S:
            if self._hold_enu_m is None:
                self._hold_enu_m = (px, py)
            hx, hy = self._hold_enu_m
            floor = home_up_m + MINIMUM_SAFETY_HEIGHT_M
            return TrajectorySetpoint(position_enu_m=(hx, hy, max(pz, floor)), yaw_enu_rad=yaw_enu_rad)
        self._hold_enu_m = None
        self._filter(fix, p.get("FLW_TGT_RS"), link_time_s, dt_s)
        assert self._filtered is not None
        tx, ty, tz = self._filtered
        vx, vy, _ = self._filtered_rate
        if math.hypot(vx, vy) >= ORIENTATION_DEADZONE_M_S:
            self._orientation_rad = math.atan2(vy, vx)
        distance = p.get("FLW_TGT_DST")
        # The follow angle is clockwise from the target's course; ENU angles run counter-clockwise.
        wanted = math.remainder(self._orientation_rad - math.radians(p.get("FLW_TGT_FA")), 2.0 * math.pi)
        if self._orbit_angle_rad is None:
            self._orbit_angle_rad = wanted
        max_step = p.get("FLW_TGT_MAX_VEL") / max(distance, 1e-3) * dt_s
        error = math.remainder(wanted - self._orbit_angle_rad, 2.0 * math.pi)
        self._orbit_angle_rad = math.remainder(
            self._orbit_angle_rad + max(-max_step, min(max_step, error)), 2.0 * math.pi
        )
        desired_x = tx + distance * math.cos(self._orbit_angle_rad)
        desired_y = ty + distance * math.sin(self._orbit_angle_rad)
        desired_z = follow_altitude_enu_m(
            p.get_int("FLW_TGT_ALT_M"), p.get("FLW_TGT_HT"), home_up_m=home_up_m, target_up_m=tz
        )
        to_target = (tx - px, ty - py)
        yaw = (
            math.atan2(to_target[1], to_target[0])
            if math.hypot(*to_target) > MIN_DISTANCE_FOR_YAW_M
            else yaw_enu_rad
        )
        if pz - home_up_m < MINIMUM_SAFETY_HEIGHT_M:
            # PX4's emergency ascent: too near the ground, stop moving horizontally and climb.
            return TrajectorySetpoint(
                position_enu_m=(NAN, NAN, NAN),
                velocity_enu_m_s=(0.0, 0.0, EMERGENCY_ASCENT_SPEED_M_S),
                yaw_enu_rad=yaw,
            )
        if abs(desired_z - pz) < ALTITUDE_ACCEPTANCE_M:
            return TrajectorySetpoint(
                position_enu_m=(desired_x, desired_y, desired_z),
                velocity_enu_m_s=(vx, vy, 0.0),
                yaw_enu_rad=yaw,
            )
        # Reach the follow altitude first, then move horizontally (PX4 does the same).
        return TrajectorySetpoint(position_enu_m=(px, py, desired_z), yaw_enu_rad=yaw)


def follow_altitude_enu_m(
    altitude_mode: int, height_m: float, *, home_up_m: float, target_up_m: float
) -> float:
    """The height PX4 (1.14 on, ``FlightTaskAutoFollowTarget``) follows at: ``FLW_TGT_HT`` above
    the home (``FLW_TGT_ALT_M`` 0, the target taken to be at the home's altitude), the ground
    (1: flat here, at the home's height) or the target's own altitude (2, 3D tracking: its
    ``FOLLOW_TARGET`` altitude, taken as AMSL). No floor: a height below the ground is what the
    emergency ascent catches."""
    if altitude_mode == 2 and math.isfinite(target_up_m):
        return target_up_m + height_m
    return home_up_m + height_m


__all__ = [
    "EMERGENCY_ASCENT_SPEED_M_S",
    "MINIMUM_SAFETY_HEIGHT_M",
    "TARGET_TIMEOUT_S",
    "FollowTarget",
    "TargetFix",
    "follow_altitude_enu_m",
]
