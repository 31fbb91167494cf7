"""The cheaper updates (LeanPPO, the critic's and the curiosity module's) give the same run, bit
for bit, as SB3's PPO.train and the straightforward loops they replace."""

from __future__ import annotations

import csv
import io
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from curiosity.training.callbacks.module import TrainModule
from curiosity.training.config import TrainConfig
from curiosity.training.critic import IntrinsicCritic
from curiosity.training.ppo import LeanPPO
from curiosity.training.run import train

TINY: dict[str, Any] = {
    "envs": 2,
    "n_steps": 32,
    "steps": 192,
    "hidden": 32,
    "pool_size": 32,
    "checkpoint_every": 100,
    "task": "ordering",
    "rung": "r1",
    "seed": 3,
}


def reference_fit(
    self: IntrinsicCritic, obs: np.ndarray, returns: np.ndarray, n_epochs: int, batch_size: int
) -> float:
    """IntrinsicCritic.fit as it was: parameters walked at every clip, a read-back per step."""
    x = torch.as_tensor(obs, device=self.device).reshape(-1, *self.observation_space.shape)
    y = torch.as_tensor(returns, device=self.device, dtype=torch.float32).reshape(-1)
    losses = []
    for _ in range(int(n_epochs)):
        order = torch.randperm(x.shape[0])
        for i in range(0, x.shape[0], int(batch_size)):
            idx = order[i : i + int(batch_size)].to(self.device)
            loss = torch.nn.functional.mse_loss(self(x[idx]), y[idx])
            self.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.parameters(), self.max_grad_norm)
            self.optimizer.step()
            losses.append(loss.item())
    return float(np.mean(losses))


def reference_update(self: TrainModule) -> None:
    """TrainModule's update as it was: every minibatch's losses read back as it ends."""
    obs, next_obs, actions = self.reward.take_transitions()
    losses = []
    n = obs.shape[0]
    for _ in range(self.n_epochs):
        order = torch.randperm(n)
        for i in range(0, n, self.batch_size):
            idx = order[i : i + self.batch_size]
            update = self.module.update(obs[idx], next_obs[idx], actions[idx])
            stats = {k: v.item() for k, v in update.items()}
            losses.append(sum(stats.values()))
    for key, value in stats.items():
        self.logger.record(key, value)
    self.loss = float(np.mean(losses))


def _fingerprint(run: Path) -> tuple[dict[str, torch.Tensor], list[dict[str, str]]]:
    with zipfile.ZipFile(run / "policy.zip") as z:
        tensors = dict(torch.load(io.BytesIO(z.read("policy.pth")), weights_only=True))
        optimizer = torch.load(io.BytesIO(z.read("policy.optimizer.pth")), weights_only=True)
    for key, state in optimizer["state"].items():
        tensors.update({f"adam/{key}/{name}": value for name, value in state.items()})
    if (run / "curiosity.pt").is_file():
        module = torch.load(run / "curiosity.pt", weights_only=True)
        tensors.update({f"module/{k}": v for k, v in module.items()})
    with (run / "metrics.csv").open() as f:
        timing = ("steps_per_s", "wall_s")
        rows = [{k: v for k, v in r.items() if k not in timing} for r in csv.DictReader(f)]
    return tensors, rows


def _same(a: Path, b: Path) -> None:
    (wa, ra), (wb, rb) = _fingerprint(a), _fingerprint(b)
    assert ra == rb
    assert wa.keys() == wb.keys()
    different = [k for k in wa if not torch.equal(wa[k], wb[k])]
    assert not different, different


@pytest.mark.parametrize(
    ("method", "obs"), [("ppo", "state"), ("ane", "state"), ("icm", "state"), ("rnd", "state")]
)
def test_lean_updates_reproduce_the_reference_updates(
    method: str, obs: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    config = TrainConfig(method=method, obs=obs, **TINY)
    train(config, tmp_path / "lean", progress=False)
    with monkeypatch.context() as patch:
        patch.setattr(LeanPPO, "_train", PPO.train)
        patch.setattr(IntrinsicCritic, "fit", reference_fit)
        patch.setattr(TrainModule, "_update", reference_update)
        train(config, tmp_path / "reference", progress=False)
    _same(tmp_path / "lean", tmp_path / "reference")


def test_settings_outside_the_fast_path_use_sb3s_update() -> None:
    config = TrainConfig(method="ppo", obs="state", **TINY)
    from curiosity.training.envs import make_vec_env
    from curiosity.training.parts import build_model

    model: Any = build_model(config.resolved(), make_vec_env(config.resolved()), "cpu")
    assert isinstance(model, LeanPPO) and model._lean()
    model.target_kl = 0.01  # early stopping is SB3's own
    assert not model._lean()
    model.env.close()


def test_the_aux_minibatch_defaults_to_ppos_and_sets_the_module_and_critic_updates(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert TrainConfig(method="icm", **TINY).resolved().aux_batch_size == 16
    assert TrainConfig(method="icm", batch_size=32, **TINY).resolved().aux_batch_size == 32
    with pytest.raises(ValueError, match="aux batch size"):
        TrainConfig(method="icm", aux_batch_size=1, **TINY)
    sizes: dict[str, list[int]] = {"module": [], "critic": []}
    fit, update = IntrinsicCritic.fit, TrainModule._update

    def spy_fit(self: IntrinsicCritic, obs: Any, returns: Any, n: int, batch: int) -> float:
        sizes["critic"].append(batch)
        return fit(self, obs, returns, n, batch)

    def spy_update(self: TrainModule) -> None:
        sizes["module"].append(self.batch_size)
        update(self)

    monkeypatch.setattr(IntrinsicCritic, "fit", spy_fit)
    monkeypatch.setattr(TrainModule, "_update", spy_update)
    config = TrainConfig(method="icm", aux_batch_size=64, **TINY)
    train(config, tmp_path / "aux", progress=False)
    rollouts = TINY["steps"] // (TINY["envs"] * TINY["n_steps"])
    assert sizes == {"module": [64] * rollouts, "critic": [64] * rollouts}
    train(TrainConfig(method="icm", **TINY), tmp_path / "default", progress=False)
    (wa, _), (wb, _) = _fingerprint(tmp_path / "aux"), _fingerprint(tmp_path / "default")
    assert any(not torch.equal(wa[k], wb[k]) for k in wa if k.startswith("module/"))
