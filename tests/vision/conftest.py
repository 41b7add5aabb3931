"""Fixtures of the vision tests (the synthetic world lives in vision_synthetic.py)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import NDArray
from vision_synthetic import SmallWorld, make_small_world


@pytest.fixture(scope="session")
def small_world() -> SmallWorld:
    return make_small_world()


@pytest.fixture(scope="session")
def tile_loader(small_world: SmallWorld) -> Callable[[str], NDArray[np.uint8]]:
    return small_world.tile
