"""The intrinsic reward of a rollout, added to SB3's rollout buffer at its end."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from curiosity.rewards.normalize import IntrinsicNormalizer
from curiosity.timing import timed

if TYPE_CHECKING:
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

Transitions = tuple[torch.Tensor, torch.Tensor, torch.Tensor]
"""(s, s', a) of every step of a rollout, flattened over steps and envs."""

CHUNK = 1024
"""Transitions per call of the module's ``reward``."""


class IntrinsicReward(BaseCallback):
    """Adds ``int_coef`` x the normalised intrinsic reward to the rollout's rewards (or, for
    two-stream GAE, keeps it apart in :attr:`weighted`).

    The raw intrinsic reward of a transition is ``bonus`` x its answer flips
    (``info["ane_flips"]``, from ``AnswerFlipVecEnv``) plus the curiosity module's reward of
    (s, a, s'), computed with the module as it was during the rollout. With neither a module
    nor a bonus the buffer is left as it is (and the reward is zero).

    Args:
        module: ICM or RND (or None).
        bonus: Intrinsic reward per answer flip (0 when no questions are asked).
        int_coef: Weight of the normalised intrinsic reward.
        normalizer: The intrinsic normaliser (None: no normalisation).
        add_to_buffer: Add the weighted reward to the buffer's rewards (False: two-stream GAE,
            whose intrinsic stream :class:`~curiosity.training.callbacks.TwoStreamReturns`
            reads it from :attr:`weighted`; the buffer keeps the extrinsic rewards).

    Attributes:
        flips: Answer flips of the last rollout, (steps, envs).
        raw: Its raw intrinsic reward, (steps, envs).
        scaled: The normalised one (what ``int_coef`` multiplies), (steps, envs).
        weighted: ``int_coef`` x ``scaled`` as float32 (what is added to the buffer, or kept
            apart), (steps, envs); zeros when there is no intrinsic reward.
        transitions: Its (s, s', a) when there is a module, until the module's training
            takes them (:meth:`take_transitions`); else None.
    """

    model: OnPolicyAlgorithm  # the PPO it is used with (SB3 types it as any BaseAlgorithm)

    def __init__(
        self,
        module: Any,
        bonus: float,
        int_coef: float,
        normalizer: IntrinsicNormalizer | None,
        *,
        add_to_buffer: bool = True,
    ) -> None:
        super().__init__()
        self.module = module
        self.bonus = float(bonus)
        self.int_coef = float(int_coef)
        self.normalizer = normalizer
        self.add_to_buffer = bool(add_to_buffer)
        self.adds_reward = module is not None or bonus > 0
        self.flips = np.zeros((0, 0))
        self.raw = self.scaled = self.flips
        self.weighted: np.ndarray = self.flips.astype(np.float32)
        self.transitions: Transitions | None = None

    def _on_rollout_start(self) -> None:
        self.transitions = None  # not kept while collecting, had nobody taken them
        self._t = 0
        self.flips = np.zeros((self.model.n_steps, self.model.n_envs))
        self._terminal: dict[tuple[int, int], np.ndarray] = {}

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        for e, info in enumerate(infos):
            self.flips[self._t, e] = info.get("ane_flips", 0)
            if dones[e] and self.module is not None:
                self._terminal[(self._t, e)] = info["terminal_observation"]
        self._t += 1
        return True

    def _on_rollout_end(self) -> None:
        with timed("intrinsic_reward"):
            self._assemble()

    def _assemble(self) -> None:
        raw = self.bonus * self.flips
        if self.module is not None:
            self.transitions = self._transitions()
            raw = raw + self._module_rewards(*self.transitions)
        scaled = raw
        weighted: np.ndarray = np.zeros(raw.shape, np.float32)
        if self.adds_reward:
            scaled = self.normalizer(raw) if self.normalizer is not None else raw
            weighted = (self.int_coef * scaled).astype(np.float32)
            if self.add_to_buffer:
                self.model.rollout_buffer.rewards += weighted
        self.raw, self.scaled, self.weighted = raw, scaled, weighted

    def take_transitions(self) -> Transitions:
        """The last rollout's (s, s', a), handed over once (their copy is not kept here while
        PPO trains on the rollout).

        Raises:
            RuntimeError: None were assembled since they were last taken (no module).
        """
        transitions, self.transitions = self.transitions, None
        if transitions is None:
            raise RuntimeError("no transitions: there is no module, or they were taken")
        return transitions

    def _transitions(self) -> Transitions:
        buffer = self.model.rollout_buffer
        obs = np.asarray(buffer.observations)
        next_obs = np.empty_like(obs)
        next_obs[:-1] = obs[1:]
        next_obs[-1] = self.locals["new_obs"]
        for (t, e), terminal in self._terminal.items():
            next_obs[t, e] = terminal
        flat = (-1, *obs.shape[2:])
        device = self.model.device  # the curiosity module lives with the policy
        actions = torch.as_tensor(buffer.actions.reshape(-1), device=device)
        return (
            torch.as_tensor(obs.reshape(flat), device=device),
            torch.as_tensor(next_obs.reshape(flat), device=device),
            actions,
        )

    def _module_rewards(
        self, obs: torch.Tensor, next_obs: torch.Tensor, actions: torch.Tensor
    ) -> np.ndarray:
        if hasattr(self.module, "observe"):
            self.module.observe(next_obs)
        chunks = [
            self.module.reward(obs[i : i + CHUNK], next_obs[i : i + CHUNK], actions[i : i + CHUNK])
            for i in range(0, obs.shape[0], CHUNK)
        ]
        return np.concatenate(chunks).reshape(self.model.n_steps, self.model.n_envs)
