"""Returns and advantages recomputed after the rollout's rewards changed."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from curiosity.timing import timed

if TYPE_CHECKING:
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm


class RecomputeReturns(BaseCallback):
    """Recomputes the buffer's GAE at the end of each rollout (after the intrinsic reward was
    added to it).

    Args:
        episodic: Whether GAE stops at episode ends (False: non-episodic, as the authors' code:
            the timeout bootstrap SB3 added to truncated steps is collected during the rollout
            and taken back out; see :func:`recompute_returns`).
    """

    model: OnPolicyAlgorithm  # the PPO it is used with (SB3 types it as any BaseAlgorithm)

    def __init__(self, episodic: bool = True) -> None:
        super().__init__()
        self.episodic = bool(episodic)

    def _on_rollout_start(self) -> None:
        self._t = 0
        self._bootstrap: dict[tuple[int, int], float] = {}

    def _on_step(self) -> bool:
        if not self.episodic:
            infos, dones = self.locals["infos"], self.locals["dones"]
            for e, info in enumerate(infos):
                if dones[e] and info.get("TimeLimit.truncated", False):
                    self._bootstrap[(self._t, e)] = self._timeout_bootstrap(info)
        self._t += 1
        return True

    def _timeout_bootstrap(self, info: dict[str, Any]) -> float:
        """What SB3 adds to the reward of a truncated step: gamma * V(terminal observation)."""
        policy = self.model.policy
        terminal = policy.obs_to_tensor(info["terminal_observation"])[0]
        with torch.no_grad():
            value = policy.predict_values(terminal)[0]
        return float(self.model.gamma * value.item())

    def _on_rollout_end(self) -> None:
        with timed("gae"):
            self._recompute()

    def _recompute(self) -> None:
        recompute_returns(
            self.model.rollout_buffer,
            self.locals["values"],
            self.locals["dones"],
            episodic=self.episodic,
            bootstrap=self._bootstrap,
        )


def recompute_returns(
    buffer: Any,
    last_values: torch.Tensor,
    dones: np.ndarray,
    *,
    episodic: bool = True,
    bootstrap: dict[tuple[int, int], float] | None = None,
) -> None:
    """Recompute the buffer's GAE returns and advantages after its rewards changed.

    Args:
        buffer: SB3's ``RolloutBuffer`` (rewards, values, episode_starts filled in).
        last_values: Values of the observations after the rollout's last step.
        dones: Dones of the rollout's last step.
        episodic: Stop at episode ends (SB3). False: ignore every done, as the authors' code;
            ``bootstrap`` (``(t, env) -> gamma * V(terminal obs)`` that SB3 added to truncated
            steps) is then subtracted from the rewards, because the return continues into the
            next episode instead.
        bootstrap: See ``episodic``.
    """
    if episodic:
        buffer.compute_returns_and_advantage(last_values=last_values, dones=dones)
        return
    for (t, e), value in (bootstrap or {}).items():
        buffer.rewards[t, e] -= value
    starts = buffer.episode_starts.copy()
    buffer.episode_starts[:] = 0.0
    buffer.compute_returns_and_advantage(last_values=last_values, dones=np.zeros_like(dones))
    buffer.episode_starts[:] = starts


def continuing_gae(
    rewards: np.ndarray,
    values: np.ndarray,
    last_values: np.ndarray,
    gamma: float,
    gae_lambda: float,
) -> tuple[np.ndarray, np.ndarray]:
    """GAE of a continuing stream (no episode ends): advantages and lambda-returns.

    Args:
        rewards: Rewards, (steps, envs).
        values: Values of each step's observation, (steps, envs).
        last_values: Values of the observations after the last step, (envs,).
        gamma: Discount.
        gae_lambda: GAE lambda.

    Returns:
        (advantages, returns), each (steps, envs) float32; returns = advantages + values.
    """
    rewards = np.asarray(rewards, np.float32)
    values = np.asarray(values, np.float32)
    advantages = np.zeros_like(rewards)
    next_values = np.asarray(last_values, np.float32).reshape(rewards.shape[1:])
    last = np.zeros_like(next_values)
    for t in reversed(range(rewards.shape[0])):
        delta = rewards[t] + gamma * next_values - values[t]
        last = delta + gamma * gae_lambda * last
        advantages[t] = last
        next_values = values[t]
    return advantages, advantages + values


def two_stream_returns(
    buffer: Any,
    last_values: torch.Tensor,
    dones: np.ndarray,
    int_rewards: np.ndarray,
    int_values: np.ndarray,
    int_last_values: np.ndarray,
) -> np.ndarray:
    """Two-stream GAE (RND): the buffer's advantages become A_ext + A_int, its returns R_ext.

    The extrinsic stream is SB3's own episodic GAE on the buffer's rewards (true dones; SB3's
    bootstrap of truncated steps kept) and its values (V_ext); the intrinsic stream is
    continuing (:func:`continuing_gae`: every done ignored and no truncation bootstrap, since the
    intrinsic return runs on into the next episode) on the intrinsic critic's values.

    Args:
        buffer: SB3's ``RolloutBuffer`` (extrinsic rewards, values, episode_starts filled in).
        last_values: V_ext of the observations after the rollout's last step.
        dones: Dones of the rollout's last step.
        int_rewards: The intrinsic rewards (``int_coef`` x normalised), (steps, envs).
        int_values: V_int of each step's observation, (steps, envs).
        int_last_values: V_int of the observations after the last step, (envs,).

    Returns:
        The intrinsic returns R_int (V_int's regression targets), (steps, envs).
    """
    buffer.compute_returns_and_advantage(last_values=last_values, dones=dones)
    int_advantages, int_returns = continuing_gae(
        int_rewards, int_values, int_last_values, buffer.gamma, buffer.gae_lambda
    )
    buffer.advantages += int_advantages
    return int_returns
