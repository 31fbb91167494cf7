"""The intrinsic critic V_int of two-stream GAE (``--gae two-stream``, RND-style).

SB3's policy keeps its one value head for the extrinsic stream; V_int is a separate network
with its own Adam, built like the policy's value path: SB3's features extractor (``NatureCNN``
on pixels, which are scaled to [0, 1] as the policy scales them; the flattened observation on
state), one ``hidden``-wide Tanh layer and a linear output, initialised as SB3 initialises the
policy (orthogonal, gain sqrt(2), the output gain 1, biases 0). It shares no weights with the
policy, so its training never touches the policy's optimiser or value loss.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import is_image_space, preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor, NatureCNN
from torch import nn

CHUNK = 1024
"""Observations per forward pass when valuing a whole rollout."""


class IntrinsicCritic(nn.Module):
    """V_int: the value of the (non-episodic) intrinsic return, trained by MSE.

    Args:
        observation_space: The policy's observation space (after SB3's image transpose).
        hidden: Width of the hidden layer (the run's ``hidden``, as the policy's value head).
        lr: Adam learning rate (the run's).
        max_grad_norm: Gradient-norm clip of each update (the run's, as PPO's).
        device: Where the critic lives (with the policy).
        seed: Seed of its initial weights (drawn from a forked RNG: the global torch RNG is left
            as it was).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        hidden: int,
        *,
        lr: float,
        max_grad_norm: float,
        device: str | torch.device = "cpu",
        seed: int = 0,
    ) -> None:
        super().__init__()
        assert isinstance(observation_space, spaces.Box)  # the run's pixels or object centres
        self.observation_space = observation_space
        self.max_grad_norm = float(max_grad_norm)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            features: BaseFeaturesExtractor = (
                NatureCNN(observation_space, features_dim=512)
                if is_image_space(observation_space)
                else FlattenExtractor(observation_space)
            )
            self.features = features
            self.hidden = nn.Sequential(nn.Linear(features.features_dim, hidden), nn.Tanh())
            self.head = nn.Linear(hidden, 1)
            for module, gain in (
                (self.features, np.sqrt(2)),
                (self.hidden, np.sqrt(2)),
                (self.head, 1.0),
            ):
                module.apply(partial(ActorCriticPolicy.init_weights, gain=gain))
        self.to(device)
        self.device = torch.device(device)
        self.optimizer = torch.optim.Adam(self.parameters(), lr=lr, fused=True)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Values of a batch of raw observations (as the rollout buffer holds them), (batch,)."""
        x = preprocess_obs(obs, self.observation_space, normalize_images=True)
        assert isinstance(x, torch.Tensor)  # a Box space
        return self.head(self.hidden(self.features(x))).squeeze(-1)

    @torch.no_grad()
    def values(self, obs: np.ndarray) -> np.ndarray:
        """Values of observations of any leading shape (e.g. (steps, envs, *obs)), as float32
        numpy of that leading shape."""
        lead = obs.shape[: obs.ndim - len(self.observation_space.shape)]
        flat = torch.as_tensor(obs, device=self.device).reshape(-1, *self.observation_space.shape)
        out = [self(flat[i : i + CHUNK]) for i in range(0, flat.shape[0], CHUNK)]
        return torch.cat(out).cpu().numpy().astype(np.float32).reshape(lead)

    def fit(self, obs: np.ndarray, returns: np.ndarray, n_epochs: int, batch_size: int) -> float:
        """Train on (observation, intrinsic return) pairs for ``n_epochs`` passes of shuffled
        minibatches (PPO's schedule; the order drawn from the global torch RNG).

        Args:
            obs: Observations, (..., *obs_shape).
            returns: Their intrinsic returns, of the observations' leading shape.
            n_epochs: Passes over the data.
            batch_size: Minibatch size.

        Returns:
            The mean MSE of the minibatches (before each step).
        """
        x = torch.as_tensor(obs, device=self.device).reshape(-1, *self.observation_space.shape)
        y = torch.as_tensor(returns, device=self.device, dtype=torch.float32).reshape(-1)
        parameters = list(self.parameters())  # listed once, not walked at every clip
        losses = []
        for _ in range(int(n_epochs)):
            order = torch.randperm(x.shape[0])
            for i in range(0, x.shape[0], int(batch_size)):
                idx = order[i : i + int(batch_size)].to(self.device)
                loss = nn.functional.mse_loss(self(x[idx]), y[idx])
                self.optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(parameters, self.max_grad_norm)
                self.optimizer.step()
                losses.append(loss.detach())
        return float(np.mean(torch.stack(losses).tolist()))  # read back once

    def checkpoint_state(self) -> dict[str, Any]:
        """Weights and optimiser state (what a checkpoint saves)."""
        return {"weights": self.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_checkpoint_state(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`checkpoint_state`."""
        self.load_state_dict(state["weights"])
        self.optimizer.load_state_dict(state["optimizer"])
