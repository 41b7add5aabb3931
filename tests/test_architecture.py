"""The import rule of docs/architecture.md: the agent, vision and world sides never import the
simulator (the same agent flies a real drone), and importing the package configures nothing."""

import subprocess
import sys

AGENT_SIDE = [
    "uasnav.agent.navigator",
    "uasnav.agent.mavsdk_vehicle",
    "uasnav.agent.sim_vehicle",
    "uasnav.agent.frame_source",
    "uasnav.agent.policy",
    "uasnav.agent.training",
    "uasnav.vision.recognizer",
    "uasnav.vision.relocalise",
    "uasnav.world.folder",
    "uasnav.world.builder",
]


def test_agent_vision_and_world_never_import_the_simulator() -> None:
    code = (
        "import importlib, sys\n"
        f"for name in {AGENT_SIDE!r}:\n"
        "    importlib.import_module(name)\n"
        "leaked = sorted(m for m in sys.modules if m == 'uasnav.sim' or m.startswith('uasnav.sim.') or m == 'pybullet')\n"
        "print(','.join(leaked))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert result.stdout.strip() == "", (
        f"simulator modules imported by the agent side: {result.stdout.strip()}"
    )


def test_importing_uasnav_configures_no_logging() -> None:
    code = (
        "import logging, uasnav, uasnav.agent, uasnav.vision, uasnav.world, uasnav.missions\n"
        "print(len(logging.getLogger().handlers))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert result.stdout.strip() == "0"
