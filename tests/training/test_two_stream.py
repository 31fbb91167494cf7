"""Two-stream GAE (``--gae two-stream``): episodic extrinsic GAE on SB3's value head plus
non-episodic intrinsic GAE on a separate critic."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer

from curiosity.cli import main
from curiosity.io.tree import load_tree
from curiosity.training.callbacks import two_stream_returns
from curiosity.training.config import TrainConfig
from curiosity.training.critic import IntrinsicCritic
from curiosity.training.run import train
from tests.training.helpers import metric_rows, policy_params

GAMMA, LAMBDA = 0.9, 0.8
# two envs, five steps: env 0 reaches a true terminal after step 1; env 1 is truncated after
# step 2 (SB3 added gamma * V_ext(terminal obs) = 0.45 to that reward) and done at the last step
EXT = np.array([[1.0, 0.0], [0.5, 0.2], [0.0, 0.3 + 0.45], [2.0, 0.0], [0.1, 1.0]])
V_EXT = np.array([[0.3, 0.1], [-0.2, 0.4], [0.7, 0.2], [0.1, -0.3], [0.5, 0.6]])
STARTS = np.array([[1.0, 1.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
LAST_V_EXT, LAST_DONES = np.array([0.4, -0.1]), np.array([0.0, 1.0])
INT = np.array([[0.2, 1.0], [0.0, 0.5], [1.5, 0.0], [0.3, 0.2], [0.0, 0.4]])
V_INT = np.array([[0.1, 0.2], [0.3, -0.1], [0.0, 0.5], [0.2, 0.2], [-0.4, 0.1]])
LAST_V_INT = np.array([0.25, 0.35])


def _gae(rewards: np.ndarray, values: np.ndarray, last: float, cut_after: set[int]) -> np.ndarray:
    """Hand-written GAE over one env: the return stops after the steps in ``cut_after``."""
    adv, running = np.zeros(len(rewards)), 0.0
    for t in reversed(range(len(rewards))):
        next_value = last if t == len(rewards) - 1 else values[t + 1]
        keep = 0.0 if t in cut_after else 1.0
        running = (
            rewards[t] + GAMMA * next_value * keep - values[t] + GAMMA * LAMBDA * keep * running
        )
        adv[t] = running
    return adv


def test_two_stream_gae_against_a_hand_written_reference() -> None:
    buffer = RolloutBuffer(
        5, spaces.Box(-1, 1, (1,)), spaces.Discrete(2), n_envs=2, gamma=GAMMA, gae_lambda=LAMBDA
    )
    for t in range(5):
        buffer.add(
            np.zeros((2, 1)),
            np.zeros((2, 1)),
            EXT[t],
            STARTS[t],
            torch.tensor(V_EXT[t]),
            torch.zeros(2),
        )
    int_returns = two_stream_returns(
        buffer, torch.tensor(LAST_V_EXT), LAST_DONES, INT.astype(np.float32), V_INT, LAST_V_INT
    )
    ext_cuts = ({1}, {2, 4})  # episode ends: after step 1 (env 0); after 2 and 4 (env 1)
    for e in range(2):
        a_ext = _gae(EXT[:, e], V_EXT[:, e], LAST_V_EXT[e], ext_cuts[e])
        a_int = _gae(INT[:, e], V_INT[:, e], LAST_V_INT[e], set())  # every done ignored
        np.testing.assert_allclose(buffer.advantages[:, e], a_ext + a_int, rtol=1e-5)
        np.testing.assert_allclose(buffer.returns[:, e], a_ext + V_EXT[:, e], rtol=1e-5)
        np.testing.assert_allclose(int_returns[:, e], a_int + V_INT[:, e], rtol=1e-5)
    np.testing.assert_array_equal(buffer.rewards, EXT.astype(np.float32))  # left as they were
    np.testing.assert_array_equal(buffer.episode_starts, STARTS)


def test_unknown_gae_mode_names_every_mode() -> None:
    with pytest.raises(ValueError, match="episodic', 'non-episodic', 'two-stream'"):
        TrainConfig(gae="two-streams")


TINY = [
    "--obs",
    "state",
    "--steps",
    "256",
    "--envs",
    "2",
    "--n-steps",
    "64",
    "--hidden",
    "16",
    "--pool-size",
    "32",
    "--max-episode-steps",
    "20",
    "--threads",
    "1",
    "--no-progress",
]


def _scalars(run: Path) -> dict[str, list[float]]:
    """The run's TensorBoard scalars, tag -> values."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = (run / "tb").rglob("events.out.tfevents.*")
    accumulator = EventAccumulator(str(events))
    accumulator.Reload()
    tags = accumulator.Tags()["scalars"]
    return {tag: [e.value for e in accumulator.Scalars(tag)] for tag in tags}


