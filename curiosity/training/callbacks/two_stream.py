"""Two-stream returns (``--gae two-stream``): episodic extrinsic, continuing intrinsic GAE."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from curiosity.timing import timed
from curiosity.training.callbacks.returns import two_stream_returns
from curiosity.training.callbacks.rewards import IntrinsicReward
from curiosity.training.critic import IntrinsicCritic

if TYPE_CHECKING:
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm


class TwoStreamReturns(BaseCallback):
    """At the end of each rollout: the advantages PPO trains on become A_ext + A_int
    (:func:`~curiosity.training.callbacks.returns.two_stream_returns`), with V_int of the
    rollout's observations and of the last ``new_obs`` from the critic as it was during the
    rollout; then the critic is trained on the intrinsic returns R_int for ``n_epochs`` x
    minibatches (PPO's schedule). SB3's value loss trains V_ext on R_ext, the buffer's returns.

    Args:
        critic: V_int.
        reward: The rollout's intrinsic reward (kept out of the buffer's rewards; it runs
            before this one).
        n_epochs: Training epochs per rollout.
        batch_size: Minibatch size.

    Attributes:
        loss: Mean MSE of the last rollout's minibatches (NaN before the first); logged as
            ``train/int_value_loss``.
    """

    model: OnPolicyAlgorithm  # the PPO it is used with (SB3 types it as any BaseAlgorithm)

    def __init__(
        self, critic: IntrinsicCritic, reward: IntrinsicReward, n_epochs: int, batch_size: int
    ) -> None:
        super().__init__()
        if reward.add_to_buffer:
            raise ValueError("two-stream returns need the intrinsic reward kept out of the buffer")
        self.critic = critic
        self.reward = reward
        self.n_epochs = int(n_epochs)
        self.batch_size = int(batch_size)
        self.loss = float("nan")

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        buffer = self.model.rollout_buffer
        obs = np.asarray(buffer.observations)
        with timed("gae"):
            int_returns = two_stream_returns(
                buffer,
                self.locals["values"],
                self.locals["dones"],
                self.reward.weighted,
                self.critic.values(obs),
                self.critic.values(np.asarray(self.locals["new_obs"])),
            )
        with timed("critic_update"):
            self.loss = self.critic.fit(obs, int_returns, self.n_epochs, self.batch_size)
        self.logger.record("train/int_value_loss", self.loss)
