"""``ane generate --policy RUN_DIR``: datasets recorded from a trained agent's own rollouts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from curiosity.training.config import TrainConfig
from curiosity.training.policy import TrainedPolicy, policy_digest
from curiosity.training.run import train
from vqa.dataset.config import GenerateConfig
from vqa.dataset.generate import generate
from vqa.policies import RunPolicy, get_policy

TINY_RUN = {"envs": 2, "n_steps": 16, "steps": 64, "max_episode_steps": 20, "hidden": 16}


@pytest.fixture(scope="module")
def state_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("agent") / "run"
    train(TrainConfig(method="ppo", obs="state", seed=3, **TINY_RUN), run, progress=False)
    return run


def _config(run: Path, **extra: object) -> GenerateConfig:
    return GenerateConfig(
        frames=24,
        questions_per_frame=4,
        seed=2,
        min_pushes=3,
        max_pushes=5,
        policy=str(run),
        policy_digest=policy_digest(run),
        **extra,
    )


def test_run_policy_samples_the_trained_probabilities(state_run: Path) -> None:
    policy = get_policy(str(state_run), policy_digest(state_run))
    assert isinstance(policy, RunPolicy) and not policy.needs_frame
    positions = np.array([[0.1 * i - 0.2, 0.05 * i, -0.2] for i in range(5)])
    probs = policy.policy.probabilities(positions[:, :2].astype(np.float32).reshape(1, -1))[0]
    assert probs.shape == (40,) and abs(probs.sum() - 1.0) < 1e-6
    # Same generator state, same push; the draws follow the policy's probabilities.
    a = [policy(positions, np.random.default_rng(7)) for _ in range(3)]
    assert len(set(a)) == 1
    rng = np.random.default_rng(0)
    draws = np.bincount([policy(positions, rng) for _ in range(4000)], minlength=40) / 4000
    assert np.abs(draws - probs).max() < 0.03
    policy.close()


def test_on_policy_dataset_is_reproducible_and_records_the_weights(
    state_run: Path, tmp_path: Path
) -> None:
    config = _config(state_run)
    one = generate(config, tmp_path / "one.h5", workers=1, show_progress=False)
    two = generate(config, tmp_path / "two.h5", workers=2, show_progress=False)
    with h5py.File(one) as a, h5py.File(two) as b:
        np.testing.assert_array_equal(a["positions"][()], b["positions"][()])
        np.testing.assert_array_equal(a["images"][()], b["images"][()])
        stored = GenerateConfig.from_json(a.attrs["config"])
        assert stored.policy == str(state_run)
        assert stored.policy_digest == policy_digest(state_run)
    # The agent's pushes are not the mixed heuristic's: the positions differ.
    heuristic = generate(
        GenerateConfig(frames=24, questions_per_frame=4, seed=2, min_pushes=3, max_pushes=5),
        tmp_path / "mixed.h5",
        workers=1,
        show_progress=False,
    )
    with h5py.File(one) as a, h5py.File(heuristic) as b:
        assert not np.array_equal(a["positions"][()], b["positions"][()])


def test_a_changed_policy_is_refused(state_run: Path, tmp_path: Path) -> None:
    config = GenerateConfig(
        frames=8,
        questions_per_frame=2,
        min_pushes=1,
        max_pushes=2,
        policy=str(state_run),
        policy_digest="0" * 64,
    )
    with pytest.raises(ValueError, match="changed since"):
        generate(config, tmp_path / "x.h5", workers=1, show_progress=False)
    assert not (tmp_path / "x.h5").exists()


def test_policy_errors_are_one_line(state_run: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown policy"):
        GenerateConfig(policy="nonsense")
    with pytest.raises(ValueError, match="takes no digest"):
        GenerateConfig(policy="mixed", policy_digest="ab")
    cmd = [
        sys.executable,
        "-m",
        "curiosity.cli",
        "generate",
        "--out",
        str(tmp_path / "o.h5"),
        "--frames",
        "8",
        "--no-progress",
        "--policy",
        str(tmp_path / "missing"),
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert "--policy:" in out.stderr and "not a run directory" in out.stderr
    assert not (tmp_path / "o.h5").exists()


@pytest.mark.slow
def test_pixel_runs_need_their_own_frames(tmp_path: Path) -> None:
    from vqa.policies import run_policy_digest

    run = tmp_path / "pixels"
    train(TrainConfig(method="ppo", obs="pixels", **TINY_RUN), run, progress=False)
    with pytest.raises(ValueError, match="trained on 64x64 frames"):
        run_policy_digest(run, resolution=32, render_quality="fast")
    assert run_policy_digest(run, resolution=64, render_quality="fast") == policy_digest(run)
    # A pixel policy acts on the frames the generator records.
    config = GenerateConfig(
        frames=8,
        questions_per_frame=2,
        seed=1,
        min_pushes=1,
        max_pushes=3,
        policy=str(run),
        policy_digest=policy_digest(run),
    )
    path = generate(config, tmp_path / "p.h5", workers=1, show_progress=False)
    with h5py.File(path) as f:
        assert f["images"].shape[0] == 8
        assert json.loads(f.attrs["config"])["policy"] == str(run)
    trained = TrainedPolicy(run)
    assert trained.obs_type == "pixels"
    trained.close()
