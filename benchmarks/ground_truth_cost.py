"""What ``ground_truth.csv`` at 50 Hz costs the simulator (prints figures; asserts nothing).

Rows come from the physics ticks (``PyBulletVehicle.advance(..., tick_states=)``), on a 50 Hz grid
of simulated time; before, one row per 60 Hz control cycle that reached its due time gave 30 a
second. The cost of that is (a) keeping the state of each of a cycle's physics ticks and (b) 20
more rows a simulated second. Both are measured here in one process, interleaved in blocks so
that the shared machine's load falls on both sides alike, and set against what a simulated
second of a lockstep flight with its logs costs (CPU time of this process):

    nice -n 5 python benchmarks/ground_truth_cost.py [--cycles 3000] [--rows 5000] [--blocks 5]
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path


def _flying_sim(log_dir: Path | None):  # type: ignore[no-untyped-def]
    from uasnav.sim.simulator import SimConfig, Simulator

    sim = Simulator(
        SimConfig(
            mavlink=None,
            camera=False,
            log_dir=str(log_dir) if log_dir is not None else None,
            params={"MIS_TAKEOFF_ALT": 10.0},
        )
    )
    sim.commander.arm()
    sim.commander.takeoff()
    sim.advance(10.0)
    lat, lon, _ = sim.georef.geodetic_from_enu((40.0, 30.0, 0.0))
    sim.commander.reposition(float(lat), float(lon), math.nan)
    return sim


def tick_state_cost_us(cycles: int, blocks: int) -> tuple[float, float]:
    """(CPU microseconds a control cycle's ``advance`` costs without, with ``tick_states``)."""
    sim = _flying_sim(None)
    with sim:
        vehicle, setpoint, ticks = (
            sim.vehicle,
            sim.commander.update(sim.state, link_time_s=sim.time_s),
            sim.control_every,
        )
        without, with_ticks = [], []
        for _ in range(blocks):
            started = time.process_time()
            for _ in range(cycles):
                vehicle.advance(setpoint, armed=True, ticks=ticks)
            without.append((time.process_time() - started) / cycles * 1e6)
            started = time.process_time()
            for _ in range(cycles):
                vehicle.advance(setpoint, armed=True, ticks=ticks, tick_states=[])
            with_ticks.append((time.process_time() - started) / cycles * 1e6)
    return statistics.median(without), statistics.median(with_ticks)


def row_cost_us(rows: int, blocks: int) -> float:
    """CPU microseconds one ``ground_truth.csv`` row costs."""
    from uasnav.sim.simulator import SimConfig, Simulator
    from uasnav.sim.telemetry_log import GroundTruthWriter

    with Simulator(SimConfig(mavlink=None, camera=False)) as sim:
        state = sim.state
    costs = []
    with tempfile.TemporaryDirectory(prefix="gt-cost-") as folder:
        writer = GroundTruthWriter(Path(folder) / "ground_truth.csv")
        for _ in range(blocks):
            started = time.process_time()
            for _ in range(rows):
                writer.write(state, armed=True, mode="AUTO_LOITER", landed_state="IN_AIR")
            costs.append((time.process_time() - started) / rows * 1e6)
        writer.close()
    return statistics.median(costs)


def simulated_second_cpu_ms(seconds: float) -> float:
    """CPU milliseconds a simulated second of flight costs, with the logs written."""
    with tempfile.TemporaryDirectory(prefix="gt-cost-") as folder:
        sim = _flying_sim(Path(folder))
        with sim:
            started = time.process_time()
            sim.advance(seconds)
            return (time.process_time() - started) / seconds * 1e3


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--cycles", type=int, default=3000, help="control cycles per block")
    parser.add_argument("--rows", type=int, default=5000, help="rows per block")
    parser.add_argument("--blocks", type=int, default=5)
    parser.add_argument("--flight-s", type=float, default=30.0, help="simulated seconds of the logged flight")
    args = parser.parse_args()
    plain_us, ticks_us = tick_state_cost_us(args.cycles, args.blocks)
    row_us = row_cost_us(args.rows, args.blocks)
    second_ms = simulated_second_cpu_ms(args.flight_s)
    control_hz = 60.0
    extra_ms = (ticks_us - plain_us) * control_hz / 1e3 + row_us * 20.0 / 1e3
    print("CPU time of this process, medians of interleaved blocks")
    print(
        f"control cycle advance (4 physics ticks): {plain_us:.0f} us; keeping its tick states: {ticks_us:.0f} us"
    )
    print(f"one ground_truth.csv row: {row_us:.1f} us")
    print(f"a simulated second of flight with its logs: {second_ms:.1f} ms")
    print(
        f"50 Hz instead of 30 Hz (tick states at {control_hz:g} Hz + 20 more rows): {extra_ms:.2f} ms "
        f"a simulated second, {extra_ms / second_ms:.1%} of it"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
