"""The progress bar and the periodic checkpoints of a run."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from curiosity.training.callbacks.metrics import RolloutMetrics


class ProgressBar(BaseCallback):
    """Advances a tqdm bar over timesteps at every step; shows the last rollout's success rate
    and return.

    Args:
        bar: The tqdm bar (``total`` the run's timesteps).
        metrics: The callback whose last row is shown (it runs before this one).
    """

    def __init__(self, bar: Any, metrics: RolloutMetrics) -> None:
        super().__init__()
        self.bar = bar
        self.metrics = metrics

    def _on_step(self) -> bool:
        self.bar.update(self.model.n_envs)
        return True

    def _on_rollout_end(self) -> None:
        row = self.metrics.last_row
        if row is not None:
            self.bar.set_postfix(
                success=f"{row['success_rate']:.2f}",
                ret=f"{row['ext_return_mean']:.2f}",
                refresh=False,
            )


class PeriodicCheckpoint(BaseCallback):
    """Saves a checkpoint before every ``every``-th rollout, the first included (so a run
    stopped at any time can resume), unless one was saved at that rollout already.

    Args:
        every: Rollouts between checkpoints.
        save: Writes the checkpoint.
        rollouts: The number of rollouts done (:attr:`RolloutMetrics.rollouts`).
        saved: The rollout of the last checkpoint (a resumed run's: not saved again at once);
            None: none yet.
    """

    def __init__(
        self,
        every: int,
        save: Callable[[], None],
        rollouts: Callable[[], int],
        saved: int | None = None,
    ) -> None:
        super().__init__()
        self.every = int(every)
        self.save = save
        self.rollouts = rollouts
        self.saved = saved

    def _on_rollout_start(self) -> None:
        done = self.rollouts()
        if done % self.every == 0 and done != self.saved:
            self.save()
            self.saved = done

    def _on_step(self) -> bool:
        return True
