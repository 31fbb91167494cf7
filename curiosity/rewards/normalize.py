"""Intrinsic-reward normalisation as in the RND and ICM reference code (jcwleo, CleanRL): a
discounted running sum of intrinsic rewards per environment (``RewardForwardFilter``) whose
running variance (``RunningMeanStd``, updated once per rollout with the batch moments) divides
the intrinsic rewards. No centring, no clipping."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


class RunningMeanStd:
    """Running mean and variance of a stream of batches (parallel-moments update).

    Args:
        shape: Shape of one sample.
        epsilon: Initial pseudo-count.
    """

    def __init__(self, shape: tuple[int, ...] = (), epsilon: float = 1e-4) -> None:
        self.mean = np.zeros(shape, np.float64)
        self.var = np.ones(shape, np.float64)
        self.count = float(epsilon)

    def update(self, batch: NDArray[np.floating]) -> None:
        """Fold a batch of samples (first axis) into the moments."""
        batch = np.asarray(batch, np.float64)
        b_mean, b_var, b_count = batch.mean(axis=0), batch.var(axis=0), batch.shape[0]
        delta = b_mean - self.mean
        total = self.count + b_count
        self.mean = self.mean + delta * b_count / total
        m2 = self.var * self.count + b_var * b_count + delta**2 * self.count * b_count / total
        self.var = m2 / total
        self.count = total

    def state_dict(self) -> dict[str, Any]:
        return {"mean": self.mean.copy(), "var": self.var.copy(), "count": self.count}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.mean = np.asarray(state["mean"], np.float64)
        self.var = np.asarray(state["var"], np.float64)
        self.count = float(state["count"])


class IntrinsicNormalizer:
    """Divide intrinsic rewards by the running std of their discounted per-env sums.

    Args:
        n_envs: Parallel environments.
        gamma: Discount of the forward filter (the intrinsic gamma, 0.99).
    """

    def __init__(self, n_envs: int, gamma: float = 0.99) -> None:
        self.gamma = float(gamma)
        self.rewems = np.zeros(n_envs, np.float64)
        self.rms = RunningMeanStd()

    def __call__(self, rewards: NDArray[np.floating]) -> NDArray[np.float64]:
        """Normalise a rollout of intrinsic rewards, shape (steps, envs); updates the stats."""
        rewards = np.asarray(rewards, np.float64)
        filtered = np.empty_like(rewards)
        for t in range(rewards.shape[0]):
            self.rewems = self.rewems * self.gamma + rewards[t]
            filtered[t] = self.rewems
        self.rms.update(filtered.reshape(-1))
        return rewards / np.sqrt(self.rms.var + 1e-8)

    def state_dict(self) -> dict[str, Any]:
        return {"gamma": self.gamma, "rewems": self.rewems.copy(), "rms": self.rms.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.gamma = float(state["gamma"])
        self.rewems = np.asarray(state["rewems"], np.float64)
        self.rms.load_state_dict(state["rms"])
