"""The 3D scene in missions, sweeps and the vision benchmark (issue 14, phase 2).

* ``sim.scene`` is validated with the renderer and reaches the lockstep and SITL simulators
  (lockstep picks EGL/TinyRenderer for 3D: ``warp`` draws flat ground only);
* a lockstep mission over the 3D scene flies to its goal and says which scene it flew;
* a sweep's ``scenes`` axis doubles the runs and keeps flat and 3D apart in its table;
* ``uasnav bench vision --scene 3d`` renders its frames with the simulator's camera.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from mission_helpers import SMALL_MISSION, SMALL_MISSION_ANY_SCENE, use_shared_world_cache

from uasnav.errors import ConfigError
from uasnav.missions.spec import resolve_mission
from uasnav.missions.sweep import ConditionProduct, SweepSpec, expand_jobs, run_sweep


@pytest.fixture
def _cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    use_shared_world_cache(tmp_path_factory, monkeypatch)


def test_the_scene_is_a_sim_key_and_refuses_warp_with_3d() -> None:
    assert resolve_mission("residential-block").sim.scene == "auto"
    assert resolve_mission("residential-block", ["sim.scene=flat"]).sim.scene == "flat"
    assert resolve_mission("residential-block", ["sim.scene=3d"]).sim.scene == "3d"
    with pytest.raises(ConfigError, match=r"sim.renderer 'warp' draws flat ground only.*sim.scene"):
        resolve_mission("residential-block", ["sim.scene=3d", "sim.renderer=warp"])
    with pytest.raises(ConfigError, match="scene"):
        resolve_mission("residential-block", ["sim.scene=2.5d"])


@pytest.mark.usefixtures("_cache")
def test_lockstep_and_sitl_simulators_get_the_scene(tmp_path: Path) -> None:
    from uasnav.missions.lockstep import LockstepBackend
    from uasnav.missions.plan import resolve_plan
    from uasnav.missions.sim_process import mission_sim_config

    flat = resolve_plan(resolve_mission("residential-block", SMALL_MISSION), progress=False)
    config = LockstepBackend(flat, tmp_path).sim_config()
    assert (config.scene, config.renderer) == ("flat", "warp")  # the exact fast path of flat ground
    # The default (auto) is 3D on a procedural world, in lockstep and SITL alike ...
    default = resolve_plan(resolve_mission("residential-block", SMALL_MISSION_ANY_SCENE), progress=False)
    assert (LockstepBackend(default, tmp_path).sim_config().scene, default.spec.sim.scene) == ("3d", "auto")
    assert mission_sim_config(default, stream_port=0).scene == "3d"
    # ... and flat with the warp renderer asked for (it draws flat ground only).
    warp = resolve_plan(
        resolve_mission("residential-block", [*SMALL_MISSION_ANY_SCENE, "sim.renderer=warp"]), progress=False
    )
    assert (LockstepBackend(warp, tmp_path).sim_config().scene, mission_sim_config(warp).scene) == (
        "flat",
        "flat",
    )
    spec_3d = resolve_mission("residential-block", [*SMALL_MISSION, "sim.scene=3d"])
    plan_3d = resolve_plan(spec_3d, progress=False)
    backend = LockstepBackend(plan_3d, tmp_path)
    config = backend.sim_config()
    assert (config.scene, config.renderer) == ("3d", "auto")  # EGL, else TinyRenderer
    assert backend.report.extra["scene"] == "3d"
    egl = resolve_plan(
        resolve_mission("residential-block", [*SMALL_MISSION, "sim.scene=3d", "sim.renderer=egl"])
    )
    assert LockstepBackend(egl, tmp_path).sim_config().renderer == "egl"
    sitl = mission_sim_config(plan_3d, stream_port=0)
    assert (sitl.scene, sitl.renderer) == ("3d", "auto")


@pytest.mark.usefixtures("_cache")
def test_a_lockstep_mission_over_the_3d_scene_reaches_its_goal(tmp_path: Path) -> None:
    """The default scene of a procedural world is 3D: no sim.scene given."""
    from uasnav.missions.runner import run_mission

    spec = resolve_mission("residential-block", SMALL_MISSION_ANY_SCENE)
    result = run_mission(spec, tmp_path, mode="lockstep", progress=False)
    data = json.loads((tmp_path / "result.json").read_text())
    assert result.success, result.reason
    assert data["extra"]["scene"] == "3d"
    assert data["landmarks_visited"] == ["r1c0", "r0c0"]
    assert data["final_error_m"] < 3.0


def test_a_sweep_flies_each_cell_in_each_scene(tmp_path: Path) -> None:
    spec = SweepSpec(
        mission="residential-block",
        conditions=ConditionProduct(seasons=["spring", "winter-snow"], times_of_day=["noon"]),
        seeds=[0],
        scenes=["flat", "3d"],
        run_function="sweep_helpers:deterministic_run",
    )
    jobs = expand_jobs(spec)
    assert [(j.condition, j.scene) for j in jobs] == [
        ("spring-noon-clear", "flat"),
        ("spring-noon-clear", "3d"),
        ("winter-snow-noon-clear", "flat"),
        ("winter-snow-noon-clear", "3d"),
    ]
    assert len({j.job_id for j in jobs}) == 4
    assert jobs[1].mission_overrides()[-1] == "sim.scene=3d"
    # Without the axis, runs keep the ids (and resumable folders) they always had.
    assert expand_jobs(spec.replaced(scenes=None))[0].job_id == "spring-noon-clear__mission-pair__s0"
    summary = run_sweep(spec, tmp_path / "sweep")
    with (tmp_path / "sweep" / "sweep.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert sorted((r["condition"], r["scene"]) for r in rows) == sorted((j.condition, j.scene) for j in jobs)
    assert sorted((r["condition"], r["scene"]) for r in summary.table) == sorted(
        (j.condition, j.scene) for j in jobs
    )
    assert (tmp_path / "sweep" / "heatmap.png").stat().st_size > 1000
    with pytest.raises(ValueError, match="scenes"):
        spec.replaced(scenes=["flat", "2.5d"])


def test_bench_vision_renders_3d_frames_with_the_simulator(tiny_world, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from uasnav.cli import main

    args = [
        "bench",
        "vision",
        "--world",
        str(tiny_world.root),
        "--backends",
        "sift",
        "--conditions",
        "reference",
    ]
    args += ["--samples", "2", "--compass", "--altimeter", "--relocalise-every", "0", "--threads", "1"]
    assert main([*args, "--scene", "3d", "--out", str(tmp_path / "3d")]) == 0
    result = json.loads((tmp_path / "3d" / "result.json").read_text())
    assert result["metadata"]["scene"] == "3d"
    assert "3d scene" in (tmp_path / "3d" / "summary.md").read_text()
    assert main([*args, "--out", str(tmp_path / "flat")]) == 0
    assert json.loads((tmp_path / "flat" / "result.json").read_text())["metadata"]["scene"] == "flat"


def test_bench_vision_3d_needs_a_world(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from uasnav.cli import main

    code = main(
        [
            "bench",
            "vision",
            "--mosaic-a",
            "a.tif",
            "--mosaic-b",
            "b.tif",
            "--scene",
            "3d",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 2
    assert "--scene 3d renders a world's scene: give --world" in capsys.readouterr().err


def test_3d_bench_frames_match_the_camera_over_the_scene(tiny_world, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import numpy as np

    from uasnav.image_effects import apply_image_effects
    from uasnav.sim.world_scene import SceneFrames, SceneRenderer

    frames = SceneFrames(tiny_world, (96.0, 72.0), (640, 480), renderer="tiny", cache_root=tmp_path)
    try:
        assert frames.tile_altitude_m == pytest.approx(60.0, abs=0.01)
        one = frames(5.0, -3.0, 0.0, 1.1, "summer-noon-sensor", np.random.default_rng(4))
        two = frames(5.0, -3.0, 0.0, 1.1, "summer-noon-sensor", np.random.default_rng(4))
    finally:
        frames.close()
    assert np.array_equal(one, two), "byte-identical for a generator state"
    with SceneRenderer(
        tiny_world, "summer-noon-sensor", scene="3d", renderer="tiny", effects=False, cache_root=tmp_path
    ) as views:
        raw = views.view(5.0, -3.0, altitude_m=66.0)
    effects = tiny_world.resolve_condition("summer-noon-sensor").image
    expected = apply_image_effects(raw, effects, np.random.default_rng(4), order="bgr")
    assert np.array_equal(one, expected), "the benchmark's effects on the camera's own frame"


def test_bench_realism_has_3d_rows_for_every_matcher_with_a_recognition_rate(
    tiny_world, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    from uasnav.cli import main

    out = tmp_path / "realism-3d"
    args = ["bench", "realism", "--world", str(tiny_world.root), "--matchers", "sift,orb"]
    args += ["--conditions", "autumn-noon-clear", "--epochs", "0,2", "--frames", "3", "--renderer", "tiny"]
    assert main([*args, "--scene", "3d", "--out", str(out)]) == 0
    rows = json.loads((out / "result.json").read_text())["rows"]
    cells = {(r["matcher"], r["scene"], r["gap_years"]) for r in rows}
    for matcher in ("sift", "orb"):
        for scene in ("flat", "3d"):
            assert {(matcher, scene, 0), (matcher, scene, 2)} <= cells, (matcher, scene)
    for row in rows:
        assert row["condition"] == "autumn-noon-clear" and row["frames"] == 3
        assert 0.0 <= row["recognition_rate"] <= 1.0, "the default preset's rate is a column"
        assert row["baseline_median_inliers"] > 0
    table = (out / "table.md").read_text()
    assert "| 3d |" in table and "recognised per frame" in table
    # The ratio is always to the flat baseline (the map's own imagery, seen flat).
    baselines = {r["baseline_median_inliers"] for r in rows if r["matcher"] == "sift"}
    assert len(baselines) == 1


def test_bench_realism_3d_needs_a_world(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from uasnav.cli import main

    code = main(["bench", "realism", "--real", "a.tif", "b.tif", "--scene", "3d", "--out", str(tmp_path)])
    assert code == 2
    assert "--scene 3d renders a world's 3D scene: give --world" in capsys.readouterr().err
