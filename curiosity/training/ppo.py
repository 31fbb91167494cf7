"""PPO with stable-baselines3's update, without its per-minibatch overhead.

The studies train with the authors' minibatch of 16: 192 Adam steps per 1,024-step rollout,
each on matrices of 16 rows, where SB3's ``PPO.train`` spends most of a step outside the
mathematics: it converts every minibatch from numpy again, walks the policy's modules for its
parameters at every gradient clip, builds a distribution object per minibatch and reads five
scalars back per step for logging. :class:`LeanPPO` overrides only ``train``; every operation
that touches the numbers is SB3's, in SB3's order, with SB3's random permutations (drawn from
numpy's global RNG, as ``RolloutBuffer.get`` draws them), so a run is the same bit for bit
(``tests/training/test_lean_updates.py`` checks weights, optimiser state and logged losses):

* the rollout buffer is flattened as SB3 flattens it and put into tensors once per rollout;
  each minibatch is gathered from them with the same indices;
* the action distribution's log-probabilities and entropy are computed with the operations of
  ``torch.distributions.Categorical`` (normalised logits, gather, clamp, softmax), in the order
  SB3 calls them, without building the object;
* the parameters to clip are listed once; the logged losses stay tensors until the update ends.

Settings the fast path does not cover (a non-discrete action space, a clipped value function,
``target_kl``, dict observations, a policy with separate feature extractors) fall back to SB3's
own ``train``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F

from curiosity.timing import timed

BUFFER_FIELDS: tuple[str, ...] = (
    "observations",
    "actions",
    "values",
    "log_probs",
    "advantages",
    "returns",
)
"""The rollout buffer's arrays that SB3's ``RolloutBuffer.get`` flattens, in its order."""


def flattened_buffer(buffer: Any, device: torch.device) -> dict[str, torch.Tensor]:
    """The rollout buffer's arrays as tensors of ``(steps * envs, ...)`` rows, flattened in place
    exactly as ``RolloutBuffer.get`` flattens them (so the buffer is left as SB3 leaves it)."""
    if not buffer.generator_ready:
        for name in BUFFER_FIELDS:
            buffer.__dict__[name] = buffer.swap_and_flatten(buffer.__dict__[name])
        buffer.generator_ready = True
    return {name: torch.as_tensor(buffer.__dict__[name], device=device) for name in BUFFER_FIELDS}


def normalised_logits(logits: torch.Tensor) -> torch.Tensor:
    """``Categorical(logits=logits).logits``: the logits less their log-sum-exp."""
    return logits - logits.logsumexp(dim=-1, keepdim=True)


def categorical_log_prob(normalised: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """``Categorical.log_prob`` of ``actions``, by its operations."""
    index, log_pmf = torch.broadcast_tensors(actions.long().unsqueeze(-1), normalised)
    return log_pmf.gather(-1, index[..., :1]).squeeze(-1)


def categorical_entropy(normalised: torch.Tensor) -> torch.Tensor:
    """``Categorical.entropy``, by its operations in its order (the clamp before the softmax of
    its lazy ``probs``)."""
    clamped = torch.clamp(normalised, min=torch.finfo(normalised.dtype).min)
    return -(clamped * F.softmax(normalised, dim=-1)).sum(-1)


class LeanPPO(PPO):
    """SB3's PPO, with :meth:`train` doing SB3's update with less work per minibatch."""

    def _lean(self) -> bool:
        """Whether this PPO's settings are those the fast update reproduces exactly."""
        policy = self.policy
        return (
            isinstance(self.action_space, spaces.Discrete)
            and isinstance(policy, ActorCriticPolicy)
            and policy.share_features_extractor
            and self.clip_range_vf is None
            and self.target_kl is None
            and not isinstance(self.observation_space, spaces.Dict)
        )

    def _evaluate(
        self, obs: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``policy.evaluate_actions`` (values, log-probabilities, entropy) without building
        the distribution object."""
        # The operations are SB3's in SB3's order: the order in which autograd accumulates the
        # gradients of a tensor used twice (the normalised logits) follows it.
        policy = self.policy
        features = policy.extract_features(obs)
        latent_pi, latent_vf = policy.mlp_extractor(features)
        normalised = normalised_logits(policy.action_net(latent_pi))
        log_prob = categorical_log_prob(normalised, actions)
        values = policy.value_net(latent_vf)
        return values, log_prob, categorical_entropy(normalised)

    def collect_rollouts(self, *args: Any, **kwargs: Any) -> bool:
        """SB3's collection of a rollout (timed as ``collect``, for the benchmark)."""
        with timed("collect"):
            return super().collect_rollouts(*args, **kwargs)

    def train(self) -> None:
        """One PPO update on the rollout buffer (SB3's ``PPO.train``, same results)."""
        with timed("ppo_update"):
            self._train()

    def _train(self) -> None:
        if not self._lean():
            super().train()
            return
        policy = self.policy
        policy.set_training_mode(True)
        self._update_learning_rate(policy.optimizer)
        schedule = self.clip_range  # a float until _setup_model makes it a schedule
        assert callable(schedule)
        clip_range = schedule(self._current_progress_remaining)
        buffer = self.rollout_buffer
        data = flattened_buffer(buffer, self.device)
        # RolloutBuffer's samples flatten these (SB3's (n, 1) arrays to (n,))
        for name in ("values", "log_probs", "advantages", "returns"):
            data[name] = data[name].flatten()
        actions = data["actions"].long().flatten()
        size = buffer.buffer_size * buffer.n_envs
        batch = int(self.batch_size)
        parameters = list(policy.parameters())
        logged: dict[str, list[torch.Tensor]] = {"pg": [], "value": [], "entropy": [], "clip": []}
        kl: list[torch.Tensor] = []
        loss = torch.zeros(())
        for _ in range(self.n_epochs):
            kl = []
            order = np.random.permutation(size)  # RolloutBuffer.get's draw
            for start in range(0, size, batch):
                index = torch.as_tensor(order[start : start + batch], device=self.device)
                values, log_prob, entropy = self._evaluate(
                    data["observations"].index_select(0, index), actions.index_select(0, index)
                )
                values = values.flatten()
                advantages = data["advantages"].index_select(0, index)
                if self.normalize_advantage and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                old_log_prob = data["log_probs"].index_select(0, index)
                ratio = torch.exp(log_prob - old_log_prob)
                policy_loss_1 = advantages * ratio
                policy_loss_2 = advantages * torch.clamp(ratio, 1 - clip_range, 1 + clip_range)
                policy_loss = -torch.min(policy_loss_1, policy_loss_2).mean()
                value_loss = F.mse_loss(data["returns"].index_select(0, index), values)
                entropy_loss = -torch.mean(entropy)
                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
                with torch.no_grad():
                    logged["pg"].append(policy_loss.detach())
                    logged["clip"].append(torch.mean((torch.abs(ratio - 1) > clip_range).float()))
                    logged["value"].append(value_loss.detach())
                    logged["entropy"].append(entropy_loss.detach())
                    log_ratio = log_prob - old_log_prob
                    kl.append(torch.mean((torch.exp(log_ratio) - 1) - log_ratio))
                policy.optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(parameters, self.max_grad_norm)
                policy.optimizer.step()
            self._n_updates += 1
        self._record(logged, kl, loss, clip_range)

    def _record(
        self,
        logged: dict[str, list[torch.Tensor]],
        kl: list[torch.Tensor],
        loss: torch.Tensor,
        clip_range: float,
    ) -> None:
        """SB3's ``train/`` scalars, from the update's tensors read back once."""
        means = {k: float(np.mean(torch.stack(v).tolist())) for k, v in logged.items()}
        buffer = self.rollout_buffer
        explained = explained_variance(buffer.values.flatten(), buffer.returns.flatten())
        self.logger.record("train/entropy_loss", means["entropy"])
        self.logger.record("train/policy_gradient_loss", means["pg"])
        self.logger.record("train/value_loss", means["value"])
        self.logger.record("train/approx_kl", np.mean(torch.stack(kl).cpu().numpy()))
        self.logger.record("train/clip_fraction", means["clip"])
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
