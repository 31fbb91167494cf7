"""Bad options are refused before any work, in one line that says what to change, with exit 2
(the probes of the reliability issue)."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import pytest


def _ane(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "curiosity.cli", *args], capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("data") / "tiny.h5"
    result = _ane("generate", "--out", str(path), "--frames", "6", "--no-progress")
    assert result.returncode == 0, result.stderr
    return path


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["train", "--answers", "foo", "--run-dir", "{tmp}/r"], "unknown answer source 'foo'"),
        (
            ["train", "--n-steps", "1", "--envs", "1", "--run-dir", "{tmp}/r"],
            "at least 2 transitions",
        ),
        (["train", "--batch-size", "1", "--run-dir", "{tmp}/r"], "batch size must be between 2"),
        (["train", "--device", "tpu", "--run-dir", "{tmp}/r"], "unknown device 'tpu'"),
        (["train", "--workers", "8", "--run-dir", "{tmp}/r"], "workers must be between 0"),
        (
            ["generate", "--out", "{tmp}/q.h5", "--frames", "4", "--questions-per-frame", "100000"],
            "questions per frame must be at most 320",
        ),
        (["generate", "--out", "{tmp}", "--frames", "4", "--overwrite"], "is a directory"),
        (
            ["eval-vqa", "{tmp}/none.pt", "--data", "{data}", "--batch-frames", "0"],
            "--batch-frames: must be a positive integer",
        ),
        (["inspect", "{data}", "--count", "0"], "--count: must be a positive integer"),
        (
            ["train-vqa", "--data", "{data}", "--out", "{tmp}/v", "--time-limit", "-1"],
            "--time-limit: must be a positive number, got -1",
        ),
        (["report", "{data}"], "is a file, not a sweep directory"),
        (
            ["eval-vqa", "{tmp}/evil.pt", "--data", "{data}"],
            "not loaded because loading them could",
        ),
    ],
)
def test_refused_in_one_line(args: list[str], message: str, dataset: Path, tmp_path: Path) -> None:
    (tmp_path / "evil.pt").write_bytes(pickle.dumps({"a": object}))
    filled = [a.format(tmp=tmp_path, data=dataset) for a in args]
    result = _ane(*filled)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr
    assert "weights_only=False" not in result.stderr
    assert not (tmp_path / "r").exists() and not (tmp_path / "q.h5").exists()


def test_cuda_without_a_gpu_is_refused_before_work(dataset: Path, tmp_path: Path) -> None:
    import torch

    if torch.cuda.is_available():
        pytest.skip("a GPU is visible")
    for args in (
        ["train", "--device", "cuda", "--run-dir", str(tmp_path / "r")],
        ["train-vqa", "--data", str(dataset), "--out", str(tmp_path / "v"), "--device", "cuda"],
    ):
        result = _ane(*args)
        assert result.returncode == 2 and "no CUDA GPU is visible" in result.stderr
    assert not (tmp_path / "r").exists() and not (tmp_path / "v").exists()


def test_failed_train_vqa_leaves_no_folder(dataset: Path, tmp_path: Path) -> None:
    """A 6-frame file has no validation split: the run fails and removes the folder it made."""
    result = _ane("train-vqa", "--data", str(dataset), "--out", str(tmp_path / "v"))
    assert result.returncode == 2 and "no validation frames" in result.stderr
    assert not (tmp_path / "v").exists()
