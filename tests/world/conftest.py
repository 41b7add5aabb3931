"""Fixtures of the world tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from world_helpers import NAIP_2016, NAIP_2020


@pytest.fixture
def naip_2016() -> Path:
    if not NAIP_2016.is_file():
        pytest.skip(
            f"real NAIP imagery not found at {NAIP_2016.resolve()} (the shared data folder is absent)"
        )
    return NAIP_2016


@pytest.fixture
def naip_2020() -> Path:
    if not NAIP_2020.is_file():
        pytest.skip(
            f"real NAIP imagery not found at {NAIP_2020.resolve()} (the shared data folder is absent)"
        )
    return NAIP_2020
