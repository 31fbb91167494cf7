"""Short real training runs: every method and observation type, determinism, resume, errors."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest
import torch

from curiosity.training.config import TrainConfig
from curiosity.training.evaluate import evaluate
from curiosity.training.run import train
from tests.training.helpers import TINY, ane, metric_rows, policy_params


@pytest.mark.parametrize("obs", ["state", "pixels"])
@pytest.mark.parametrize("method", ["ppo", "ane", "ane-icm", "icm", "rnd"])
def test_every_method_trains(method: str, obs: str, tmp_path: Path) -> None:
    run = tmp_path / "run"
    extra = {"questions_per_step": 8} if method.startswith("ane") else {}
    status = train(TrainConfig(method=method, obs=obs, **TINY, **extra), run, progress=False)
    assert status["state"] == "finished" and status["timesteps"] == 64
    config = json.loads((run / "config.json").read_text())
    assert config["method"] == method and config["n_epochs"] == (4 if method == "rnd" else 3)
    assert {"git_commit", "versions", "cpu"} <= set(json.loads((run / "metadata.json").read_text()))
    rows = metric_rows(run)
    assert len(rows) == 2
    if method == "ppo":
        assert float(rows[-1]["int_reward_raw_mean"]) == 0.0
    else:
        assert float(rows[-1]["int_reward_raw_mean"]) > 0.0
    if method in ("icm", "rnd", "ane-icm"):
        assert (run / "curiosity.pt").is_file() and rows[-1]["module_loss"] != ""
    if method.startswith("ane"):
        schedule = json.loads((run / "questions.json").read_text())
        assert len(schedule["questions"]) == 32
    assert list((run / "tb").rglob("events.out.tfevents.*"))
    with (run / "metrics.csv").open() as f:
        last = list(csv.DictReader(f))[-1]
    per_question = last["flips_per_question"]
    if method.startswith("ane"):
        assert float(per_question) == pytest.approx(float(last["flips_per_step"]) / 8, rel=1e-5)
    else:
        assert per_question == ""  # no questions asked
    assert 0 < float(last["pair_distance"]) and 0 < float(last["x_span"]) < 4.0
    assert 0 <= float(last["ordered_pairs"]) <= 4
    result = evaluate(run, episodes=2)
    assert 0.0 <= result["success_rate"] <= 1.0 and (run / "eval.json").is_file()


def test_pure_exploration_hides_extrinsic_reward(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(TrainConfig(method="ane", obs="state", intrinsic_only=True, **TINY), run, progress=False)
    assert json.loads((run / "config.json").read_text())["intrinsic_only"] is True
    assert len(metric_rows(run)) == 2


def test_same_seed_same_run(tmp_path: Path) -> None:
    config = TrainConfig(method="ane-icm", obs="state", seed=5, **TINY)
    train(config, tmp_path / "a", progress=False)
    train(config, tmp_path / "b", progress=False)
    assert metric_rows(tmp_path / "a") == metric_rows(tmp_path / "b")
    pa, pb = policy_params(tmp_path / "a"), policy_params(tmp_path / "b")
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    train(
        TrainConfig(method="ane-icm", obs="state", seed=6, **TINY), tmp_path / "c", progress=False
    )
    pc = policy_params(tmp_path / "c")
    assert not all(torch.equal(pa[k], pc[k]) for k in pa)


@pytest.mark.parametrize(
    ("method", "gae"),
    [
        ("ane", "non-episodic"),
        ("rnd", "non-episodic"),
        ("ane", "two-stream"),
        ("rnd", "two-stream"),
    ],
)
def test_resume_continues_the_same_curve(method: str, gae: str, tmp_path: Path) -> None:
    from curiosity.io.tree import load_tree

    long = {**TINY, "steps": 128, "gae": gae}
    train(TrainConfig(method=method, obs="state", **long), tmp_path / "whole", progress=False)
    train(
        TrainConfig(method=method, obs="state", **{**TINY, "gae": gae}),
        tmp_path / "half",
        progress=False,
    )
    train(
        TrainConfig(method=method, obs="state", **long),
        tmp_path / "half",
        resume=True,
        progress=False,
    )
    assert metric_rows(tmp_path / "whole") == metric_rows(tmp_path / "half")
    pa, pb = policy_params(tmp_path / "whole"), policy_params(tmp_path / "half")
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    if gae == "two-stream":  # and the intrinsic critic: weights and Adam state
        whole, half = (
            load_tree(tmp_path / run / "checkpoint" / "state")["int_critic"]
            for run in ("whole", "half")
        )
        assert whole["optimizer"]["state"] and _equal(whole, half)


def _equal(a: Any, b: Any) -> bool:
    """Whether two nested states (dicts, lists, tensors, numbers) are bitwise equal."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and torch.equal(a, b)
    return bool(a == b)


