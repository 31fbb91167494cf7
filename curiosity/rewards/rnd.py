"""Random Network Distillation (Burda et al., ICLR 2019).

A fixed random target network and a trained predictor embed the next observation; the
intrinsic reward is ``0.5 * ||f_hat(s') - f(s')||^2`` (CleanRL / jcwleo). Observations are
whitened by a running mean/std (updated every rollout, clipped to [-5, 5]); the predictor is
trained on a random ``update_proportion`` = 25% of each minibatch. The target is the conv
stack + 512 linear; the predictor the conv stack + 512-512-512 (ReLU), orthogonal init.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from curiosity.rewards.encoders import as_input, encoder
from curiosity.rewards.normalize import RunningMeanStd


def _orthogonal(module: nn.Module) -> None:
    for layer in module.modules():
        if isinstance(layer, (nn.Conv2d, nn.Linear)):
            nn.init.orthogonal_(layer.weight, gain=np.sqrt(2))
            assert layer.bias is not None  # every layer here has a bias
            nn.init.zeros_(layer.bias)


class RND(nn.Module):
    """Target, predictor, observation statistics and optimiser.

    Args:
        obs_shape: Observation shape.
        features: Embedding size.
        update_proportion: Fraction of each minibatch the predictor learns from.
        lr: Adam learning rate.
    """

    def __init__(
        self,
        obs_shape: tuple[int, ...],
        features: int = 512,
        update_proportion: float = 0.25,
        lr: float = 1e-4,
    ) -> None:
        super().__init__()
        self.update_proportion = float(update_proportion)
        self.target = encoder(obs_shape, features)
        self.predictor = nn.Sequential(
            encoder(obs_shape, 512),
            nn.ReLU(),
            nn.Linear(512, 512),
            nn.ReLU(),
            nn.Linear(512, features),
        )
        _orthogonal(self.target)
        _orthogonal(self.predictor)
        for p in self.target.parameters():
            p.requires_grad_(False)
        self.obs_rms = RunningMeanStd(shape=tuple(obs_shape))
        self.optimizer = torch.optim.Adam(self.predictor.parameters(), lr=lr, fused=True)

    def observe(self, next_obs: torch.Tensor) -> None:
        """Fold a rollout's next observations into the whitening statistics."""
        self.obs_rms.update(as_input(next_obs).cpu().numpy())

    def _whiten(self, obs: torch.Tensor) -> torch.Tensor:
        mean = torch.as_tensor(self.obs_rms.mean, dtype=torch.float32, device=obs.device)
        std = torch.as_tensor(np.sqrt(self.obs_rms.var), dtype=torch.float32, device=obs.device)
        return ((as_input(obs) - mean) / (std + 1e-8)).clamp(-5.0, 5.0)

    def _error(self, next_obs: torch.Tensor) -> torch.Tensor:
        x = self._whiten(next_obs)
        return 0.5 * (self.predictor(x) - self.target(x)).pow(2).sum(dim=1)

    @torch.no_grad()
    def reward(
        self, obs: torch.Tensor, next_obs: torch.Tensor, actions: torch.Tensor
    ) -> NDArray[np.float64]:
        """Per-transition intrinsic reward (before normalisation)."""
        return self._error(next_obs).double().cpu().numpy()

    def update(
        self, obs: torch.Tensor, next_obs: torch.Tensor, actions: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """One predictor step on a random ``update_proportion`` of the minibatch; returns the
        loss (a detached scalar)."""
        error = self._error(next_obs)
        mask = (torch.rand(error.shape[0], device=error.device) < self.update_proportion).float()
        loss = (error * mask).sum() / mask.sum().clamp(min=1.0)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return {"rnd/predictor_loss": loss.detach()}

    def extra_state(self) -> dict[str, Any]:
        return {"optimizer": self.optimizer.state_dict(), "obs_rms": self.obs_rms.state_dict()}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        self.optimizer.load_state_dict(state["optimizer"])
        self.obs_rms.load_state_dict(state["obs_rms"])
