"""A trained DCQN as a :class:`~uasnav.agent.policy.Policy`.

It evaluates the network on the world's reference tiles once (a Q table over landmarks, and
goals when goal-conditioned), so ``act`` is a table look-up; :meth:`DcqnPolicy.act_from_images`
runs the network on arbitrary images instead.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import torch

from uasnav.agent.dcqn import Dcqn, images_to_tensor
from uasnav.agent.policy import check_index
from uasnav.errors import ConfigError
from uasnav.world.grid import Direction


class DcqnPolicy:
    """Greedy policy of a DCQN over a world's landmark tiles.

    Args:
        net: the trained network (put in eval mode here).
        images_rgb: ``[N, H, W, 3]`` uint8 reference tiles at the network's resolution.
        directions: the action set the network was trained with.
        fixed_goal: the goal index of a fixed-goal network (None when goal-conditioned).
    """

    def __init__(
        self,
        net: Dcqn,
        images_rgb: npt.NDArray[np.uint8],
        directions: Sequence[Direction],
        *,
        fixed_goal: int | None = None,
    ) -> None:
        if len(directions) != net.config.num_actions:
            raise ConfigError(
                f"{len(directions)} directions given for a network with {net.config.num_actions} actions"
            )
        if net.config.goal_conditioned == (fixed_goal is not None):
            raise ConfigError("give fixed_goal for a fixed-goal network and only for one")
        self.net = net.eval()
        self._directions = tuple(directions)
        self.fixed_goal = fixed_goal
        self.num_landmarks = int(images_rgb.shape[0])
        self._q_table = net.q_table(images_to_tensor(images_rgb)).numpy()

    @property
    def directions(self) -> tuple[Direction, ...]:
        return self._directions

    @property
    def q_table(self) -> npt.NDArray[np.float32]:
        """``[N, A]`` (fixed goal) or ``[N_goal, N, A]`` (goal-conditioned) Q-values."""
        return self._q_table

    def greedy_actions(self) -> npt.NDArray[np.int64]:
        """``[N]`` or ``[N_goal, N]`` greedy action indices (ties: lowest index)."""
        return np.argmax(self._q_table, axis=-1)

    def act(self, landmark_index: int, goal_index: int) -> Direction:
        cell = check_index("landmark_index", landmark_index, self.num_landmarks)
        goal = check_index("goal_index", goal_index, self.num_landmarks)
        if self.fixed_goal is not None:
            if goal != self.fixed_goal:
                raise ConfigError(
                    f"this policy was trained for the fixed goal {self.fixed_goal}, asked for goal {goal}: "
                    "train a goal-conditioned policy (uasnav train --goal-conditioned) for other goals"
                )
            q = self._q_table[cell]
        else:
            q = self._q_table[goal, cell]
        return self._directions[int(np.argmax(q))]

    @torch.no_grad()
    def act_from_images(
        self, observation_rgb: npt.NDArray[np.uint8], goal_rgb: npt.NDArray[np.uint8] | None = None
    ) -> Direction:
        """Greedy move from an observation tile ``[H, W, 3]`` (and goal tile, goal-conditioned)."""
        obs = images_to_tensor(np.asarray(observation_rgb)[None])
        goal = None if goal_rgb is None else images_to_tensor(np.asarray(goal_rgb)[None])
        q = self.net(obs, goal)
        return self._directions[int(torch.argmax(q[0]))]


__all__ = ["DcqnPolicy"]
