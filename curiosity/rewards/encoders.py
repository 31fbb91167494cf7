"""Feature encoders of observations for the curiosity modules.

Pixels: the conv stack of the authors' / jcwleo's ICM and of RND (8x8/4 -> 32, 4x4/2 -> 64,
3x3/1 -> 64; 1024 features at 64x64) and a linear layer. State vectors: a two-layer MLP.
"""

from __future__ import annotations

import torch
from torch import nn


def conv_trunk(channels: int, activation: type[nn.Module] = nn.LeakyReLU) -> nn.Sequential:
    """The three-layer conv stack, flattened."""
    return nn.Sequential(
        nn.Conv2d(channels, 32, 8, stride=4),
        activation(),
        nn.Conv2d(32, 64, 4, stride=2),
        activation(),
        nn.Conv2d(64, 64, 3, stride=1),
        activation(),
        nn.Flatten(),
    )


def encoder(obs_shape: tuple[int, ...], features: int, hidden: int = 256) -> nn.Module:
    """An encoder to ``features`` dims for CHW uint8 images or flat state vectors."""
    if len(obs_shape) == 3:
        trunk = conv_trunk(obs_shape[0])
        with torch.no_grad():
            flat = trunk(torch.zeros(1, *obs_shape)).shape[1]
        return nn.Sequential(trunk, nn.Linear(flat, features))
    return nn.Sequential(
        nn.Linear(int(obs_shape[0]), hidden),
        nn.LeakyReLU(),
        nn.Linear(hidden, hidden),
        nn.LeakyReLU(),
        nn.Linear(hidden, features),
    )


def as_input(obs: torch.Tensor) -> torch.Tensor:
    """Images (uint8) to floats in [0, 1]; state vectors unchanged."""
    return obs.float() / 255.0 if obs.dtype == torch.uint8 else obs.float()
