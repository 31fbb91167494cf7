"""Training the curiosity module (ICM or RND) on each rollout."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from curiosity.timing import timed
from curiosity.training.callbacks.rewards import IntrinsicReward


class TrainModule(BaseCallback):
    """Trains the module for ``n_epochs`` passes of shuffled minibatches over the rollout's
    transitions, after :class:`IntrinsicReward` computed their rewards with it.

    Args:
        module: ICM or RND (its ``update`` returns a dict of detached scalar loss tensors).
        reward: The callback that assembled the rollout's transitions (it runs before this one).
        n_epochs: Training epochs per rollout.
        batch_size: Minibatch size.

    Attributes:
        loss: Mean summed loss of the last rollout's minibatches (NaN before the first).
    """

    def __init__(self, module: Any, reward: IntrinsicReward, n_epochs: int, batch_size: int):
        super().__init__()
        self.module = module
        self.reward = reward
        self.n_epochs = int(n_epochs)
        self.batch_size = int(batch_size)
        self.loss = float("nan")

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        with timed("module_update"):
            self._update()

    def _update(self) -> None:
        obs, next_obs, actions = self.reward.take_transitions()
        steps: list[dict[str, torch.Tensor]] = []
        n = obs.shape[0]
        for _ in range(self.n_epochs):
            order = torch.randperm(n)
            for i in range(0, n, self.batch_size):
                idx = order[i : i + self.batch_size]
                steps.append(self.module.update(obs[idx], next_obs[idx], actions[idx]))
        # The losses stay tensors during the update and are read back once, at its end.
        names = list(steps[-1])
        values = torch.stack([torch.stack([s[k] for k in names]) for s in steps]).tolist()
        for key, value in zip(names, values[-1], strict=True):
            self.logger.record(key, value)
        self.loss = float(np.mean([sum(row) for row in values]))
