"""The vqa package's errors of input are the curiosity.errors family (so ``ane`` reports them in
one line with exit status 2, and anything else as a bug), and still the built-in errors a
library caller catches."""

from __future__ import annotations

from pathlib import Path

import pytest

from curiosity.errors import CommandError, InputError, NoDirectoryError


def test_the_vqa_errors_are_input_errors_and_value_errors() -> None:
    from vqa.dataset.format import DatasetError
    from vqa.training.checkpoint import CheckpointError
    from vqa.vocab import VocabularyError

    for error in (CheckpointError, DatasetError, VocabularyError):
        assert issubclass(error, InputError) and issubclass(error, ValueError), error


@pytest.mark.parametrize("device", ["tpu", "cuda:x", "cpu:0", ""])
def test_an_unknown_device_is_refused_by_the_config(device: str) -> None:
    from vqa.training.config import TrainConfig

    with pytest.raises(InputError, match="unknown device"):
        TrainConfig(data="d.h5", out="o", device=device)
    for good in ("cpu", "cuda", "cuda:1"):
        assert TrainConfig(data="d.h5", out="o", device=good).device == good


def test_config_checks_are_input_errors() -> None:
    from vqa.dataset.config import GenerateConfig
    from vqa.training.config import TrainConfig

    with pytest.raises(InputError, match="resolution must be between"):
        GenerateConfig(resolution=4)
    with pytest.raises(InputError, match="lr must be positive"):
        TrainConfig(data="d.h5", out="o", lr=-1.0)
    with pytest.raises(InputError, match="position_refine"):
        TrainConfig.from_dict({"data": "d.h5", "out": "o", "position_refine": 15})


def test_a_report_whose_folder_cannot_be_made_is_refused(tmp_path: Path) -> None:
    from vqa.evaluation.evaluate import write_report

    (tmp_path / "file").write_text("in the way")
    with pytest.raises(NoDirectoryError, match="a file is in the way"):
        write_report({}, tmp_path / "file" / "eval")
    assert issubclass(NoDirectoryError, CommandError)
