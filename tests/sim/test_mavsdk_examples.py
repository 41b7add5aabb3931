"""MAVSDK's official mission examples, unmodified, against ``uasnav sim`` at PX4 SITL's home
(issue 11, #11): each runs as a subprocess, must exit 0, and the vehicle must have done what the
example commands: fly its six waypoints in order at 10 m, hold while paused, return and land.

The examples are third-party test data (``tests/third_party/mavsdk_examples``, BSD-3-Clause);
their sha256 sums are checked, so they stay byte-for-byte what MAVSDK ships.
"""

from __future__ import annotations

import ast
import csv
import hashlib
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from sitl_support import free_udp_port, sim_process

from uasnav.frames import GeoReference
from uasnav.sim.telemetry_log import read_tlog

pytestmark = pytest.mark.sitl

EXAMPLES = Path(__file__).parents[1] / "third_party" / "mavsdk_examples"
SHA256 = {
    "mission.py": "bbbc01b006ebc0381d007a705a0190dc93164cb9b0592e1871c60124f6bc4af2",
    "asyncio/mission.py": "356f123718e6c8ae113b1e3e456888d65911f56aec23533823dda5e5ebcc854c",
}
PX4_HOME = {"PX4_HOME_LAT": "47.397742", "PX4_HOME_LON": "8.545594", "PX4_HOME_ALT": "488"}
SPEED_FACTOR = 4.0  # the example's own sleeps are wall time; about 30 s of wall time per example
EXAMPLE_TIMEOUT_S = 300.0  # generous for a loaded machine (it takes about 30 s on an idle one)


def waypoints(example: Path) -> list[tuple[float, float, float]]:
    """(lat, lon, relative altitude) of every ``make_mission_item(...)`` call in the example."""
    found = []
    for node in ast.walk(ast.parse(example.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "make_mission_item":
            lat, lon, alt = (ast.literal_eval(arg) for arg in node.args[:3])
            found.append((float(lat), float(lon), float(alt)))
    return found


def _ground_truth(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.mark.parametrize("name", sorted(SHA256))
def test_official_mission_example_runs_unmodified_and_flies_its_waypoints(name: str, tmp_path: Path) -> None:
    example = EXAMPLES / name
    assert hashlib.sha256(example.read_bytes()).hexdigest() == SHA256[name], f"{example} was modified"
    api_port = free_udp_port()
    args = [
        "--no-camera", "--speed", str(SPEED_FACTOR), "--api-port", str(api_port), "--api-local-port", "0",
        "--gcs-port", str(free_udp_port()), "--gcs-local-port", "0", "--log-dir", str(tmp_path),
    ]  # fmt: skip
    with sim_process(args, {**os.environ, **PX4_HOME}) as sim:
        sim.wait_for_banner()
        run = subprocess.run(
            [sys.executable, str(example), f"udpin://127.0.0.1:{api_port}"],
            capture_output=True,
            text=True,
            timeout=EXAMPLE_TIMEOUT_S,
            cwd=tmp_path,
        )
        sim_exit = sim.stop(signal.SIGINT)
    assert run.returncode == 0, f"{name} failed:\n{run.stdout[-3000:]}\n{run.stderr[-2000:]}"
    assert "Disarmed, exiting." in run.stdout and "Pausing mission..." in run.stdout
    assert sim_exit == 0, sim.output[-2000:]

    # What the vehicle did, from the simulator's own ground truth (ENU metres from the home).
    home = GeoReference(47.397742, 8.545594, 488.0)
    rows = _ground_truth(tmp_path / "ground_truth.csv")
    east = [float(r["east_m"]) for r in rows]
    north = [float(r["north_m"]) for r in rows]
    up = [float(r["up_m"]) for r in rows]
    targets = waypoints(example)
    assert len(targets) == 6
    last_index = -1
    for lat, lon, height in targets:
        e, n, _ = (float(v) for v in home.enu_from_geodetic(lat, lon, home.altitude_m))
        distances = [math.hypot(east[i] - e, north[i] - n) for i in range(last_index + 1, len(rows))]
        closest = min(range(len(distances)), key=distances.__getitem__)
        index = last_index + 1 + closest
        assert distances[closest] < 2.5, f"waypoint {lat}, {lon} missed by {distances[closest]:.1f} m"
        assert up[index] == pytest.approx(height, abs=1.5)  # 10 m above home
        last_index = index  # in the order the mission gives them
    modes = [r["mode"] for r in rows]
    segments = [m for i, m in enumerate(modes) if i == 0 or modes[i - 1] != m]
    # Start in Hold, fly the mission, pause in Hold, resume, then return.
    assert segments[:5] == ["AUTO_LOITER", "AUTO_MISSION", "AUTO_LOITER", "AUTO_MISSION", "AUTO_LOITER"]
    assert "AUTO_RTL" in segments
    paused = [i for i in range(1, len(modes)) if modes[i] == "AUTO_LOITER" and modes[i - 1] == "AUTO_MISSION"]
    pause_start = paused[0]
    pause_end = next(i for i in range(pause_start, len(modes)) if modes[i] == "AUTO_MISSION")
    drift = math.hypot(east[pause_end] - east[pause_start + 150], north[pause_end] - north[pause_start + 150])
    assert drift < 0.5  # really held its position during the pause (after braking)
    final = rows[-1]
    assert final["armed"] == "0" and final["on_ground"] == "1"
    assert math.hypot(east[-1], north[-1]) < 1.5  # landed back at home
    # Every MAVLink item MAVSDK uploaded (waypoints, gimbal and camera items) was reported reached.
    log = read_tlog(tmp_path / "flight.tlog")
    uploaded = [m.count for m in log if m.get_type() == "MISSION_COUNT" and m.get_srcSystem() != 1]
    reached = {m.seq for m in log if m.get_type() == "MISSION_ITEM_REACHED"}
    assert uploaded and reached == set(range(uploaded[-1]))
