"""Resume verifies what it keeps: a torn or garbled metrics.csv, a corrupt checkpoint, metadata
or question schedule is a one-line error naming the file (nothing changed), a torn last row
written after the checkpoint is dropped with a warning; no steps below the run's; a refused
seed leaves no run directory."""

from __future__ import annotations

import json
import logging
import shutil
from pathlib import Path

import pytest

from curiosity.training.config import TrainConfig
from curiosity.training.run import train
from tests.training.helpers import TINY, ane, metric_rows

CONFIG = TrainConfig(method="ane", obs="state", **{**TINY, "steps": 128})


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished run of 4 rollouts (do not modify it: copy it)."""
    run = tmp_path_factory.mktemp("resume") / "run"
    train(CONFIG, run, progress=False)
    return run


@pytest.fixture
def run(finished: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "run"
    shutil.copytree(finished, copy)
    return copy


def _resume(run: Path, steps: int = 160) -> dict:
    return train(
        TrainConfig(**{**CONFIG.__dict__, "steps": steps}), run, resume=True, progress=False
    )


def _snapshot(run: Path) -> dict[str, bytes]:
    return {f.name: f.read_bytes() for f in run.iterdir() if f.is_file()}


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "damage", "message"),
    [
        (
            "metrics.csv",
            "half",
            r"metrics\.csv (ends at step [0-9,]+|has no rows) but the checkpoint .* step 128",
        ),
        ("metrics.csv", "bytes", r"metrics\.csv is not UTF-8 text"),
        ("metrics.csv", "row", r"metrics\.csv line 3 is not a complete row"),
        ("metadata.json", "bytes", r"metadata\.json is not valid JSON"),
        ("metadata.json", "list", r"metadata\.json is not a JSON object"),
        ("questions.json", "half", r"questions\.json is not valid JSON"),
        ("checkpoint/state.json", "half", r"state\.json is corrupt"),
        ("checkpoint/state.npz", "half", r"state\.npz is corrupt"),
    ],
)
def test_a_damaged_file_is_an_error_naming_it(
    run: Path, name: str, damage: str, message: str
) -> None:
    path = run / name
    data = path.read_bytes()
    if damage == "half":
        data = data[: len(data) // 2 + 7]  # truncate -s 50%, into a row
    elif damage == "bytes":
        data = data[:40] + b"\xff\xfe\x80" + data[43:]
    elif damage == "row":
        lines = data.splitlines(keepends=True)
        data = b"".join([lines[0], lines[1], lines[2][:30] + b"\n", *lines[3:]])
    else:
        data = b"[1, 2]\n"
    path.write_bytes(data)
    before = _snapshot(run)
    with pytest.raises(ValueError, match=message) as error:
        _resume(run)
    assert "\n" not in str(error.value)
    if name in ("metadata.json", "questions.json"):  # refused before anything was changed
        assert _snapshot(run) == before
    else:  # refused after the config took the new steps: status.json says so
        status = json.loads((run / "status.json").read_text())
        readable = 0 if name == "checkpoint/state.json" else 128  # its steps, where readable
        assert status["state"] == "failed" and name.split("/")[-1] in status["error"]
        assert status["timesteps"] == status["checkpoint_timesteps"] == readable


@pytest.mark.slow
def test_a_torn_last_row_after_the_checkpoint_is_dropped(
    run: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """A run killed while writing the row after its checkpoint: that row is dropped with a
    warning and written again by the resumed run."""
    rows = metric_rows(run)
    with (run / "metrics.csv").open("a") as f:
        f.write("160,5,3,0.6")  # cut short: no line end
    with caplog.at_level(logging.WARNING):
        status = _resume(run)
    assert status["state"] == "finished" and status["timesteps"] == 160
    assert any("dropped its last row" in r.getMessage() for r in caplog.records)
    again = metric_rows(run)
    assert again[:4] == rows and len(again) == 5 and again[4]["timesteps"] == "160"


@pytest.mark.slow
def test_steps_below_the_runs_are_refused(run: Path) -> None:
    done = ane("train", "--resume", "--steps", "64", "--run-dir", str(run))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "--steps 64 is below the 128 steps" in done.stderr.strip().splitlines()[-1]


@pytest.mark.parametrize("seed", [-1, 2**32, 2**63])
def test_a_refused_seed_leaves_no_run_directory(seed: int, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="[Ss]eed"):
        train(TrainConfig(**{**CONFIG.__dict__, "seed": seed}), tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()
