"""A training run gives back the process-wide settings it changes: torch's threads, denormal
flushing and distribution validation, and the global generators of Python, NumPy and torch."""

from __future__ import annotations

import random
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from curiosity.training.config import TrainConfig
from curiosity.training.run import train
from curiosity.training.torch_scope import flushes_denormals, restored_globals


def _globals() -> dict[str, Any]:
    return {
        "threads": torch.get_num_threads(),
        "flush": flushes_denormals(),
        "validate": torch.distributions.Distribution._validate_args,
        "python": random.getstate(),
        "numpy": repr(np.random.get_state()),
        "torch": torch.get_rng_state().tolist(),
    }


@pytest.fixture
def unusual_globals() -> Iterator[dict[str, Any]]:
    """Settings no run uses (one thread, no flushing, validation on, generators at seed 123),
    put back as they were after the test."""
    with restored_globals():
        torch.set_num_threads(1)
        torch.set_flush_denormal(False)
        torch.distributions.Distribution.set_default_validate_args(True)
        random.seed(123)
        np.random.seed(123)
        torch.manual_seed(123)
        yield _globals()


def test_flushes_denormals_reads_the_setting() -> None:
    with restored_globals():
        torch.set_flush_denormal(True)
        assert flushes_denormals()
        torch.set_flush_denormal(False)
        assert not flushes_denormals()


def test_train_restores_the_settings_and_generators(
    tmp_path: Path, unusual_globals: dict[str, Any]
) -> None:
    config = TrainConfig(
        method="ane",
        obs="state",
        envs=2,
        n_steps=16,
        steps=32,
        hidden=16,
        pool_size=32,
        vec_env="dummy",
        threads=2,
        seed=5,
    )
    train(config, tmp_path / "run", progress=False)
    assert _globals() == unusual_globals


def test_the_settings_come_back_when_the_block_raises(unusual_globals: dict[str, Any]) -> None:
    with pytest.raises(RuntimeError), restored_globals():
        torch.set_num_threads(2)
        torch.set_flush_denormal(True)
        torch.distributions.Distribution.set_default_validate_args(False)
        drawn = (random.random(), np.random.random(), torch.rand(1))
        assert drawn
        raise RuntimeError("a failed run")
    assert _globals() == unusual_globals
