"""The deep convolutional Q-network (DCQN): landmark image (and goal image) -> Q per action.

A small convolutional encoder maps each landmark tile to an embedding; a fully connected head
maps the embedding (fixed goal, the paper) or the pair of current and goal embeddings
(goal-conditioned) to one Q-value per action. The encoder is shared by the current and goal
images, so a goal-conditioned network learns one representation of "which landmark is this".

Shapes: images ``[B, 3, H, W]`` (uint8 0..255 or float already in 0..1), embeddings ``[B, D]``,
Q-values ``[B, A]``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import torch
from pydantic import Field
from torch import nn

from uasnav.config import FrozenModel
from uasnav.errors import ConfigError


class DcqnConfig(FrozenModel):
    """Architecture of the DCQN (everything needed to rebuild it from a checkpoint)."""

    image_size_px: tuple[int, int] = (64, 48)
    num_actions: int = Field(default=4, ge=1)
    goal_conditioned: bool = False
    # Nature-DQN-like strides (4, 2, 1): 64x48 -> 16x12 -> 8x6 -> 8x6, ~8 ms per update of 100 tiles on 2 cores.
    channels: tuple[int, ...] = (16, 32, 32)
    kernel_sizes: tuple[int, ...] = (8, 4, 3)
    strides: tuple[int, ...] = (4, 2, 1)
    embedding_dim: int = Field(default=128, ge=1)
    hidden_dim: int = Field(default=256, ge=1)


def images_to_tensor(images_rgb: npt.NDArray[np.uint8]) -> torch.Tensor:
    """``[B, H, W, 3]`` uint8 RGB (numpy) -> ``[B, 3, H, W]`` uint8 tensor (a copy)."""
    array = np.asarray(images_rgb)
    if array.dtype != np.uint8 or array.ndim != 4 or array.shape[-1] != 3:
        raise ConfigError(f"expected uint8 images [B, H, W, 3], got {array.dtype} {list(array.shape)}")
    return torch.from_numpy(np.array(array, copy=True)).permute(0, 3, 1, 2).contiguous()


class LandmarkEncoder(nn.Module):
    """Conv stack + linear: images ``[B, 3, H, W]`` -> embeddings ``[B, D]``."""

    def __init__(self, config: DcqnConfig) -> None:
        super().__init__()
        if not (len(config.channels) == len(config.kernel_sizes) == len(config.strides)):
            raise ConfigError(
                f"channels {config.channels}, kernel_sizes {config.kernel_sizes} and strides "
                f"{config.strides} must have the same length"
            )
        layers: list[nn.Module] = []
        in_channels = 3
        for out_channels, kernel, stride in zip(
            config.channels, config.kernel_sizes, config.strides, strict=True
        ):
            layers += [nn.Conv2d(in_channels, out_channels, kernel, stride, padding=kernel // 2), nn.ReLU()]
            in_channels = out_channels
        self.convs = nn.Sequential(*layers)
        width, height = config.image_size_px
        with torch.no_grad():
            flat = self.convs(torch.zeros(1, 3, height, width)).numel()
        self.project = nn.Sequential(nn.Flatten(), nn.Linear(flat, config.embedding_dim), nn.ReLU())
        self.image_size_px = config.image_size_px

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        if images.ndim != 4 or images.shape[1] != 3:
            raise ConfigError(f"encoder expects images [B, 3, H, W], got {list(images.shape)}")
        width, height = self.image_size_px
        if images.shape[2] != height or images.shape[3] != width:
            raise ConfigError(
                f"encoder was built for {width}x{height} images, got {images.shape[3]}x{images.shape[2]}: "
                "resize the observations to the network's image_size_px"
            )
        x = images.float() / 255.0 if images.dtype == torch.uint8 else images
        return self.project(self.convs(x - 0.5))


class Dcqn(nn.Module):
    """Q-network. ``forward(obs [B,3,H,W], goal [B,3,H,W] | None) -> q [B, A]``."""

    def __init__(self, config: DcqnConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = LandmarkEncoder(config)
        d = config.embedding_dim
        # Goal-conditioned: current, goal and their difference (a displacement-like feature).
        head_in = 3 * d if config.goal_conditioned else d
        self.head = nn.Sequential(
            nn.Linear(head_in, config.hidden_dim),
            nn.ReLU(),
            nn.Linear(config.hidden_dim, config.hidden_dim),
            nn.ReLU(),
            nn.Linear(config.hidden_dim, config.num_actions),
        )

    def embed(self, images: torch.Tensor) -> torch.Tensor:
        """``[B, 3, H, W]`` -> ``[B, D]``."""
        return self.encoder(images)  # type: ignore[no-any-return]

    def q_from_embeddings(
        self, obs_embedding: torch.Tensor, goal_embedding: torch.Tensor | None = None
    ) -> torch.Tensor:
        """``[B, D]`` (and goal ``[B, D]``) -> ``[B, A]``."""
        if self.config.goal_conditioned:
            if goal_embedding is None:
                raise ConfigError("this DCQN is goal-conditioned: pass the goal image / embedding too")
            features = torch.cat([obs_embedding, goal_embedding, obs_embedding - goal_embedding], dim=1)
        else:
            if goal_embedding is not None:
                raise ConfigError("this DCQN has a fixed goal: do not pass a goal image")
            features = obs_embedding
        return self.head(features)  # type: ignore[no-any-return]

    def forward(self, obs: torch.Tensor, goal: torch.Tensor | None = None) -> torch.Tensor:
        goal_embedding = None if goal is None else self.embed(goal)
        return self.q_from_embeddings(self.embed(obs), goal_embedding)

    @torch.no_grad()
    def q_table(self, images: torch.Tensor, *, chunk: int = 2048) -> torch.Tensor:
        """Q for every landmark (and goal) of a world: ``images [N, 3, H, W]`` ->
        ``[N, A]`` (fixed goal) or ``[N_goal, N, A]`` (goal-conditioned)."""
        embeddings = self.embed(images)
        if not self.config.goal_conditioned:
            return self.q_from_embeddings(embeddings)
        n = embeddings.shape[0]
        goals = embeddings.repeat_interleave(n, dim=0)
        obs = embeddings.repeat(n, 1)
        parts = [
            self.q_from_embeddings(obs[i : i + chunk], goals[i : i + chunk]) for i in range(0, n * n, chunk)
        ]
        return torch.cat(parts).reshape(n, n, -1)


__all__ = ["Dcqn", "DcqnConfig", "LandmarkEncoder", "images_to_tensor"]
