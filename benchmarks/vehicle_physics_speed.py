"""Real-time factor of the PyBullet quadrotor with its cascaded controller (no camera).

Prints, per airframe: microseconds per 240 Hz physics tick and the real-time factor for a hover
and for a 0 -> 3 m/s velocity step, with ``step()`` (builds a VehicleState every tick) and with
``advance()`` (lockstep, state built once). Single-threaded; the figures are wall-clock on this
machine, so run it on an otherwise idle core.

    python benchmarks/vehicle_physics_speed.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import math
import time

import pybullet as p

from uasnav.sim.pybullet_vehicle import PyBulletQuadrotor, add_ground_plane
from uasnav.sim.state import TrajectorySetpoint


def _measure(airframe: str, setpoint: TrajectorySetpoint, seconds: float, *, lockstep: bool) -> float:
    """Wall-clock seconds per simulated second."""
    client = p.connect(p.DIRECT)
    try:
        add_ground_plane(client)
        vehicle = PyBulletQuadrotor(client, airframe, initial_position_enu_m=(0.0, 0.0, 10.0))
        vehicle.advance(TrajectorySetpoint(position_enu_m=(0.0, 0.0, 10.0)), armed=True, ticks=240)
        ticks = round(seconds * vehicle.physics_rate_hz)
        start = time.perf_counter()
        if lockstep:
            vehicle.advance(setpoint, armed=True, ticks=ticks)
        else:
            for _ in range(ticks):
                vehicle.step(setpoint, armed=True)
        return (time.perf_counter() - start) / seconds
    finally:
        p.disconnect(client)


def _measure_physics_only(airframe: str, seconds: float) -> float:
    """Wall-clock seconds per simulated second with the controller bypassed (motors at hover)."""
    client = p.connect(p.DIRECT)
    try:
        add_ground_plane(client)
        vehicle = PyBulletQuadrotor(client, airframe, initial_position_enu_m=(0.0, 0.0, 100.0))
        hover = (vehicle.airframe.hover_rotor_speed_rad_s,) * 4
        ticks = round(seconds * vehicle.physics_rate_hz)
        start = time.perf_counter()
        for _ in range(ticks):
            vehicle.step_motor_commands(hover)
        return (time.perf_counter() - start) / seconds
    finally:
        p.disconnect(client)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per case")
    args = parser.parse_args()
    cases = {
        "hover": TrajectorySetpoint(position_enu_m=(0.0, 0.0, 10.0)),
        "velocity step": TrajectorySetpoint(
            position_enu_m=(math.nan, math.nan, 10.0), velocity_enu_m_s=(3.0, 0.0, math.nan)
        ),
    }
    print(
        f"physics 240 Hz, position/velocity loop 80 Hz, attitude/rate 240 Hz; {args.seconds:g} s simulated per case"
    )
    print(f"{'airframe':8s} {'case':14s} {'api':8s} {'us/tick':>8s} {'real-time x':>12s}")
    for airframe in ("x500", "cf2x"):
        for name, setpoint in cases.items():
            for lockstep in (False, True):
                wall_per_sim = _measure(airframe, setpoint, args.seconds, lockstep=lockstep)
                us_per_tick = wall_per_sim / 240.0 * 1e6
                api = "advance" if lockstep else "step"
                print(f"{airframe:8s} {name:14s} {api:8s} {us_per_tick:8.1f} {1.0 / wall_per_sim:12.1f}")
        wall_per_sim = _measure_physics_only(airframe, args.seconds)
        us_per_tick = wall_per_sim / 240.0 * 1e6
        print(
            f"{airframe:8s} {'no controller':14s} {'step':8s} {us_per_tick:8.1f} {1.0 / wall_per_sim:12.1f}"
        )


if __name__ == "__main__":
    main()
