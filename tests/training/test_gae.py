"""Returns and advantages after the intrinsic reward is added: episodic and the authors'
non-episodic GAE (two-stream, the default, is tested in test_two_stream.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer

from curiosity.training.callbacks import recompute_returns
from curiosity.training.config import TrainConfig
from curiosity.training.run import train

GAMMA, LAMBDA = 0.9, 0.8
REWARDS = [1.0, 0.0, 2.0, 0.5]
VALUES = [0.3, -0.2, 0.7, 0.1]
STARTS = [0.0, 0.0, 1.0, 0.0]  # an episode ends after step 1
LAST_VALUE = 0.4


def _buffer() -> RolloutBuffer:
    buffer = RolloutBuffer(
        4, spaces.Box(-1, 1, (1,)), spaces.Discrete(2), n_envs=1, gamma=GAMMA, gae_lambda=LAMBDA
    )
    for r, v, s in zip(REWARDS, VALUES, STARTS, strict=True):
        buffer.add(
            np.zeros((1, 1)),
            np.zeros((1, 1)),
            np.array([r]),
            np.array([s]),
            torch.tensor([v]),
            torch.tensor([0.0]),
        )
    return buffer


def _gae(rewards: list[float], values: list[float], cut_after: set[int]) -> np.ndarray:
    """Hand-written GAE (lambda-returns minus values) over one env."""
    adv, nxt_adv = np.zeros(len(rewards)), 0.0
    for t in reversed(range(len(rewards))):
        nxt_v = LAST_VALUE if t == len(rewards) - 1 else values[t + 1]
        keep = 0.0 if t in cut_after else 1.0
        delta = rewards[t] + GAMMA * nxt_v * keep - values[t]
        nxt_adv = delta + GAMMA * LAMBDA * keep * nxt_adv
        adv[t] = nxt_adv
    return adv


def test_episodic_stops_at_episode_ends() -> None:
    buffer = _buffer()
    recompute_returns(buffer, torch.tensor([LAST_VALUE]), np.array([0.0]), episodic=True)
    np.testing.assert_allclose(buffer.advantages[:, 0], _gae(REWARDS, VALUES, {1}), rtol=1e-6)


def test_non_episodic_runs_on_and_takes_back_the_timeout_bootstrap() -> None:
    buffer = _buffer()
    recompute_returns(
        buffer,
        torch.tensor([LAST_VALUE]),
        np.array([1.0]),
        episodic=False,
        bootstrap={(1, 0): 0.25},
    )
    rewards = [1.0, -0.25, 2.0, 0.5]
    np.testing.assert_allclose(buffer.advantages[:, 0], _gae(rewards, VALUES, set()), rtol=1e-6)
    np.testing.assert_allclose(buffer.returns[:, 0], buffer.advantages[:, 0] + VALUES, rtol=1e-6)
    np.testing.assert_array_equal(buffer.episode_starts[:, 0], STARTS)  # left as it was


def test_unknown_gae_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown gae"):
        TrainConfig(gae="sometimes")


@pytest.mark.parametrize("method", ["ppo", "ane"])
def test_non_episodic_runs_train_and_differ_from_episodic(method: str, tmp_path: Path) -> None:
    tiny = {
        "envs": 2,
        "n_steps": 16,
        "steps": 64,
        "max_episode_steps": 5,
        "hidden": 16,
        "pool_size": 32,
        "obs": "state",
        "method": method,
    }
    for gae in ("episodic", "non-episodic"):
        train(TrainConfig(gae=gae, **tiny), tmp_path / gae, progress=False)
    from tests.training.helpers import policy_params

    a, b = policy_params(tmp_path / "episodic"), policy_params(tmp_path / "non-episodic")
    assert not all(torch.equal(a[k], b[k]) for k in a)  # same seed: only the returns differ
