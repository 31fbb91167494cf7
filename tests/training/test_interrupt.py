"""Stopping and continuing runs from the command line: Ctrl-C before the first periodic
checkpoint still resumes, and --resume keeps the run's own length."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.training.test_train_runs import _ane

# One torch thread: with all cores' threads beside other jobs OpenMP oversubscribes the cores and
# a run here went 8x slower (20 against 172 steps/s), past the resume's time limit.
ARGS = [
    "--method",
    "ane",
    "--obs",
    "state",
    "--envs",
    "2",
    "--n-steps",
    "16",
    "--threads",
    "1",
    "--no-progress",
]


@pytest.mark.slow
def test_resume_without_steps_keeps_the_runs_length(tmp_path: Path) -> None:
    run = tmp_path / "run"
    assert _ane("train", *ARGS, "--steps", "64", "--run-dir", str(run)).returncode == 0
    again = _ane("train", "--resume", "--run-dir", str(run))
    assert again.returncode == 0, again.stderr
    assert json.loads((run / "status.json").read_text())["timesteps"] == 64
    longer = _ane("train", "--resume", "--steps", "96", "--run-dir", str(run))
    assert longer.returncode == 0, longer.stderr
    assert json.loads((run / "status.json").read_text())["timesteps"] == 96


@pytest.mark.slow
def test_ctrl_c_before_the_first_periodic_checkpoint_resumes(tmp_path: Path) -> None:
    run = tmp_path / "run"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "curiosity.cli",
            "train",
            *ARGS,
            "--steps",
            "8192",
            "--checkpoint-every",
            "1000",
            "--run-dir",
            str(run),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        # wait for two rollouts of metrics (of 256: the run is long enough to be interrupted)
        while time.monotonic() < deadline:
            metrics = run / "metrics.csv"
            if metrics.is_file() and len(metrics.read_text().splitlines()) >= 3:
                break
            time.sleep(0.2)
        else:
            pytest.fail("the run wrote no metrics in 120 s")
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode != 0 and "Traceback" not in stderr
    status = json.loads((run / "status.json").read_text())
    assert status["state"] == "interrupted"
    resumed = _ane("train", "--resume", "--run-dir", str(run))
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
    assert _ane("train", *ARGS, *ordering, "--steps", "64", "--run-dir", str(run)).returncode == 0
    meta = json.loads((run / "metadata.json").read_text())
    assert meta["task_rule"] == {"ordering_min_cosine": LADDER["r1"].min_cosine}
    config = json.loads((run / "config.json").read_text())
    assert inspect_run(run, {**config, "steps": 96}).action == "extend"
    meta["task_rule"] = {"ordering_min_cosine": 0.35}  # r1 as an older version had it
    (run / "metadata.json").write_text(json.dumps(meta))
    again = _ane("train", "--resume", "--steps", "96", "--run-dir", str(run))
    assert again.returncode != 0 and "Traceback" not in again.stderr
    assert "rung r1 was {'ordering_min_cosine': 0.35}" in again.stderr.strip().splitlines()[-1]
    assert json.loads((run / "status.json").read_text())["timesteps"] == 64
    with pytest.raises(ConfigMismatch, match="another task rule"):
        inspect_run(run, {**config, "steps": 96})
