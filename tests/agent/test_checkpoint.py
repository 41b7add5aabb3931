"""Checkpoints: save -> load gives the same parameters and actions; bad checkpoints fail clearly."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from uasnav.agent.checkpoint import WEIGHTS_NAME, load_checkpoint, save_checkpoint, world_manifest_hash
from uasnav.agent.dcqn import Dcqn
from uasnav.agent.dcqn_policy import DcqnPolicy
from uasnav.agent.grid_env import GridEnvConfig
from uasnav.agent.landmark_images import synthetic_landmarks
from uasnav.agent.training import TrainingConfig
from uasnav.errors import CheckpointError
from uasnav.world.grid import LandmarkGrid

GRID = LandmarkGrid(rows=3, cols=4)
SIZE = (32, 24)
IMAGES = synthetic_landmarks(GRID, size_px=SIZE, seed=2)


class _Manifest:
    def __init__(self, name: str) -> None:
        self.name = name

    def model_dump(self, mode: str = "json") -> dict[str, object]:
        return {"name": self.name, "build_timings_s": {"all": 1.0}}


def _world(name: str = "block") -> SimpleNamespace:
    return SimpleNamespace(root=Path("/worlds") / name, manifest=_Manifest(name), grid=GRID)


def _saved(tmp_path: Path, *, goal_conditioned: bool = False) -> tuple[Path, Dcqn, TrainingConfig]:
    env = GridEnvConfig(
        goal=None if goal_conditioned else "r2c3",
        goal_conditioned=goal_conditioned,
        actions=8,
        observation_size_px=SIZE,
    )
    config = TrainingConfig(env=env, seed=4)
    torch.manual_seed(1)
    net = Dcqn(config.network_config())
    path = save_checkpoint(
        tmp_path / "ckpt", net, config, GRID, IMAGES, world=_world(), summary={"episodes": 3}
    )
    return path, net, config


@pytest.mark.parametrize("goal_conditioned", [False, True])
def test_round_trip_gives_identical_parameters_and_actions(tmp_path: Path, goal_conditioned: bool) -> None:
    path, net, config = _saved(tmp_path, goal_conditioned=goal_conditioned)
    loaded = load_checkpoint(path, world=_world())
    assert loaded.config == config and loaded.grid == GRID and loaded.summary == {"episodes": 3}
    np.testing.assert_array_equal(loaded.images_rgb, IMAGES.images_rgb)
    for (name_a, a), (name_b, b) in zip(
        net.state_dict().items(), loaded.net.state_dict().items(), strict=True
    ):
        assert name_a == name_b
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    goal = None if goal_conditioned else GRID.landmark("r2c3").index
    before = DcqnPolicy(net, IMAGES.images_rgb, config.env.directions, fixed_goal=goal)
    after = DcqnPolicy(loaded.net, loaded.images_rgb, config.env.directions, fixed_goal=goal)
    np.testing.assert_array_equal(before.greedy_actions(), after.greedy_actions())
    for cell in range(GRID.size):
        g = 0 if goal is None else goal
        assert before.act(cell, g) == after.act(cell, g)
        goal_image = IMAGES.images_rgb[g] if goal is None else None
        assert after.act_from_images(IMAGES.images_rgb[cell], goal_image) == after.act(cell, g)


def test_corrupted_weights(tmp_path: Path) -> None:
    path, _, _ = _saved(tmp_path)
    weights = bytearray((path / WEIGHTS_NAME).read_bytes())
    weights[len(weights) // 2] ^= 0xFF
    (path / WEIGHTS_NAME).write_bytes(bytes(weights))
    with pytest.raises(CheckpointError, match="corrupted or changed"):
        load_checkpoint(path)


def test_corrupted_or_missing_json(tmp_path: Path) -> None:
    path, _, _ = _saved(tmp_path)
    (path / "checkpoint.json").write_text('{"format": "uasnav.agent.checkpoint/1", "train', encoding="utf-8")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        load_checkpoint(path)
    with pytest.raises(CheckpointError, match="not a checkpoint folder"):
        load_checkpoint(tmp_path / "nowhere")


def test_weights_of_another_network_fail_strict_loading(tmp_path: Path) -> None:
    path, _, _ = _saved(tmp_path)
    other, _, _ = _saved(tmp_path / "other", goal_conditioned=True)  # a wider head: shapes differ
    shutil.copy(other / WEIGHTS_NAME, path / WEIGHTS_NAME)
    meta = json.loads((path / "checkpoint.json").read_text())
    meta["weights_sha256"] = json.loads((other / "checkpoint.json").read_text())["weights_sha256"]
    (path / "checkpoint.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="do not fit the network"):
        load_checkpoint(path)


def test_extra_key_fails_strict_loading(tmp_path: Path) -> None:
    import hashlib
    import io

    path, net, _ = _saved(tmp_path)
    state = dict(net.state_dict())
    state["head.9.weight"] = torch.zeros(1)
    buffer = io.BytesIO()
    torch.save(state, buffer)
    (path / WEIGHTS_NAME).write_bytes(buffer.getvalue())
    meta = json.loads((path / "checkpoint.json").read_text())
    meta["weights_sha256"] = hashlib.sha256(buffer.getvalue()).hexdigest()
    (path / "checkpoint.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="Unexpected key"):
        load_checkpoint(path)


def test_mismatched_world_and_grid(tmp_path: Path) -> None:
    path, _, _ = _saved(tmp_path)
    assert world_manifest_hash(_world("block")) != world_manifest_hash(_world("other"))
    with pytest.raises(CheckpointError, match="retrain on this world"):
        load_checkpoint(path, world=_world("other"))
    with pytest.raises(CheckpointError, match="asked to use it on"):
        load_checkpoint(path, grid=LandmarkGrid(rows=4, cols=3))


def test_changed_landmark_images(tmp_path: Path) -> None:
    path, _, _ = _saved(tmp_path)
    images = IMAGES.images_rgb.copy()
    images[0, 0, 0, 0] ^= 1
    np.savez_compressed(path / "landmarks.npz", images_rgb=images)
    with pytest.raises(CheckpointError, match="changed since training"):
        load_checkpoint(path)


def test_world_hash_reads_the_manifest_file_and_ignores_timings(tmp_path: Path) -> None:
    def world_with(content: dict[str, object]) -> SimpleNamespace:
        root = tmp_path / str(len(list(tmp_path.iterdir())))
        root.mkdir()
        (root / "world.json").write_text(json.dumps(content), encoding="utf-8")
        return SimpleNamespace(root=root, manifest=_Manifest("ignored when the file exists"), grid=GRID)

    a = world_with({"name": "block", "seed": 0, "build_timings_s": {"all": 1.0}})
    b = world_with({"seed": 0, "name": "block", "build_timings_s": {"all": 9.0}})
    c = world_with({"name": "block", "seed": 1})
    assert world_manifest_hash(a) == world_manifest_hash(b) != world_manifest_hash(c)
