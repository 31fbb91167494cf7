"""Torch threads per phase of a rollout."""

from __future__ import annotations

import torch
from stable_baselines3.common.callbacks import BaseCallback


class CollectionThreads(BaseCallback):
    """Torch uses ``collect`` threads while the rollout is collected and ``update`` threads for
    the updates between rollouts.

    While the batched vec env steps worlds on every core, a second torch thread in the policy's
    small forward passes only competes with the env's workers for a core (OpenMP threads spin
    after each parallel region); the updates, which run alone, still use every core.
    """

    def __init__(self, collect: int, update: int) -> None:
        super().__init__()
        self.collect = int(collect)
        self.update = int(update)

    def _on_rollout_start(self) -> None:
        torch.set_num_threads(self.collect)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        torch.set_num_threads(self.update)
