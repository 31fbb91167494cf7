"""Shared helpers of the VQA model tests (no tests here): tiny configs and a cached tiny run.

The tiny run is trained once per session on the ``small_dataset`` fixture (150 frames, one- to
three-hop questions) and shared by the model, train, eval and answerer tests.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from vqa.training.train import TrainConfig

TINY_MODEL: dict[str, Any] = {
    "cnn_channels": 8,
    "cnn_proj_dim": 16,
    "wordvec_dim": 16,
    "rnn_dim": 16,
    "fc_dims": (32,),
}
"""A model small enough to train in seconds on two cores."""


def tiny_config(data: Path, out: Path, **overrides: Any) -> TrainConfig:
    """A fast TrainConfig (one thread, no workers, no progress bar); ``overrides`` by the flat
    names of :meth:`TrainConfig.to_dict`."""
    values: dict[str, Any] = {
        "data": str(data),
        "out": str(out),
        "epochs": 2,
        "batch_frames": 16,
        "threads": 1,
        "workers": 0,
        "seed": 3,
        **TINY_MODEL,
    }
    values.update(overrides)
    return TrainConfig.from_dict(values)


@functools.cache
def trained_run(data: Path, root: Path) -> Path:
    """Train the tiny model once (cached per dataset path) and return its run folder."""
    from vqa.training.train import train

    out = root / "tiny-run"
    train(tiny_config(data, out, lr=2e-3), show_progress=False)
    return out


def answer_blank_frames(answerer: Any, question: str, size: int = 64) -> Any:
    """A learned answerer's answers to one question on two blank frames, checked to be one
    boolean per frame (the end-to-end check of a trained run's checkpoint)."""
    import numpy as np

    from curiosity.lang.answerer import SceneBatch

    answers = answerer.answer([question], SceneBatch(frames=np.zeros((2, size, size, 3), np.uint8)))
    assert answers.shape == (2, 1) and answers.dtype == bool
    return answers
