"""One row of metrics per rollout: to ``metrics.csv`` and to TensorBoard (SB3's logger)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from curiosity.env.geometry import scene_geometry
from curiosity.training.callbacks.module import TrainModule
from curiosity.training.callbacks.rewards import IntrinsicReward
from curiosity.training.rundir import COUNTERS, METRIC_FIELDS

if TYPE_CHECKING:
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm


class RolloutMetrics(BaseCallback):
    """Writes a row of :data:`~curiosity.training.rundir.METRIC_FIELDS` at the end of every
    rollout, after the other callbacks' work on it; holds the run's counters (rollouts,
    episodes, wall time), which a checkpoint saves (:meth:`state_dict`).

    Args:
        write: Receives each row (the ``metrics.csv`` log's ``append``).
        reward: The rollout's intrinsic reward and flips.
        module: The curiosity module's training (its loss), or None.
        flip_env: The ``AnswerFlipVecEnv`` (for the question schedule's statistics), or None.
        min_cosine: The 'right of' direction threshold of the ``ordered_pairs`` column (the
            ordering rung's; :func:`~curiosity.env.geometry.scene_geometry`).

    Attributes:
        rollouts: Rollouts done (resumed runs included).
        episodes: Episodes finished.
        wall: Seconds of training (from the first environment step; resumed runs included).
        started_at: ``perf_counter()`` when learning started (None before).
        last_row: The last row written (None before the first).
    """

    model: OnPolicyAlgorithm  # the PPO it is used with (SB3 types it as any BaseAlgorithm)

    def __init__(
        self,
        write: Callable[[dict[str, Any]], None],
        reward: IntrinsicReward,
        module: TrainModule | None = None,
        flip_env: Any = None,
        min_cosine: float | None = None,
    ) -> None:
        super().__init__()
        self.write = write
        self.reward = reward
        self.module = module
        self.flip_env = flip_env
        self.min_cosine = min_cosine
        self.rollouts = 0
        self.episodes = 0
        self.wall = 0.0
        self.started_at: float | None = None
        self.last_row: dict[str, Any] | None = None
        self._last_end: float | None = None

    def _on_training_start(self) -> None:
        self._last_end = self.started_at = time.perf_counter()

    def _on_rollout_start(self) -> None:
        self._agree = np.zeros(5, np.int64)
        self._ep_returns: list[float] = []
        self._ep_success: list[float] = []
        self._ep_lengths: list[int] = []
        self._positions: list[np.ndarray] = []
        self._started = time.perf_counter()

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        self._positions.append(np.stack([info["object_positions"] for info in infos]))
        for e, info in enumerate(infos):
            if "ane_agreement" in info:
                self._agree += np.asarray(info["ane_agreement"])
            episode = info.get("episode") if dones[e] else None
            if episode is not None:
                self._ep_returns.append(float(episode["r"]))
                self._ep_lengths.append(int(episode["l"]))
                self._ep_success.append(float(info.get("is_success", False)))
        return True

    def _on_rollout_end(self) -> None:
        self.rollouts += 1
        now = time.perf_counter()
        # From the previous rollout's end: this rollout's collection and the previous update.
        elapsed = now - (self._last_end if self._last_end is not None else self._started)
        self._last_end = now
        self.wall += elapsed
        self.episodes += len(self._ep_returns)
        row = self._row(elapsed)
        for key in METRIC_FIELDS:
            value = row[key]
            if key not in COUNTERS and isinstance(value, (int, float)) and not np.isnan(value):
                self.logger.record(f"curiosity/{key}", value)
        self.write(row)
        self.last_row = row

    def _row(self, elapsed: float) -> dict[str, Any]:
        agree = self._agree  # rows, agreeing rows, true flips, predicted flips, both
        schedule = getattr(self.flip_env, "schedule", None)
        per_step = schedule.config.questions_per_step if schedule else 0
        geometry_args = () if self.min_cosine is None else (self.min_cosine,)
        geometry = scene_geometry(np.stack(self._positions), *geometry_args)
        return {
            "timesteps": self.model.num_timesteps,
            "rollout": self.rollouts,
            "episodes": self.episodes,
            "ext_return_mean": _mean(self._ep_returns),
            "success_rate": _mean(self._ep_success),
            "episode_length_mean": _mean(self._ep_lengths),
            "int_reward_raw_mean": float(self.reward.raw.mean()),
            "int_reward_mean": float(self.reward.scaled.mean()),
            "flips_per_step": float(self.reward.flips.mean()),
            "flips_per_question": (
                float(self.reward.flips.mean()) / per_step if per_step else float("nan")
            ),
            "questions_retired": len(schedule.retired) if schedule else 0,
            "questions_left": len(schedule.reserve) if schedule else 0,
            "pool_exhausted": schedule.exhausted if schedule else 0,
            "answer_accuracy": agree[0] / agree[1] if agree[1] else float("nan"),
            "flip_precision": agree[4] / agree[3] if agree[3] else float("nan"),
            "flip_recall": agree[4] / agree[2] if agree[2] else float("nan"),
            "module_loss": self.module.loss if self.module is not None else float("nan"),
            **geometry,
            "steps_per_s": self.model.n_steps * self.model.n_envs / max(elapsed, 1e-9),
            "wall_s": self.wall,
        }

    def state_dict(self) -> dict[str, Any]:
        """The counters a checkpoint saves."""
        return {"rollouts": self.rollouts, "episodes": self.episodes, "wall": self.wall}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`."""
        self.rollouts = int(state["rollouts"])
        self.episodes = int(state["episodes"])
        self.wall = float(state["wall"])


def _mean(values: list[float] | list[int]) -> float:
    return float(np.mean(values)) if values else float("nan")
