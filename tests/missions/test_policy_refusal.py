"""Missions (the demo among them) refuse a DCQN policy that does not reach the goal from every start."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from uasnav.agent.checkpoint import save_checkpoint
from uasnav.agent.dcqn import Dcqn
from uasnav.agent.evaluation import EpisodeOutcome, EvaluationReport
from uasnav.agent.grid_env import GridEnvConfig
from uasnav.agent.landmark_images import from_world
from uasnav.agent.training import TrainingConfig
from uasnav.errors import CheckpointError
from uasnav.missions.agent_setup import build_policy, report_refusal
from uasnav.missions.plan import resolve_plan
from uasnav.missions.spec import resolve_mission
from uasnav.world.grid import LandmarkGrid


@pytest.fixture(scope="module")
def block_3x3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from uasnav.world import build_world, load_preset

    spec = load_preset("residential-block").replaced(
        area_width_m=120.0,
        area_height_m=90.0,
        grid={"rows": 3, "cols": 3, "spacing_east_m": 40.0, "spacing_north_m": 30.0},
        conditions=["reference"],
    )
    return Path(build_world(spec, tmp_path_factory.mktemp("block-3x3")))


def _mission(world_dir: Path, *extra: str):  # type: ignore[no-untyped-def]
    return resolve_mission(
        "residential-block", [f"world={world_dir}", "start=r2c2", "goal=r0c0", "seed=0", *extra]
    )


def _always_north(world_dir: Path, out: Path) -> Path:
    """A checkpoint whose greedy move is N at every landmark: from column 0 it arrives, elsewhere
    it bumps the north edge for ever (the issue's loop)."""
    from uasnav.world import load_world

    world = load_world(world_dir)
    config = TrainingConfig(env=GridEnvConfig(goal="r0c0"))
    net = Dcqn(config.network_config())
    with torch.no_grad():
        last = net.head[-1]
        last.weight.zero_()
        last.bias.copy_(torch.tensor([1.0, 0.0, 0.0, 0.0]))  # N, S, E, W
    images = from_world(world, config.env.observation_size_px)
    return save_checkpoint(out, net, config, world.grid, images, world=world)


def test_a_checkpoint_that_loops_from_some_starts_is_refused(block_3x3: Path, tmp_path: Path) -> None:
    checkpoint = _always_north(block_3x3, tmp_path / "north")
    plan = resolve_plan(_mission(block_3x3, f"policy.checkpoint={checkpoint}"))
    with pytest.raises(CheckpointError) as refused:
        build_policy(plan)
    message = str(refused.value)
    assert "does not reach the goal from 6 of 8 starts" in message
    assert "(r0c1, r0c2, r1c1, r1c2, r2c1, r2c2)" in message
    assert "policy.kind=oracle" in message and "--seed" in message


def test_a_freshly_trained_policy_that_fails_is_refused_and_not_cached(
    block_3x3: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from uasnav.agent import training

    monkeypatch.setenv("UASNAV_CACHE", str(tmp_path / "cache"))
    # One episode and no update: the untrained network (seed 0) does not reach r0c0 from every start.
    presets = dict(training.PRESETS)
    presets["paper"] = training.TrainingConfig(episodes=1, learning_starts=10_000)
    monkeypatch.setattr(training, "PRESETS", presets)
    plan = resolve_plan(_mission(block_3x3))
    with pytest.raises(
        CheckpointError, match=r"the DCQN trained for goal r0c0 \(seed 0\) does not reach the goal"
    ):
        build_policy(plan)
    policies = tmp_path / "cache" / "policies"
    assert not policies.exists() or not any(policies.iterdir())


def test_report_refusal_names_the_starts_and_passes_a_policy_that_arrives() -> None:
    grid = LandmarkGrid(rows=2, cols=2)

    def outcome(start: int, success: bool) -> EpisodeOutcome:
        return EpisodeOutcome(start, 0, 1 if success else 100, 1, success, 0 if success else 100, 40.0, 40.0)

    assert report_refusal(EvaluationReport(tuple(outcome(s, True) for s in (1, 2, 3))), grid) is None
    reason = report_refusal(EvaluationReport((outcome(1, True), outcome(2, False), outcome(3, True))), grid)
    assert reason is not None and "from 1 of 3 starts (r1c0)" in reason
