"""Stopping and continuing runs from the command line: Ctrl-C before the first periodic
checkpoint still resumes, and --resume keeps the run's own length."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

from tests.training.helpers import TRAIN_ARGS, ane, start_ane, stop_process, wait_for_rows


@pytest.mark.slow
def test_resume_without_steps_keeps_the_runs_length(tmp_path: Path) -> None:
    run = tmp_path / "run"
    assert ane("train", *TRAIN_ARGS, "--steps", "64", "--run-dir", str(run)).returncode == 0
    again = ane("train", "--resume", "--run-dir", str(run))
    assert again.returncode == 0, again.stderr
    assert json.loads((run / "status.json").read_text())["timesteps"] == 64
    longer = ane("train", "--resume", "--steps", "96", "--run-dir", str(run))
    assert longer.returncode == 0, longer.stderr
    assert json.loads((run / "status.json").read_text())["timesteps"] == 96


@pytest.mark.slow
def test_ctrl_c_before_the_first_periodic_checkpoint_resumes(tmp_path: Path) -> None:
    run = tmp_path / "run"
    process = start_ane(
        "train", *TRAIN_ARGS, "--steps", "8192", "--checkpoint-every", "1000", "--run-dir", str(run)
    )
    # wait for two rollouts of metrics (of 256: the run is long enough to be interrupted)
    wait_for_rows([run], 2, process, timeout_s=120)
    code, stderr, _ = stop_process(process, signal.SIGINT, "pid")
    assert code != 0 and "Traceback" not in stderr
    status = json.loads((run / "status.json").read_text())
    assert status["state"] == "interrupted"
    resumed = ane("train", "--resume", "--run-dir", str(run))
    assert resumed.returncode == 0, resumed.stderr
    assert json.loads((run / "status.json").read_text())["state"] == "finished"
    assert json.loads((run / "status.json").read_text())["timesteps"] == 8192


@pytest.mark.slow
def test_a_run_of_another_versions_rung_is_not_resumed(tmp_path: Path) -> None:
    """A rung is named in the config; its thresholds are recorded beside it, and a run trained
    under other thresholds for the same name is refused by --resume and by a sweep."""
    from curiosity.env.tasks import LADDER
    from curiosity.experiments.plan import ConfigMismatch, inspect_run

    run = tmp_path / "run"
    ordering = ["--task", "ordering", "--rung", "r1", "--max-episode-steps", "20"]
    assert (
        ane("train", *TRAIN_ARGS, *ordering, "--steps", "64", "--run-dir", str(run)).returncode == 0
    )
    meta = json.loads((run / "metadata.json").read_text())
    assert meta["task_rule"] == {"ordering_min_cosine": LADDER["r1"].min_cosine}
    config = json.loads((run / "config.json").read_text())
    assert inspect_run(run, {**config, "steps": 96}).action == "extend"
    meta["task_rule"] = {"ordering_min_cosine": 0.35}  # r1 as an older version had it
    (run / "metadata.json").write_text(json.dumps(meta))
    again = ane("train", "--resume", "--steps", "96", "--run-dir", str(run))
    assert again.returncode != 0 and "Traceback" not in again.stderr
    assert "rung r1 was {'ordering_min_cosine': 0.35}" in again.stderr.strip().splitlines()[-1]
    assert json.loads((run / "status.json").read_text())["timesteps"] == 64
    with pytest.raises(ConfigMismatch, match="another task rule"):
        inspect_run(run, {**config, "steps": 96})