@pytest.mark.parametrize(("method", "obs"), [("ane", "state"), ("icm", "pixels")])
def test_batched_and_reference_vec_envs_train_the_same_run(
    method: str, obs: str, tmp_path: Path
) -> None:
    """The default batched env (one worker besides the trainer) and SB3's DummyVecEnv give the
    same metrics and weights for the same seed."""
    runs = {}
    for vec, workers in (("dummy", None), ("batched", 1), ("batched", 0)):
        run = tmp_path / f"{vec}{workers}"
        config = TrainConfig(
            method=method,
            obs=obs,
            vec_env=vec,
            workers=workers,
            threads=1,
            **{**TINY, "max_episode_steps": 6},
        )
        train(config, run, progress=False)
        runs[run] = (metric_rows(run), policy_params(run))
    (rows, params), *others = runs.values()
    assert float(rows[-1]["episodes"]) >= 10  # auto-resets happened
    for other_rows, other_params in others:
        assert other_rows == rows
        assert all(torch.equal(params[k], other_params[k]) for k in params)


def test_run_dir_is_never_overwritten_without_force(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(TrainConfig(method="ppo", obs="state", **TINY), run, progress=False)
    with pytest.raises(FileExistsError, match="--force"):
        train(TrainConfig(method="ppo", obs="state", **TINY), run, progress=False)
    train(TrainConfig(method="ppo", obs="state", **TINY), run, force=True, progress=False)
    with pytest.raises(FileNotFoundError, match="cannot resume"):
        train(
            TrainConfig(method="ppo", obs="state", **TINY),
            tmp_path / "new",
            resume=True,
            progress=False,
        )


@pytest.mark.slow
def test_cli_train_and_evaluate(tmp_path: Path) -> None:
    run = tmp_path / "run"
    result = ane(
        "train",
        "--method",
        "ane",
        "--obs",
        "state",
        "--steps",
        "64",
        "--envs",
        "2",
        "--n-steps",
        "16",
        "--run-dir",
        str(run),
        "--no-progress",
    )
    assert result.returncode == 0, result.stderr
    again = ane("train", "--steps", "64", "--run-dir", str(run))
    assert again.returncode == 2 and "--force" in again.stderr and "Traceback" not in again.stderr
    evaluated = ane("evaluate", str(run), "--episodes", "2")
    assert evaluated.returncode == 0, evaluated.stderr
    printed = json.loads(evaluated.stdout)
    assert printed["episodes"] == 2
    # an almost untrained policy pushes about at random: it moves some sphere on most pushes
    moved = printed["sphere_displacement"]
    assert list(moved) == ["red", "blue", "green", "purple", "cyan"]
    assert all(v >= 0 for v in moved.values()) and sum(moved.values()) > 0
    assert 0.5 < printed["moving_pushes"] <= 1
    missing = ane("evaluate", str(tmp_path / "nothing"))
    assert missing.returncode == 2 and "Traceback" not in missing.stderr


def test_learned_answers_need_a_checkpoint() -> None:
    with pytest.raises(ValueError, match="checkpoint"):
        TrainConfig(method="ane", answers="vqa")
    with pytest.raises(ValueError, match="ane methods"):
        TrainConfig(method="icm", answers="vqa", vqa_checkpoint="x.pt")
