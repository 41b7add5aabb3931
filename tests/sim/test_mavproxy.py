"""A scripted MAVProxy session on the ground-station link: connect, arm, take off, land.

MAVProxy reads commands from stdin (the reference's non-interactive form). Its PX4 pitfalls are
avoided as the reference says: ``long DO_SET_MODE 1 4 3`` instead of ``mode LOITER``, ``long
NAV_LAND`` instead of ``land``. Bounded: each step waits on the simulator's truth with a
deadline, the process is terminated, then killed, on teardown.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from sitl_support import running_sim, wait_until

from uasnav.sim.flight_modes import Px4Mode

pytestmark = pytest.mark.sitl


def _mavproxy() -> str | None:
    candidate = Path(sys.executable).with_name("mavproxy.py")
    return str(candidate) if candidate.is_file() else shutil.which("mavproxy.py")


@pytest.mark.skipif(_mavproxy() is None, reason="MAVProxy (mavproxy.py) is not installed")
def test_mavproxy_connects_on_gcs_link_arms_takes_off_and_lands(tmp_path: Path) -> None:
    with running_sim(params={"MIS_TAKEOFF_ALT": 5.0}, speed_factor=2.0) as sim:
        port = sim.endpoint.config.gcs_remote_port
        process = subprocess.Popen(
            [sys.executable, str(_mavproxy()), f"--master=udpin:127.0.0.1:{port}", "--no-state", "--nowait"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=tmp_path,  # MAVProxy writes its own logs into the working directory
        )
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.extend(iter(process.stdout.readline, "")), daemon=True)
        reader.start()

        def send(command: str) -> None:
            assert process.stdin is not None
            process.stdin.write(command + "\n")
            process.stdin.flush()

        try:
            # MAVProxy's own start-up and replies are wall-clock work: generous wall bounds; the
            # flight itself is judged in simulated time (sim=sim).
            wait_until(
                lambda: any("Detected vehicle 1:1" in line for line in lines), 90, what="MAVProxy connect"
            )
            send("long DO_SET_MODE 1 4 3")
            wait_until(lambda: sim.endpoint.link("gcs").peer_learned, 30, what="GCS peer")
            send("arm throttle")
            wait_until(lambda: sim.commander.armed, 30, what="armed by MAVProxy")
            send("takeoff 5")  # p7 = 5 (AMSL): raised to home + MIS_TAKEOFF_ALT, as PX4 does
            wait_until(lambda: sim.commander.mode is Px4Mode.AUTO_TAKEOFF, 30, what="takeoff mode")
            wait_until(
                lambda: sim.commander.mode is Px4Mode.AUTO_LOITER and not sim.commander.landed,
                20,
                what="hold",
                sim=sim,
            )
            height = sim.state.position_enu_m[2] - sim.commander.home_enu_m[2]
            assert height == pytest.approx(5.0, abs=0.4)
            send("long NAV_LAND")
            wait_until(lambda: not sim.commander.armed, 40, what="landed and disarmed", sim=sim)
            assert sim.state.on_ground
        finally:
            if process.stdin is not None:
                process.stdin.close()
            try:
                process.wait(5)
            except subprocess.TimeoutExpired:
                process.terminate()
                try:
                    process.wait(5)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait(5)
            reader.join(2)
        text = "".join(lines)
        assert "COMPONENT_ARM_DISARM: ACCEPTED" in text
        assert "NAV_TAKEOFF: ACCEPTED" in text
        assert "NAV_LAND: ACCEPTED" in text
