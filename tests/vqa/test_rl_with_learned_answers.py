"""Ask & Explore training with answers from a learned VQA checkpoint (the ``vqa`` plugin)."""

from __future__ import annotations

import csv
import hashlib
import json
import math
from pathlib import Path

import pytest

from curiosity.training.config import TrainConfig
from curiosity.training.run import train
from tests.vqa.helpers import TINY_MODEL, trained_run
from vqa.vocab import VocabularyError, build_vocabulary, language_vocabulary

TINY = {
    "envs": 2,
    "n_steps": 16,
    "steps": 64,
    "max_episode_steps": 20,
    "hidden": 16,
    "pool_size": 32,
    "questions_per_step": 4,
}


@pytest.fixture(scope="module")
def checkpoint(small_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return trained_run(small_dataset, tmp_path_factory.mktemp("vqa")) / "best.pt"


@pytest.mark.parametrize("obs", ["state", "pixels"])
@pytest.mark.parametrize("method", ["ane", "ane-icm"])
def test_learned_answers_train_and_log_agreement(
    checkpoint: Path, obs: str, method: str, tmp_path: Path
) -> None:
    run = tmp_path / "run"
    status = train(
        TrainConfig(method=method, obs=obs, answers="vqa", vqa_checkpoint=str(checkpoint), **TINY),
        run,
        progress=False,
    )
    assert status["state"] == "finished"
    with (run / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    accuracy = float(rows[-1]["answer_accuracy"])
    assert 0.0 <= accuracy <= 1.0 and not math.isnan(accuracy)
    assert json.loads((run / "config.json").read_text())["answers"] == "vqa"
    # the checkpoint's identity, wherever it lies
    meta = json.loads((run / "metadata.json").read_text())
    assert meta["vqa_checkpoint_sha256"] == hashlib.sha256(checkpoint.read_bytes()).hexdigest()


def test_unencodable_questions_fail_before_training(checkpoint: Path, tmp_path: Path) -> None:
    import torch

    from vqa.model import CnnLstm
    from vqa.training.checkpoint import load_checkpoint, save_checkpoint

    words = [t for t in language_vocabulary().token_to_idx if "<" not in t and t != "purple"]
    small = build_vocabulary(words)
    data = load_checkpoint(checkpoint)
    model = CnnLstm(len(small), **TINY_MODEL)
    bad = tmp_path / "no-purple.pt"
    kept = {k: v for k, v in data.items() if k not in ("format", "format_version")}
    save_checkpoint(
        bad,
        {
            **kept,
            "model_kwargs": {**data["model_kwargs"], "vocab_size": len(small)},
            "state_dict": model.state_dict(),
            "vocab": json.loads(small.to_json()),
        },
    )
    assert torch.load(bad, weights_only=True)["model_kwargs"]["vocab_size"] == len(small)
    run = tmp_path / "run"
    with pytest.raises(VocabularyError, match="'purple'"):
        train(
            TrainConfig(
                method="ane",
                obs="state",
                answers="vqa",
                vqa_checkpoint=str(bad),
                **{**TINY, "pool_size": 256},
            ),
            run,
            progress=False,
        )
    assert not run.exists()  # nothing was started or left behind
