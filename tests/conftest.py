"""Fixtures shared by every test folder."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def tiny_world(tmp_path_factory: pytest.TempPathFactory):
    """A built 2 x 2 residential block (80 m x 60 m), reference condition only: a few seconds."""
    from uasnav.world import build_world, load_preset, load_world

    spec = load_preset("residential-block").replaced(
        area_width_m=80.0,
        area_height_m=60.0,
        grid={"rows": 2, "cols": 2, "spacing_east_m": 40.0, "spacing_north_m": 30.0},
        conditions=["reference"],
    )
    return load_world(build_world(spec, tmp_path_factory.mktemp("tiny-world")))
