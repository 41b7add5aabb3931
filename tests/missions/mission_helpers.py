"""What the end-to-end mission tests share: the small block and one world cache per session."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

#: a 3 x 3 block, one step north; the vehicle climbs and descends at 3 m/s so a mission takes well
#: under a minute of simulated time
SMALL_MISSION_ANY_SCENE = [
    "world_overrides={area_width_m: 120.0, area_height_m: 90.0, grid: {rows: 3, cols: 3}}",
    "start=r1c0",
    "goal=r0c0",
    "policy.kind=oracle",
    "time_limit_s=240",
    "sim.params={COM_OBL_RC_ACT: 4, MPC_TKO_SPEED: 3.0, MPC_Z_VEL_MAX_DN: 3.0, MPC_LAND_SPEED: 1.5}",
]
#: ... over the flat mosaic: the tests of the mission flow, signals and results keep the exact
#: ``warp`` fast path (about 10x cheaper per lockstep frame); the default scene (``auto``: 3D on
#: this procedural world) is flown by tests/missions/test_scene_missions.py.
SMALL_MISSION = [*SMALL_MISSION_ANY_SCENE, "sim.scene=flat"]


def use_shared_world_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    """Point UASNAV_CACHE at one cache for the session (``UASNAV_TEST_CACHE`` when set): the block is built once."""
    root = Path(os.environ.get("UASNAV_TEST_CACHE", str(tmp_path_factory.getbasetemp() / "uasnav-cache")))
    monkeypatch.setenv("UASNAV_CACHE", str(root))
