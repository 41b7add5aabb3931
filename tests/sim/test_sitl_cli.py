"""`uasnav sim` as a user runs it: prints the URLs, serves MAVLink, stops cleanly on SIGTERM."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from sitl_support import free_udp_port, sim_process

from uasnav.sim.telemetry_log import read_tlog

pytestmark = pytest.mark.sitl


def test_uasnav_sim_serves_mavlink_and_stops_cleanly_on_sigterm(tmp_path: Path) -> None:
    api_port, gcs_port = free_udp_port(), free_udp_port()
    args = [
        "--no-camera", "--speed", "2", "--api-port", str(api_port), "--api-local-port", "0",
        "--gcs-port", str(gcs_port), "--gcs-local-port", "0",
        "--log-dir", str(tmp_path), "--param", "MIS_TAKEOFF_ALT=7",
    ]  # fmt: skip
    with sim_process(args) as sim:
        banner = sim.wait_for_banner()
        assert f"udpin://127.0.0.1:{api_port}" in banner and f"udpin:127.0.0.1:{gcs_port}" in banner
        conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{api_port}", source_system=245, source_component=190
        )
        try:
            assert conn.wait_heartbeat(timeout=20) is not None
            conn.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
            value = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=10)
            assert value is not None and value.param_value == pytest.approx(7.0)
            # At least 1 s of simulated time (judged on the vehicle's clock, not ours).
            attitude = None
            for _ in range(2000):  # bounded; ATTITUDE streams at 50 Hz
                attitude = conn.recv_match(type="ATTITUDE", blocking=True, timeout=10)
                if attitude is None or attitude.time_boot_ms >= 1000:
                    break
            assert attitude is not None and attitude.time_boot_ms >= 1000
        finally:
            conn.close()
        started = time.monotonic()
        assert sim.stop(signal.SIGTERM) == 0
        assert time.monotonic() - started < 30  # a bounded shutdown (about 0.1 s when idle)
    assert "stopped at t=" in sim.output
    messages = read_tlog(tmp_path / "flight.tlog")  # flushed and closed on SIGTERM
    assert any(m.get_type() == "PARAM_REQUEST_READ" for m in messages)
    assert (tmp_path / "ground_truth.csv").read_text().count("\n") > 10


def test_uasnav_sim_rejects_bad_arguments_in_one_line() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "uasnav.cli", "sim", "--no-camera", "--param", "NOT_A_PARAM=1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "unknown PX4 parameter 'NOT_A_PARAM'" in result.stderr and "Traceback" not in result.stderr
