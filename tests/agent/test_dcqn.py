"""DCQN shapes, goal conditioning, and the Q table fast path against per-pair forward passes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uasnav.agent.dcqn import Dcqn, DcqnConfig, images_to_tensor
from uasnav.errors import ConfigError

torch.set_num_threads(1)


def _images(n: int, width: int = 32, height: int = 24) -> torch.Tensor:
    rng = np.random.default_rng(0)
    return images_to_tensor(rng.integers(0, 256, size=(n, height, width, 3), dtype=np.uint8))


def test_shapes_fixed_goal() -> None:
    torch.manual_seed(0)
    net = Dcqn(DcqnConfig(image_size_px=(32, 24), num_actions=4))
    x = _images(5)
    assert x.shape == (5, 3, 24, 32) and x.dtype == torch.uint8
    assert net(x).shape == (5, 4)
    assert net.embed(x).shape == (5, net.config.embedding_dim)
    assert net.q_table(x).shape == (5, 4)
    # uint8 input is scaled to [0, 1]: the same images as floats give the same Q-values.
    torch.testing.assert_close(net(x), net(x.float() / 255.0))


def test_goal_conditioned_q_table_equals_pairwise_forward() -> None:
    torch.manual_seed(0)
    net = Dcqn(DcqnConfig(image_size_px=(32, 24), num_actions=8, goal_conditioned=True)).eval()
    x = _images(6)
    table = net.q_table(x, chunk=7)  # a chunk that does not divide 36 exercises the split
    assert table.shape == (6, 6, 8)
    for g in range(6):
        with torch.no_grad():
            direct = net(x, x[g : g + 1].expand(6, -1, -1, -1))
        torch.testing.assert_close(table[g], direct, rtol=1e-5, atol=1e-6)
    # The goal matters: Q differs between goals for the same observation.
    assert not torch.allclose(table[0, 1], table[2, 1])


def test_wrong_inputs_are_clear_errors() -> None:
    net = Dcqn(DcqnConfig(image_size_px=(32, 24)))
    with pytest.raises(ConfigError, match="built for 32x24"):
        net(_images(2, width=64, height=48))
    with pytest.raises(ConfigError, match="fixed goal"):
        net(_images(2), _images(2))
    gc = Dcqn(DcqnConfig(image_size_px=(32, 24), goal_conditioned=True))
    with pytest.raises(ConfigError, match="goal-conditioned"):
        gc(_images(2))
    with pytest.raises(ConfigError, match="uint8"):
        images_to_tensor(np.zeros((2, 24, 32), dtype=np.uint8))
    with pytest.raises(ConfigError, match="same length"):
        Dcqn(DcqnConfig(channels=(8, 8), kernel_sizes=(3,), strides=(1,)))
