"""Where the vehicle is, from vision alone: fixes from recognised landmarks, dead reckoning between.

The navigator has no horizontal position telemetry. Its belief (:class:`PositionEstimate`, ENU
metres) comes from :class:`PositionEstimator`:

* a **fix** is a recognised landmark's centre plus the match's centre offset, corrected for the
  tilt of the body-fixed camera (:func:`optical_axis_ground_offset_m`, with the attitude of the
  frame's moment) and aged by the frame's latency (the vehicle kept flying meanwhile);
* between fixes the estimate is **dead-reckoned** with the velocity the navigator commanded,
  and its uncertainty grows with the distance flown.

The estimate feeds the agent's geofence, the lost test (travel since the last fix), the arrival
rule and the trajectory plot; it never replaces recognition as the source of motion commands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uasnav.frames import quat_wxyz_from_euler_rpy, rotation_matrix_from_quat_wxyz
from uasnav.link.vehicle import Telemetry, VelocityCommand
from uasnav.world.grid import Landmark

#: a fix is never aged by more than this: older frames are a stalled stream, not latency
MAX_FIX_AGE_S = 2.0
#: a fresh fix places the vehicle within about this many metres
FIX_UNCERTAINTY_M = 1.0


@dataclass(frozen=True)
class PositionEstimate:
    """The agent's belief of where it is (ENU metres) and how many metres it may be off."""

    east_m: float
    north_m: float
    uncertainty_m: float

    def advanced(
        self, command: VelocityCommand, dt_s: float, drift_fraction: float = 0.1
    ) -> PositionEstimate:
        """Dead-reckon ``dt_s`` of ``command``; uncertainty grows with the distance flown."""
        distance_m = command.horizontal_speed_m_s * dt_s
        return PositionEstimate(
            east_m=self.east_m + command.east_m_s * dt_s,
            north_m=self.north_m + command.north_m_s * dt_s,
            uncertainty_m=self.uncertainty_m + drift_fraction * distance_m,
        )


def optical_axis_ground_offset_m(
    roll_rad: float, pitch_rad: float, yaw_ned_rad: float, altitude_m: float
) -> tuple[float, float]:
    """(east, north) from the vehicle to where a body-fixed nadir camera's axis meets flat ground.

    A match locates the *image centre* on the ground; when the vehicle is tilted (it is, whenever
    it accelerates) that point is ``altitude * tan(tilt)`` away from the vehicle: 10 degrees at
    60 m is 10.6 m. Subtracting this offset gives the vehicle's own position. Attitude is FRD in
    NED (roll, pitch, compass yaw); zero offset when any input is unknown or the axis points up.
    """
    if not all(math.isfinite(v) for v in (roll_rad, pitch_rad, yaw_ned_rad, altitude_m)):
        return 0.0, 0.0
    ned_from_frd = rotation_matrix_from_quat_wxyz(quat_wxyz_from_euler_rpy(roll_rad, pitch_rad, yaw_ned_rad))
    axis_ned = ned_from_frd @ np.array([0.0, 0.0, 1.0])
    if axis_ned[2] <= 0.1:
        return 0.0, 0.0
    return float(altitude_m * axis_ned[1] / axis_ned[2]), float(altitude_m * axis_ned[0] / axis_ned[2])