@pytest.mark.parametrize("method", ["ane", "rnd"])
def test_two_stream_runs_train_the_intrinsic_critic(method: str, tmp_path: Path) -> None:
    run = tmp_path / "run"
    assert (
        main(["train", "--method", method, "--gae", "two-stream", *TINY, "--run-dir", str(run)])
        == 0
    )
    config = TrainConfig.from_dict(json.loads((run / "config.json").read_text()))
    assert config.gae == "two-stream"
    rows = metric_rows(run)
    assert len(rows) == 2 and float(rows[-1]["int_reward_mean"]) > 0.0
    losses = _scalars(run)["train/int_value_loss"]
    assert len(losses) == 2 and all(np.isfinite(losses)) and min(losses) > 0.0
    state = load_tree(run / "checkpoint" / "state")
    saved = state["int_critic"]
    assert saved["optimizer"]["state"]  # Adam moments: it took steps
    weights = saved["weights"]
    obs_space = spaces.Box(-np.inf, np.inf, (weights["hidden.0.weight"].shape[1],))
    fresh = IntrinsicCritic(
        obs_space,
        16,
        lr=config.learning_rate,
        max_grad_norm=config.max_grad_norm,
        seed=config.seed + 2,
    )
    assert fresh.state_dict().keys() == weights.keys()
    assert not torch.equal(fresh.head.weight, weights["head.weight"])  # trained


def test_ppo_two_stream_is_episodic_and_builds_no_critic(tmp_path: Path) -> None:
    """Without an intrinsic reward two-stream GAE is SB3's episodic GAE: no critic is built,
    and the policy and metrics are bitwise those of ``--gae episodic``."""
    tiny = {
        "envs": 2,
        "n_steps": 16,
        "steps": 64,
        "max_episode_steps": 5,
        "hidden": 16,
        "obs": "state",
        "method": "ppo",
        "threads": 1,
    }
    for gae in ("episodic", "two-stream"):
        train(TrainConfig(gae=gae, **tiny), tmp_path / gae, progress=False)
    assert metric_rows(tmp_path / "episodic") == metric_rows(tmp_path / "two-stream")
    a, b = policy_params(tmp_path / "episodic"), policy_params(tmp_path / "two-stream")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert "int_critic" not in load_tree(tmp_path / "two-stream" / "checkpoint" / "state")
    scalars = _scalars(tmp_path / "two-stream")
    assert "train/value_loss" in scalars and "train/int_value_loss" not in scalars


def test_two_stream_differs_from_episodic(tmp_path: Path) -> None:
    """With an intrinsic reward the two modes train different policies from the same seed."""
    tiny = {
        "envs": 2,
        "n_steps": 16,
        "steps": 64,
        "max_episode_steps": 5,
        "hidden": 16,
        "obs": "state",
        "method": "rnd",
        "threads": 1,
    }
    for gae in ("episodic", "two-stream"):
        train(TrainConfig(gae=gae, **tiny), tmp_path / gae, progress=False)
    a, b = policy_params(tmp_path / "episodic"), policy_params(tmp_path / "two-stream")
    assert not all(torch.equal(a[k], b[k]) for k in a)
    first = [
        metric_rows(tmp_path / gae)[0]["int_reward_raw_mean"] for gae in ("episodic", "two-stream")
    ]
    assert first[0] == first[1] and float(first[0]) > 0  # the same first rollout and reward


def test_pixel_critic_values_and_learns() -> None:
    """On pixels V_int is SB3's NatureCNN (on [0, 1]-scaled frames) plus a head; it values
    observations of any leading shape and its MSE falls when fitted."""
    space = spaces.Box(0, 255, (3, 64, 64), np.uint8)
    critic = IntrinsicCritic(space, 16, lr=1e-3, max_grad_norm=0.5, seed=0)
    assert any(isinstance(m, torch.nn.Conv2d) for m in critic.modules())
    rng = np.random.default_rng(0)
    obs = rng.integers(0, 256, (2, 2, 3, 64, 64)).astype(np.float32)  # as the buffer holds them
    assert critic.values(obs).shape == (2, 2)
    targets = np.linspace(-1.0, 1.0, 4, dtype=np.float32).reshape(2, 2)
    before = float(np.mean((critic.values(obs) - targets) ** 2))
    assert np.isfinite(critic.fit(obs, targets, n_epochs=10, batch_size=4))
    assert float(np.mean((critic.values(obs) - targets) ** 2)) < before / 2
    again = IntrinsicCritic(space, 16, lr=1e-3, max_grad_norm=0.5, seed=0)
    state = critic.checkpoint_state()
    again.load_checkpoint_state(state)
    np.testing.assert_array_equal(again.values(obs), critic.values(obs))
