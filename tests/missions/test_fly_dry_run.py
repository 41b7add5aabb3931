"""`uasnav fly --dry-run` against the real simulator commands nothing (checked in the tlog)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from mission_helpers import SMALL_MISSION

from uasnav.missions.mavlink_relay import MavlinkRelay, actuating_messages, read_tlog
from uasnav.missions.plan import resolve_plan
from uasnav.missions.spec import resolve_mission

pytest.importorskip("uasnav.sim.simulator")

SMALL = SMALL_MISSION[:4]


@pytest.mark.sitl
def test_fly_dry_run_commands_nothing(
    tmp_path: Path, tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    from uasnav.cli import main
    from uasnav.missions.sitl import sitl_simulator

    cache = os.environ.get("UASNAV_TEST_CACHE", str(tmp_path_factory.getbasetemp() / "uasnav-cache"))
    monkeypatch.setenv("UASNAV_CACHE", cache)
    mission_file = tmp_path / "mission.yaml"
    spec = resolve_mission("residential-block", SMALL)
    import yaml

    mission_file.write_text(yaml.safe_dump(spec.model_dump(mode="json")), encoding="utf-8")
    plan = resolve_plan(spec)
    relay = MavlinkRelay(tlog_path=tmp_path / "dry.tlog").start()
    try:
        with sitl_simulator(plan, tmp_path, relay_port=relay.vehicle_port) as sim:
            code = main(
                [
                    "fly",
                    "--connect",
                    relay.agent_url,
                    "--camera",
                    sim.urls["camera_stream"],
                    "--mission",
                    str(mission_file),
                    "--dry-run",
                    "--duration",
                    "6",
                    "--out",
                    str(tmp_path / "fly"),
                ]
            )
            assert relay.vehicle_armed is False and relay.vehicle_mode == "hold"
    finally:
        relay.close()
    assert code == 0
    report = json.loads((tmp_path / "fly" / "fly.json").read_text())
    assert report["dry_run"] and "nothing commanded" in report["summary"]
    checks = {c["name"]: c for c in report["checks"]}
    assert checks["heartbeat"]["passed"] and checks["camera"]["passed"] and checks["mode"]["passed"]
    assert len(report["decisions"]) >= 5
    messages = read_tlog(tmp_path / "dry.tlog")
    from_agent = [m for m in messages if m.source_system != 1]
    assert from_agent, "the agent did talk to the vehicle (heartbeats, requests)"
    assert actuating_messages(messages) == []
