"""Answer noise (the ``noise`` study's deviation): symmetric and threshold-band errors on the
ground truth, fixed per state, and their realised rates logged by a real training run."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from curiosity.env.placement import sample_positions
from curiosity.lang import GroundTruthAnswerer, SceneBatch, enumerate_questions
from curiosity.lang.margin import question_margins
from curiosity.rewards.noise import NoisyAnswerer
from curiosity.training.config import TrainConfig
from curiosity.training.run import train

QUESTIONS = enumerate_questions("one_hop")[:40]


def _scenes(n: int, seed: int = 0) -> SceneBatch:
    rng = np.random.default_rng(seed)
    positions = np.stack([sample_positions(rng) for _ in range(n)])
    return SceneBatch(positions=np.concatenate([positions, np.zeros((n, 5, 1))], axis=2))


def test_symmetric_noise_flips_at_its_rate_and_is_fixed_per_state() -> None:
    scenes = _scenes(400)
    truth = GroundTruthAnswerer().answer(QUESTIONS, scenes)
    noisy = NoisyAnswerer(GroundTruthAnswerer(), "symmetric", rate=0.1, seed=3)
    got = noisy.answer(QUESTIONS, scenes)
    assert (got != truth).mean() == pytest.approx(0.1, abs=0.01)  # 16,000 answers
    np.testing.assert_array_equal(noisy.answer(QUESTIONS, scenes), got)  # same state, same answer
    other = NoisyAnswerer(GroundTruthAnswerer(), "symmetric", rate=0.1, seed=4)
    assert (other.answer(QUESTIONS, scenes) != got).mean() > 0.1  # the seed decides the errors
    assert scenes.positions is not None
    moved = SceneBatch(positions=scenes.positions + 1e-9)
    assert (noisy.answer(QUESTIONS, moved) != got).mean() > 0.1  # a new state, new draws


def test_band_noise_only_touches_answers_near_a_relation_edge() -> None:
    scenes = _scenes(400, seed=1)
    truth = GroundTruthAnswerer().answer(QUESTIONS, scenes)
    noisy = NoisyAnswerer(GroundTruthAnswerer(), "band", band=0.05, seed=0)
    got = noisy.answer(QUESTIONS, scenes)
    assert scenes.positions is not None
    near = question_margins(QUESTIONS, scenes.positions) < 0.05
    assert near.any() and not near.all()
    np.testing.assert_array_equal(got[~near], truth[~near])
    assert (got[near] != truth[near]).mean() == pytest.approx(0.5, abs=0.1)  # coin flips


@pytest.mark.parametrize(
    ("kind", "rate", "band"), [("banana", 0.1, 0.0), ("symmetric", 0.0, 0.0), ("band", 0.0, 0.0)]
)
def test_bad_noise_is_refused(kind: str, rate: float, band: float) -> None:
    with pytest.raises(ValueError, match="noise"):
        NoisyAnswerer(GroundTruthAnswerer(), kind, rate=rate, band=band)


def test_config_checks_the_noise() -> None:
    with pytest.raises(ValueError, match="noise-rate"):
        TrainConfig(method="ane", answer_noise="symmetric", noise_rate=0.7)
    with pytest.raises(ValueError, match="ane method"):
        TrainConfig(method="ppo", answer_noise="band")
    with pytest.raises(ValueError, match="noise-band"):
        TrainConfig(method="ane", answer_noise="band", noise_band=0.0)


def test_a_noisy_run_logs_its_realised_error_rate(tmp_path: Path) -> None:
    config = TrainConfig(
        method="ane",
        obs="state",
        task="ordering",
        rung="r1",
        answer_noise="symmetric",
        noise_rate=0.2,
        questions_per_step=8,
        envs=2,
        n_steps=64,
        steps=256,
        hidden=16,
        pool_size=32,
        checkpoint_every=1,
    )
    train(config, tmp_path / "run", progress=False)
    with (tmp_path / "run" / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    accuracy = np.mean([float(r["answer_accuracy"]) for r in rows])
    assert accuracy == pytest.approx(0.8, abs=0.03)  # 4 x 128 steps x 8 questions x 2 states
    assert all(0 <= float(r["flip_precision"]) < 0.5 for r in rows)  # most flips are noise
    again = tmp_path / "again"
    train(config, again, progress=False)
    assert (again / "metrics.csv").read_text().splitlines()[0] == (
        (tmp_path / "run" / "metrics.csv").read_text().splitlines()[0]
    )
    with (again / "metrics.csv").open() as f:
        same = [r["answer_accuracy"] for r in csv.DictReader(f)]
    assert same == [r["answer_accuracy"] for r in rows]  # same seed, same noise
