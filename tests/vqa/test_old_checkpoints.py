"""Checkpoints saved before the model config had one definition still load and answer the same.

``docs/vqa/grounded/idle-default/best.pt`` was saved with the flat training config of that
time (``aux_hidden``, no ``rnn_dropout``) and the flat model arguments of the hand-written
mapping (no ``rnn_dropout`` or ``num_answers``); its answers are pinned here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from vqa.training.checkpoint import load_checkpoint, model_from_checkpoint
from vqa.training.config import TrainConfig
from vqa.vocab import Vocabulary

COMMITTED = Path(__file__).parents[2] / "docs" / "vqa" / "grounded" / "idle-default" / "best.pt"
QUESTIONS = (
    "Is there a red sphere to the left of the blue sphere?",
    "Is there a green sphere behind the purple sphere?",
)
LOGITS = [
    [-0.00012671496369875968, -8.973633766174316],
    [-0.11046159267425537, -2.25780987739563],
]
"""The committed model's logits on two seeded random frames, measured with the code that saved
it."""


def test_the_committed_checkpoint_loads_and_answers_as_before() -> None:
    data = load_checkpoint(COMMITTED)
    assert "aux_hidden" in data["train_config"] and "rnn_dropout" not in data["model_kwargs"]
    model = model_from_checkpoint(data)
    vocab = Vocabulary.from_json(data["vocab"])
    tokens = torch.from_numpy(vocab.encode_many(list(QUESTIONS))).long()
    images = torch.from_numpy(
        np.random.default_rng(0).integers(0, 256, (2, 3, 64, 64), dtype=np.uint8)
    )
    with torch.no_grad():
        logits = model(images, tokens, torch.tensor([0, 1]))
    torch.testing.assert_close(logits, torch.tensor(LOGITS), rtol=0, atol=1e-5)


def test_the_committed_training_config_reads_as_the_same_model() -> None:
    data = load_checkpoint(COMMITTED)
    config = TrainConfig.from_dict(data["train_config"])
    stored = model_from_checkpoint(data).config
    assert config.model_config(47, 64, objects=5) == stored
