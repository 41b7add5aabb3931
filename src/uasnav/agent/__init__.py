"""The agent side: grid environment, DCQN policy, navigator, vehicle adapters, frame sources.

Importing this package registers the Gymnasium environment ``uasnav/Grid-v0`` (entry point
:func:`uasnav.agent.grid_env.make_grid_env`, imported lazily by ``gymnasium.make``). That is the
only thing the import does.
"""

from __future__ import annotations

import gymnasium as _gym

GRID_ENV_ID = "uasnav/Grid-v0"

if GRID_ENV_ID not in _gym.registry:
    _gym.register(id=GRID_ENV_ID, entry_point="uasnav.agent.grid_env:make_grid_env")
