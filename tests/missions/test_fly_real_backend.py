"""`uasnav fly` on the simulator acting as the drone: MAVSDK over UDP, the MJPEG camera stream,
and the same results folder a simulated mission writes (all but ground truth)."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest
from mission_helpers import SMALL_MISSION, use_shared_world_cache

from uasnav.errors import ConfigError
from uasnav.missions.mavlink_relay import actuating_messages, read_tlog
from uasnav.missions.plan import resolve_plan
from uasnav.missions.real import RealBackend, RealLinkOptions, battery_check, refused, relay_address
from uasnav.missions.spec import resolve_mission

pytest.importorskip("uasnav.sim.simulator")

SMALL = SMALL_MISSION


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    use_shared_world_cache(tmp_path_factory, monkeypatch)


def test_relay_stands_in_for_udpin_links_only() -> None:
    assert relay_address("udpin://0.0.0.0:14540") == ("0.0.0.0", 14540)
    assert relay_address("serial:///dev/ttyUSB0:57600") is None
    assert relay_address("udpout://10.0.0.2:14580") is None
    with pytest.raises(ConfigError, match="udpin://HOST:PORT"):
        relay_address("udpin://14540")


def test_the_battery_check_refuses_to_arm_below_min_battery_or_without_telemetry() -> None:
    """``uasnav fly --min-battery`` (a fraction in 0..1, checked by the CLI) is what arming needs."""
    assert battery_check(0.51, 0.5).passed and battery_check(0.5, 0.5).passed
    low = battery_check(0.42, 0.5)
    assert not low.passed and low.detail == "42% (minimum 50%)"
    assert refused([low]) == "battery: 42% (minimum 50%)"
    assert not battery_check(float("nan"), 0.0).passed, "no telemetry refuses even at --min-battery 0"
    assert battery_check(0.0, 0.0).passed


def test_a_real_flight_refuses_injected_faults(tmp_path: Path) -> None:
    plan = resolve_plan(resolve_mission("residential-block", [*SMALL, "faults.link_loss_at_s=10"]))
    with pytest.raises(ConfigError, match="faults are for the simulator"):
        RealBackend(plan, tmp_path, RealLinkOptions("udpin://127.0.0.1:14540", "http://127.0.0.1:1/x.mjpg"))


def _port_for_the_vehicle() -> int:
    # The vehicle must know where to send before the agent binds it (as a drone configured for
    # 14540 does); a test picks a port that is free now.
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.mark.sitl
def test_fly_writes_the_mission_results_folder(tmp_path: Path) -> None:
    from uasnav.missions.fly import FlyOptions, fly
    from uasnav.missions.sitl import sitl_simulator

    spec = resolve_mission("residential-block", SMALL)
    port = _port_for_the_vehicle()
    (tmp_path / "vehicle").mkdir()
    with sitl_simulator(resolve_plan(spec), tmp_path / "vehicle", relay_port=port) as sim:
        report = fly(
            spec,
            FlyOptions(
                connect_url=f"udpin://127.0.0.1:{port}",
                camera_url=sim.urls["camera_stream"],
                out_dir=tmp_path / "fly",
            ),
        )
    out = tmp_path / "fly"
    assert report.ok, report.summary
    result = json.loads((out / "result.json").read_text())
    assert result["mode"] == "real" and result["success"] and result["final_error_m"] is None
    assert result["landmarks_visited"] == ["r1c0", "r0c0"]
    assert {c["name"] for c in result["extra"]["preflight"]} >= {"heartbeat", "mode", "battery", "camera"}
    for name in ("navigation.json", "camera.mp4", "telemetry.tlog", "trajectory.png"):
        assert (out / name).is_file(), name
    assert not (out / "ground_truth.csv").exists()
    navigation = json.loads((out / "navigation.json").read_text())
    assert any(c["north_m_s"] > 0.5 for c in navigation["commands"]), "it flew north, and logged it"
    sent = {m.type for m in actuating_messages(read_tlog(out / "telemetry.tlog"))}
    assert "SET_POSITION_TARGET_LOCAL_NED" in sent, "the tlog holds the agent's setpoints (through the relay)"