class PositionEstimator:
    """Fixes and dead reckoning (see the module docstring). Times are the agent's clock (s).

    The navigator tells it each velocity it commands (:meth:`command_sent`) and each recognised
    frame (:meth:`fix`); :meth:`advance` dead-reckons up to now with the active command.
    """

    def __init__(self) -> None:
        self.estimate: PositionEstimate | None = None
        #: the velocity being flown (the last one commanded), and since when it is integrated
        self.command = VelocityCommand(0.0, 0.0, 0.0, 0.0)
        self.command_time_s = 0.0
        #: when the last fix was taken (-inf before the first)
        self.last_fix_s = -math.inf
        #: metres flown (by dead reckoning) since the last fix
        self.travel_since_fix_m = 0.0
        #: (east, north) metres flown since the start by dead reckoning, fixes or not: what links
        #: consecutive frames for the evidence filter
        self.odometry_en_m = (0.0, 0.0)

    def start(self, now_s: float) -> None:
        """Dead reckoning starts now (velocity control has just begun, at zero velocity)."""
        self.command_time_s = now_s

    def advance(self, now_s: float) -> None:
        """Dead-reckon the estimate with the command that was active until ``now_s``."""
        dt_s = self._integrate(now_s)
        self.travel_since_fix_m += self.command.horizontal_speed_m_s * dt_s
        if self.estimate is not None:
            self.estimate = self.estimate.advanced(self.command, dt_s)
        self.command_time_s = now_s

    def _integrate(self, now_s: float) -> float:
        """Add the active command's displacement up to ``now_s`` to the odometry; the interval (s)."""
        dt_s = max(0.0, now_s - self.command_time_s)
        east, north = self.odometry_en_m
        self.odometry_en_m = (east + self.command.east_m_s * dt_s, north + self.command.north_m_s * dt_s)
        return dt_s

    def odometry_at(self, now_s: float, frame_age_s: float | None = None) -> tuple[float, float]:
        """The odometry at a frame's moment: up to ``now_s``, less ``frame_age_s`` of the active command."""
        age_s = min(max(0.0, frame_age_s or 0.0), MAX_FIX_AGE_S)
        dt_s = max(0.0, now_s - self.command_time_s) - age_s
        return (
            self.odometry_en_m[0] + self.command.east_m_s * dt_s,
            self.odometry_en_m[1] + self.command.north_m_s * dt_s,
        )

    def command_sent(self, command: VelocityCommand, now_s: float) -> None:
        """``command`` is flown from ``now_s`` on (call :meth:`advance` first)."""
        self.command = command
        self.command_time_s = now_s

    def reset_travel(self) -> None:
        """A new leg starts: the lost budget counts from here."""
        self.travel_since_fix_m = 0.0

    @staticmethod
    def tilt_corrected(
        offset_east_m: float, offset_north_m: float, attitude: Telemetry
    ) -> tuple[float, float]:
        """The vehicle's offset from a match's image-centre offset, with the frame's attitude."""
        # The match locates the image centre; the tilt of the body-fixed camera moves it.
        axis_east, axis_north = optical_axis_ground_offset_m(
            attitude.roll_rad, attitude.pitch_rad, attitude.yaw_ned_rad, attitude.altitude_m
        )
        return offset_east_m - axis_east, offset_north_m - axis_north

    def fix(
        self,
        landmark: Landmark,
        offset_east_m: float,
        offset_north_m: float,
        attitude: Telemetry,
        *,
        frame_age_s: float | None,
        now_s: float,
        camera_placed: bool = False,
    ) -> tuple[float, float]:
        """A fix from a match's centre offset from ``landmark``; returns the tilt-corrected offset.

        ``attitude`` is the telemetry of the frame's moment (roll, pitch, yaw, altitude);
        ``frame_age_s`` how long ago the frame was taken (None: no frame, no ageing). An offset
        that is not finite gives no fix and is returned as it is. ``camera_placed``: the offset
        already places the camera (a frame rectified by attitude), so it is not tilt-corrected.
        """
        if not (math.isfinite(offset_east_m) and math.isfinite(offset_north_m)):
            return offset_east_m, offset_north_m
        if not camera_placed:
            offset_east_m, offset_north_m = self.tilt_corrected(offset_east_m, offset_north_m, attitude)
        estimate = PositionEstimate(
            landmark.center_east_m + offset_east_m,
            landmark.center_north_m + offset_north_m,
            FIX_UNCERTAINTY_M,
        )
        if frame_age_s is not None:
            # The fix is as old as the frame (stream + recognition latency, ~0.5 s on a busy
            # CPU); the vehicle kept flying the active command meanwhile.
            estimate = estimate.advanced(self.command, min(max(0.0, frame_age_s), MAX_FIX_AGE_S))
        self.estimate = estimate
        self.travel_since_fix_m = 0.0
        self.last_fix_s = now_s
        self._integrate(now_s)
        self.command_time_s = now_s  # dead reckoning restarts from this fix
        return offset_east_m, offset_north_m


__all__ = [
    "FIX_UNCERTAINTY_M",
    "MAX_FIX_AGE_S",
    "PositionEstimate",
    "PositionEstimator",
    "optical_axis_ground_offset_m",
]
