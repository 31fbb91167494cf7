"""Stopping a training run on SIGINT or SIGTERM at its next safe point: the start of a rollout,
where the policy has just been updated and a checkpoint holds everything (see
:mod:`curiosity.stopping`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from curiosity.stopping import StopRequest


class StopAtRolloutStart(BaseCallback):
    """Saves a checkpoint at the start of the rollout after a stop signal (unless the periodic
    one just did) and raises :class:`~curiosity.stopping.Interrupted`; the run resumes from
    there exactly.

    Args:
        request: The stop request of the run.
        checkpoints: The run's :class:`~curiosity.training.callbacks.PeriodicCheckpoint`
            (which sits before this callback), whose ``save`` writes a checkpoint and whose
            ``saved`` is the rollout of the last one.
        rollouts: The number of rollouts done.
    """

    def __init__(self, request: StopRequest, checkpoints: Any, rollouts: Callable[[], int]) -> None:
        super().__init__()
        self.request = request
        self.checkpoints = checkpoints
        self.rollouts = rollouts

    def _on_rollout_start(self) -> None:
        if not self.request.requested:
            return
        done = self.rollouts()
        if self.checkpoints.saved != done:
            self.checkpoints.save()
            self.checkpoints.saved = done
        self.request.check()

    def _on_step(self) -> bool:
        return True
