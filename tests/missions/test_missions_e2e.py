"""End-to-end missions on a 3 x 3 block: SITL through MAVSDK + the MJPEG stream, and lockstep.

No mocks: the simulator (PyBullet physics, PX4-like commander, EGL/TinyRenderer camera), the
vision recogniser and the navigator are the real ones. The block is small and the vehicle climbs
and descends at 3 m/s so that each mission takes well under a minute of simulated time.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mission_helpers import SMALL_MISSION, use_shared_world_cache

from uasnav.missions.mavlink_relay import actuating_messages, read_tlog
from uasnav.missions.runner import run_mission
from uasnav.missions.spec import resolve_mission

pytest.importorskip("uasnav.sim.simulator")

SMALL = SMALL_MISSION


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    use_shared_world_cache(tmp_path_factory, monkeypatch)


def _result(out: Path) -> dict:
    return json.loads((out / "result.json").read_text())


@pytest.mark.sitl
def test_sitl_mission_through_mavsdk_and_the_camera_stream_reaches_its_goal(tmp_path: Path) -> None:
    spec = resolve_mission("residential-block", SMALL)
    result = run_mission(spec, tmp_path, mode="sitl", progress=False)
    data = _result(tmp_path)
    assert result.success, result.reason
    assert data["landmarks_visited"] == ["r1c0", "r0c0"]
    assert data["final_error_m"] < 3.0
    assert data["path_ratio"] <= 1.3
    for name in ("trajectory.png", "ground_truth.csv", "telemetry.tlog", "navigation.json", "camera.mp4"):
        assert (tmp_path / name).is_file(), name
    messages = read_tlog(tmp_path / "telemetry.tlog")
    sent = {m.type for m in actuating_messages(messages)}
    assert "SET_POSITION_TARGET_LOCAL_NED" in sent, "the agent flew through MAVLink offboard setpoints"
    # GPS-denied: no message that carries a horizontal position ever reached the agent.
    assert not [m for m in messages if m.source_system == 1 and m.type in ("GLOBAL_POSITION_INT", "ODOMETRY")]


@pytest.mark.sitl
@pytest.mark.slow
def test_sitl_link_loss_engages_the_vehicle_failsafe_and_the_results_say_so(tmp_path: Path) -> None:
    spec = resolve_mission("residential-block", [*SMALL, "faults.link_loss_at_s=26"])
    result = run_mission(spec, tmp_path, mode="sitl", progress=False)
    data = _result(tmp_path)
    assert not result.success
    assert "link" in data["reason"]
    assert data["vehicle_failsafe"] == "land"  # COM_OBL_RC_ACT=4: offboard loss -> land
    assert data["extra"]["vehicle_modes_after_link_loss"][0] == "land"
    truth = (tmp_path / "ground_truth.csv").read_text().splitlines()
    assert truth[-1].split(",")[-3] in ("False", "0", "false")  # disarmed at the end


def test_lockstep_link_loss_engages_the_vehicle_failsafe(tmp_path: Path) -> None:
    spec = resolve_mission("residential-block", [*SMALL, "faults.link_loss_at_s=24"])
    result = run_mission(spec, tmp_path, mode="lockstep", progress=False)
    data = _result(tmp_path)
    assert not result.success and "link" in data["reason"]
    assert data["vehicle_failsafe"] == "land"
    assert data["extra"]["vehicle_failsafe_reason"]  # the commander names its failsafe
    assert data["final_error_m"] is not None


def test_lockstep_missions_are_deterministic_for_a_seed(tmp_path: Path) -> None:
    spec = resolve_mission("residential-block", SMALL)
    first = run_mission(spec, tmp_path / "a", mode="lockstep", progress=False)
    second = run_mission(spec, tmp_path / "b", mode="lockstep", progress=False)
    assert first.success, first.reason
    nav_a = json.loads((tmp_path / "a" / "navigation.json").read_text())
    nav_b = json.loads((tmp_path / "b" / "navigation.json").read_text())
    assert nav_a["commands"] == nav_b["commands"]
    assert (tmp_path / "a" / "ground_truth.csv").read_text() == (
        tmp_path / "b" / "ground_truth.csv"
    ).read_text()
    assert first.final_error_m == second.final_error_m
    # The agent's threads, set by measurement, and its evidence fusion are on record.
    extra = _result(tmp_path / "a")["extra"]
    assert extra["threads"] == {"opencv_threads": 1, "blas_threads": 1, "torch_threads": 1}
    assert extra["fusion"]["enabled"] is True and extra["fusion"]["rejected_frames"] >= 0
    assert extra["fusion"]["config"]["jump_probability"] > 0.0


def test_blank_camera_mid_mission_holds_then_fails_safe_without_motion(tmp_path: Path) -> None:
    spec = resolve_mission("residential-block", [*SMALL, "faults.blank_camera_at_s=24"])
    result = run_mission(spec, tmp_path, mode="lockstep", progress=False)
    nav = json.loads((tmp_path / "navigation.json").read_text())
    states = [t["target"] for t in nav["transitions"]]
    assert "holding_blind" in states and states.index("holding_blind") < states.index("failsafe")
    assert result.failsafe_engaged == "land" and not result.success
    blank_start = nav["transitions"][0]["time_s"] + 24.0  # mission time counts from take-off
    moving = [c for c in nav["commands"] if c["time_s"] >= blank_start and (c["north_m_s"] or c["east_m_s"])]
    assert moving == [], "no motion commanded from blank frames"
    assert "camera blank" in result.reason


def test_an_interrupted_mission_still_writes_what_it_gathered(tmp_path: Path) -> None:
    """A KeyboardInterrupt mid-flight (as Ray's cancel raises): the one flow's finally writes
    result.json, navigation.json and the plot."""
    from uasnav.link.frame_source import CameraFrame
    from uasnav.missions.lockstep import LockstepBackend
    from uasnav.missions.runner import fly_mission

    class InterruptedFrames:
        def __init__(self, source: object, after: int) -> None:
            self.source, self.left = source, after

        def read(self, *, timeout_s: float = 1.0) -> CameraFrame | None:
            self.left -= 1
            if self.left < 0:
                raise KeyboardInterrupt
            return self.source.read(timeout_s=timeout_s)  # type: ignore[attr-defined,no-any-return]

        def close(self) -> None:
            self.source.close()  # type: ignore[attr-defined]

    class InterruptedBackend(LockstepBackend):
        def _open(self, stack):  # type: ignore[no-untyped-def]
            import dataclasses

            link = super()._open(stack)
            return dataclasses.replace(link, frames=InterruptedFrames(link.frames, after=25))

    spec = resolve_mission("residential-block", SMALL)
    with pytest.raises(KeyboardInterrupt):
        fly_mission(
            spec, tmp_path, lambda plan, out: InterruptedBackend(plan, out), mode="lockstep", progress=False
        )
    data = _result(tmp_path)
    # Interrupted, not crashed, and with what was gathered so far (issue 11: it used to say
    # landmarks_visited [], steps 0, frames_processed 0).
    assert data["status"] == "interrupted" and data["signal"] == "SIGINT" and not data["success"]
    assert data["reason"].startswith("interrupted by SIGINT in flight")
    assert data["landmarks_visited"] == ["r1c0"] and data["frames_processed"] >= 20
    assert data["optimal_steps"] == 1  # the plan was evaluated
    navigation = json.loads((tmp_path / "navigation.json").read_text())
    assert [t["target"] for t in navigation["transitions"]][:2] == ["taking_off", "confirming_start"]
    assert len(navigation["recognitions"]) >= 20
    assert (tmp_path / "trajectory.png").is_file() and (tmp_path / "ground_truth.csv").is_file()
    assert data["final_error_m"] is not None  # evaluated against the truth gathered so far
