"""Tiny real datasets, generated once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from vqa.dataset.config import GenerateConfig
from vqa.dataset.generate import generate

SMALL = GenerateConfig(
    frames=150,
    questions_per_frame=6,
    families=("one_hop", "two_hop", "three_hop"),
    seed=11,
    holdout_fraction=0.25,
    min_pushes=3,
    max_pushes=8,
)


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("datasets") / "small.h5"
    generate(SMALL, path, workers=1, show_progress=False)
    return path
