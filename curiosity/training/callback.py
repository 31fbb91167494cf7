"""The training callback: intrinsic rewards into the rollout buffer, curiosity-module updates,
metrics (CSV + TensorBoard) and the progress bar.

At the end of each rollout (SB3 has then filled the buffer and computed GAE):

1. the intrinsic reward of every transition is assembled: the ICM/RND error of
   (s, a, s') with the module as it was during the rollout, plus ``bonus`` x answer flips
   (Ask & Explore). ``s'`` of the last step of an episode is its terminal observation;
2. it is normalised (``IntrinsicNormalizer``), scaled by ``int_coef`` and added to the
   buffer's rewards (extrinsic, unnormalised), and returns/advantages are recomputed:
   episodic by default, or with every done ignored (``episodic=False``, the authors' code;
   SB3's bootstrap of truncated episodes is then taken back out of the rewards, since the
   return runs on into the next episode);
3. the ICM/RND module is trained on the rollout for ``n_epochs`` x minibatches.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from curiosity.rewards.normalize import IntrinsicNormalizer

if TYPE_CHECKING:
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

METRIC_FIELDS: tuple[str, ...] = (
    "timesteps", "rollout", "episodes", "ext_return_mean", "success_rate", "episode_length_mean",
    "int_reward_raw_mean", "int_reward_mean", "flips_per_step", "questions_retired",
    "questions_left", "pool_exhausted", "answer_accuracy", "flip_precision", "flip_recall",
    "module_loss", "steps_per_s", "wall_s",
)  # fmt: skip


class CuriosityCallback(BaseCallback):
    """Adds intrinsic rewards and logs every rollout.

    Args:
        module: ICM or RND (or None).
        bonus: Intrinsic reward per answer flip (0 when no questions are asked).
        int_coef: Weight of the normalised intrinsic reward.
        normalizer: The intrinsic normaliser (None: no normalisation).
        n_epochs: Module training epochs per rollout.
        batch_size: Module minibatch size.
        metrics: Callable receiving one dict per rollout (the CSV writer).
        flip_env: The ``AnswerFlipVecEnv`` (for schedule statistics), or None.
        progress: A tqdm bar over timesteps, or None.
        start_wall: Wall time already spent (when resuming).
        episodic: Whether GAE stops at episode ends (False: non-episodic, as the authors).
    """

    model: OnPolicyAlgorithm  # the PPO it is used with (SB3 types it as any BaseAlgorithm)

    def __init__(self, module: Any, bonus: float, int_coef: float,
                 normalizer: IntrinsicNormalizer | None, n_epochs: int, batch_size: int,
                 metrics: Any, flip_env: Any = None, progress: Any = None,
                 start_wall: float = 0.0, episodic: bool = True) -> None:  # fmt: skip
        super().__init__()
        self.episodic = bool(episodic)
        self.module = module
        self.bonus = float(bonus)
        self.int_coef = float(int_coef)
        self.normalizer = normalizer
        self.n_epochs = int(n_epochs)
        self.batch_size = int(batch_size)
        self.metrics = metrics
        self.flip_env = flip_env
        self.progress = progress
        self.wall = float(start_wall)
        self.rollouts = 0
        self.episodes = 0
        self.adds_reward = module is not None or bonus > 0
        self.on_checkpoint: Any = None
        self.started_at: float | None = None  # perf_counter() when learning started
        self._last_end: float | None = None

    def _on_training_start(self) -> None:
        self._last_end = self.started_at = time.perf_counter()

    # -- per rollout buffers ------------------------------------------------------------------

    def _on_rollout_start(self) -> None:
        if self.on_checkpoint is not None:
            self.on_checkpoint()
        n, e = self.model.n_steps, self.model.n_envs
        self._t = 0
        self._flips = np.zeros((n, e))
        self._terminal: dict[tuple[int, int], np.ndarray] = {}
        self._bootstrap: dict[tuple[int, int], float] = {}
        self._agree = np.zeros(5, np.int64)
        self._ep_returns: list[float] = []
        self._ep_success: list[float] = []
        self._ep_lengths: list[int] = []
        self._started = time.perf_counter()

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        for e, info in enumerate(infos):
            self._flips[self._t, e] = info.get("ane_flips", 0)
            if "ane_agreement" in info:
                self._agree += np.asarray(info["ane_agreement"])
            if dones[e]:
                if self.module is not None:
                    self._terminal[(self._t, e)] = info["terminal_observation"]
                if not self.episodic and info.get("TimeLimit.truncated", False):
                    self._bootstrap[(self._t, e)] = self._timeout_bootstrap(info)
                episode = info.get("episode")
                if episode is not None:
                    self._ep_returns.append(float(episode["r"]))
                    self._ep_lengths.append(int(episode["l"]))
                    self._ep_success.append(float(info.get("is_success", False)))
        self._t += 1
        if self.progress is not None:
            self.progress.update(self.model.n_envs)
        return True

    def _on_rollout_end(self) -> None:
        buffer = self.model.rollout_buffer
        raw = self.bonus * self._flips
        module_loss = float("nan")
        if self.module is not None:
            obs, next_obs, actions = self._transitions()
            raw = raw + self._module_rewards(obs, next_obs, actions)
        scaled = raw
        if self.adds_reward:
            scaled = self.normalizer(raw) if self.normalizer is not None else raw
            buffer.rewards += (self.int_coef * scaled).astype(np.float32)
        if self.adds_reward or not self.episodic:
            recompute_returns(buffer, self.locals["values"], self.locals["dones"],
                              episodic=self.episodic, bootstrap=self._bootstrap)  # fmt: skip
        if self.module is not None:
            module_loss = self._train_module(obs, next_obs, actions)
        self.rollouts += 1
        self._log(raw, scaled, module_loss)

    def _timeout_bootstrap(self, info: dict[str, Any]) -> float:
        """What SB3 adds to the reward of a truncated step: gamma * V(terminal observation)."""
        policy = self.model.policy
        terminal = policy.obs_to_tensor(info["terminal_observation"])[0]
        with torch.no_grad():
            value = policy.predict_values(terminal)[0]
        return float(self.model.gamma * value.item())

    # -- curiosity modules --------------------------------------------------------------------

    def _transitions(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        buffer = self.model.rollout_buffer
        obs = np.asarray(buffer.observations)
        next_obs = np.empty_like(obs)
        next_obs[:-1] = obs[1:]
        next_obs[-1] = self.locals["new_obs"]
        for (t, e), terminal in self._terminal.items():
            next_obs[t, e] = terminal
        flat = (-1, *obs.shape[2:])
        device = self.model.device  # the curiosity module lives with the policy
        to_tensor = lambda a: torch.as_tensor(a.reshape(flat), device=device)  # noqa: E731
        actions = torch.as_tensor(buffer.actions.reshape(-1), device=device)
        return to_tensor(obs), to_tensor(next_obs), actions

    def _module_rewards(self, obs: torch.Tensor, next_obs: torch.Tensor,
                        actions: torch.Tensor) -> np.ndarray:  # fmt: skip
        if hasattr(self.module, "observe"):
            self.module.observe(next_obs)
        chunks = [
            self.module.reward(obs[i : i + 1024], next_obs[i : i + 1024], actions[i : i + 1024])
            for i in range(0, obs.shape[0], 1024)
        ]
        return np.concatenate(chunks).reshape(self.model.n_steps, self.model.n_envs)

    def _train_module(self, obs: torch.Tensor, next_obs: torch.Tensor,
                      actions: torch.Tensor) -> float:  # fmt: skip
        losses = []
        n = obs.shape[0]
        for _ in range(self.n_epochs):
            order = torch.randperm(n)
            for i in range(0, n, self.batch_size):
                idx = order[i : i + self.batch_size]
                stats = self.module.update(obs[idx], next_obs[idx], actions[idx])
                losses.append(sum(stats.values()))
        for key, value in stats.items():
            self.logger.record(key, value)
        return float(np.mean(losses))

    # -- metrics ------------------------------------------------------------------------------

    def _log(self, raw: np.ndarray, scaled: np.ndarray, module_loss: float) -> None:
        now = time.perf_counter()
        # From the previous rollout's end: this rollout's collection and the previous update.
        elapsed = now - (self._last_end if self._last_end is not None else self._started)
        self._last_end = now
        self.wall += elapsed
        self.episodes += len(self._ep_returns)
        agree = self._agree
        schedule = getattr(self.flip_env, "schedule", None)
        row: dict[str, Any] = {
            "timesteps": self.model.num_timesteps,
            "rollout": self.rollouts,
            "episodes": self.episodes,
            "ext_return_mean": _mean(self._ep_returns),
            "success_rate": _mean(self._ep_success),
            "episode_length_mean": _mean(self._ep_lengths),
            "int_reward_raw_mean": float(raw.mean()),
            "int_reward_mean": float(scaled.mean()),
            "flips_per_step": float(self._flips.mean()),
            "questions_retired": len(schedule.retired) if schedule else 0,
            "questions_left": len(schedule.reserve) if schedule else 0,
            "pool_exhausted": schedule.exhausted if schedule else 0,
            "answer_accuracy": agree[0] / agree[1] if agree[1] else float("nan"),
            "flip_precision": agree[4] / agree[3] if agree[3] else float("nan"),
            "flip_recall": agree[4] / agree[2] if agree[2] else float("nan"),
            "module_loss": module_loss,
            "steps_per_s": self.model.n_steps * self.model.n_envs / max(elapsed, 1e-9),
            "wall_s": self.wall,
        }
        for key in METRIC_FIELDS[3:]:
            value = row[key]
            if isinstance(value, (int, float)) and not np.isnan(value):
                self.logger.record(f"curiosity/{key}", value)
        self.metrics(row)
        if self.progress is not None:
            self.progress.set_postfix(
                success=f"{row['success_rate']:.2f}",
                ret=f"{row['ext_return_mean']:.2f}",
                refresh=False,
            )

    def state_dict(self) -> dict[str, Any]:
        return {"rollouts": self.rollouts, "episodes": self.episodes, "wall": self.wall}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rollouts = int(state["rollouts"])
        self.episodes = int(state["episodes"])
        self.wall = float(state["wall"])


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


def _mean(values: list[float] | list[int]) -> float:
    return float(np.mean(values)) if values else float("nan")


def recompute_returns(buffer: Any, last_values: torch.Tensor, dones: np.ndarray, *,
                      episodic: bool = True,
                      bootstrap: dict[tuple[int, int], float] | None = None) -> None:  # fmt: skip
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
