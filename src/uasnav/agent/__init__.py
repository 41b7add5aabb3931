"""The agent, in two halves that share only the landmark grid.

* **Flying side** (imports neither gymnasium nor torch, so that it runs on a drone's companion
  computer): :mod:`~uasnav.agent.navigator` (the state machine), :mod:`~uasnav.agent.estimator`
  (where the vehicle is), :mod:`~uasnav.agent.arrival` (when it is over a landmark),
  :mod:`~uasnav.agent.sighting` (what it needs from recognition and the policy),
  :mod:`~uasnav.agent.safety` (its own caps) and :mod:`~uasnav.agent.vision_link` (recognition by
  :mod:`uasnav.vision`).
* **Training side**: :mod:`~uasnav.agent.grid_env` (the Gymnasium environment ``uasnav/Grid-v0``,
  registered when that module is imported), :mod:`~uasnav.agent.dcqn`,
  :mod:`~uasnav.agent.replay`, :mod:`~uasnav.agent.training`, :mod:`~uasnav.agent.evaluation`,
  :mod:`~uasnav.agent.checkpoint` and :mod:`~uasnav.agent.policy` (a trained network, or the grid's
  shortest path, as the direction policy the navigator asks; imports torch).

Importing this package does nothing.
"""
