"""Intrinsic Curiosity Module (Pathak et al., ICML 2017).

Features phi(s) from an encoder; an inverse model predicts the action from (phi(s), phi(s'));
a forward model predicts phi(s') from (phi(s), a). The intrinsic reward is the forward model's
error, ``eta * mean_k (phi_hat(s')_k - phi(s')_k)^2`` (eta = 1 as in the authors' and jcwleo's
PPO code, with the reward normalised afterwards). Loss ``(1 - beta) L_inverse + beta L_forward``
with beta = 0.2 (Pathak et al.). The forward model is a plain two-layer MLP: the residual blocks
of jcwleo's code (copied by the authors) were never registered nor trained.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import nn

from curiosity.rewards.encoders import as_input, encoder


class ICM(nn.Module):
    """The module and its optimiser.

    Args:
        obs_shape: Observation shape (CHW images or a flat vector).
        n_actions: Discrete actions.
        features: Feature size (512 as in the reference code).
        eta: Reward scale.
        beta: Forward-loss weight.
        lr: Adam learning rate.
    """

    def __init__(
        self,
        obs_shape: tuple[int, ...],
        n_actions: int,
        features: int = 512,
        eta: float = 1.0,
        beta: float = 0.2,
        lr: float = 1e-4,
    ) -> None:
        super().__init__()
        self.n_actions = int(n_actions)
        self.eta, self.beta = float(eta), float(beta)
        self.phi = encoder(obs_shape, features)
        self.inverse = nn.Sequential(
            nn.Linear(2 * features, 512), nn.ReLU(), nn.Linear(512, n_actions)
        )
        self.forward_model = nn.Sequential(
            nn.Linear(features + n_actions, 512), nn.LeakyReLU(), nn.Linear(512, features)
        )
        self.optimizer = torch.optim.Adam(self.parameters(), lr=lr, fused=True)

    def _losses(
        self,
        obs: torch.Tensor,
        next_obs: torch.Tensor,
        actions: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        phi, phi_next = self.phi(as_input(obs)), self.phi(as_input(next_obs))
        onehot = F.one_hot(actions.long().view(-1), self.n_actions).float()
        predicted = self.forward_model(torch.cat([phi, onehot], dim=1))
        forward_error = 0.5 * (predicted - phi_next.detach()).pow(2).mean(dim=1)
        logits = self.inverse(torch.cat([phi, phi_next], dim=1))
        inverse_loss = F.cross_entropy(logits, actions.long().view(-1))
        return forward_error, forward_error.mean(), inverse_loss

    @torch.no_grad()
    def reward(
        self, obs: torch.Tensor, next_obs: torch.Tensor, actions: torch.Tensor
    ) -> NDArray[np.float64]:
        """Per-transition intrinsic reward (before normalisation)."""
        error, _, _ = self._losses(obs, next_obs, actions)
        return (self.eta * error).double().cpu().numpy()

    def update(
        self, obs: torch.Tensor, next_obs: torch.Tensor, actions: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """One gradient step on a minibatch; returns the losses (detached scalars, read back
        by the caller when it needs them)."""
        _, forward_loss, inverse_loss = self._losses(obs, next_obs, actions)
        loss = (1 - self.beta) * inverse_loss + self.beta * forward_loss
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return {
            "icm/forward_loss": forward_loss.detach(),
            "icm/inverse_loss": inverse_loss.detach(),
        }

    def extra_state(self) -> dict[str, Any]:
        return {"optimizer": self.optimizer.state_dict()}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        self.optimizer.load_state_dict(state["optimizer"])
