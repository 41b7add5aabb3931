"""Limits the agent enforces on its own commands: a geofence, a speed cap and an altitude band.

The autopilot has its own failsafes; these are the agent's, and they hold on a real drone too.
Without GPS the agent knows its horizontal position only from vision: the last recognised
landmark plus the match's centre offset, dead-reckoned with the commanded velocity since then
(:class:`~uasnav.agent.estimator.PositionEstimate`). The geofence is checked against that estimate, which is why the
margin around the landmark area should exceed the expected drift between two recognitions.

All functions here are pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uasnav.agent.estimator import PositionEstimate
from uasnav.link.vehicle import VelocityCommand
from uasnav.world.grid import LandmarkGrid


@dataclass(frozen=True)
class Geofence:
    """An axis-aligned rectangle in the world ENU frame (metres)."""

    min_east_m: float
    max_east_m: float
    min_north_m: float
    max_north_m: float

    @classmethod
    def around_grid(cls, grid: LandmarkGrid, margin_m: float) -> Geofence:
        """The cells of ``grid`` plus ``margin_m`` on every side."""
        width_m, height_m = grid.extent_m
        return cls(
            min_east_m=grid.center_east_m - width_m / 2.0 - margin_m,
            max_east_m=grid.center_east_m + width_m / 2.0 + margin_m,
            min_north_m=grid.center_north_m - height_m / 2.0 - margin_m,
            max_north_m=grid.center_north_m + height_m / 2.0 + margin_m,
        )

    def contains(self, east_m: float, north_m: float) -> bool:
        return (
            self.min_east_m <= east_m <= self.max_east_m and self.min_north_m <= north_m <= self.max_north_m
        )


@dataclass(frozen=True)
class SafetyLimits:
    geofence: Geofence
    max_speed_m_s: float
    max_altitude_m: float
    min_altitude_m: float
    max_vertical_speed_m_s: float = 2.0


@dataclass(frozen=True)
class LimitedCommand:
    command: VelocityCommand
    reasons: tuple[str, ...]

    @property
    def was_limited(self) -> bool:
        return bool(self.reasons)


def limit_command(
    command: VelocityCommand,
    limits: SafetyLimits,
    *,
    altitude_m: float,
    estimate: PositionEstimate | None,
) -> LimitedCommand:
    """The command with the caps applied, and why each cap acted (empty when untouched).

    * horizontal speed scaled down to ``max_speed_m_s`` (direction kept);
    * vertical speed clipped to ``max_vertical_speed_m_s``; no climb above ``max_altitude_m``,
      no descent below ``min_altitude_m``;
    * outside the geofence (by the estimate), every velocity component that points further out
      is zeroed, so the vehicle can only come back.
    """
    reasons: list[str] = []
    north, east, down = command.north_m_s, command.east_m_s, command.down_m_s
    speed = math.hypot(north, east)
    if speed > limits.max_speed_m_s:
        scale = limits.max_speed_m_s / speed
        north, east = north * scale, east * scale
        reasons.append(f"horizontal speed {speed:.2f} m/s capped at {limits.max_speed_m_s:.2f} m/s")
    if abs(down) > limits.max_vertical_speed_m_s:
        down = math.copysign(limits.max_vertical_speed_m_s, down)
        reasons.append(f"vertical speed capped at {limits.max_vertical_speed_m_s:.2f} m/s")
    if math.isfinite(altitude_m):
        if altitude_m >= limits.max_altitude_m and down < 0.0:
            down = 0.0
            reasons.append(f"altitude {altitude_m:.1f} m at the {limits.max_altitude_m:.1f} m cap: no climb")
        if altitude_m <= limits.min_altitude_m and down > 0.0:
            down = 0.0
            reasons.append(
                f"altitude {altitude_m:.1f} m at the {limits.min_altitude_m:.1f} m floor: no descent"
            )
    if estimate is not None:
        fence = limits.geofence
        if estimate.east_m >= fence.max_east_m and east > 0.0:
            east = 0.0
            reasons.append(f"estimated east {estimate.east_m:.1f} m at the geofence: no eastward motion")
        if estimate.east_m <= fence.min_east_m and east < 0.0:
            east = 0.0
            reasons.append(f"estimated east {estimate.east_m:.1f} m at the geofence: no westward motion")
        if estimate.north_m >= fence.max_north_m and north > 0.0:
            north = 0.0
            reasons.append(f"estimated north {estimate.north_m:.1f} m at the geofence: no northward motion")
        if estimate.north_m <= fence.min_north_m and north < 0.0:
            north = 0.0
            reasons.append(f"estimated north {estimate.north_m:.1f} m at the geofence: no southward motion")
    limited = VelocityCommand(north_m_s=north, east_m_s=east, down_m_s=down, yaw_ned_rad=command.yaw_ned_rad)
    return LimitedCommand(command=limited, reasons=tuple(reasons))


__all__ = ["Geofence", "LimitedCommand", "SafetyLimits", "limit_command"]
