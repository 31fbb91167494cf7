"""What the training tests share: a tiny run's config, a run's metrics rows and policy weights,
and ``ane`` in a subprocess, run to its end or started and then stopped as a scheduler would."""

from __future__ import annotations

import csv
import io
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import pytest
import torch

TINY = {
    "envs": 2,
    "n_steps": 16,
    "steps": 64,
    "max_episode_steps": 20,
    "hidden": 16,
    "checkpoint_every": 1,
    "pool_size": 32,
}
"""A tiny run's ``TrainConfig`` fields: two rollouts of 2 x 16 steps, a checkpoint each."""

CONTENT_FIELDS = (
    "timesteps",
    "episodes",
    "ext_return_mean",
    "success_rate",
    "int_reward_raw_mean",
    "int_reward_mean",
    "flips_per_step",
    "questions_retired",
    "module_loss",
)
"""The columns of ``metrics.csv`` that a seeded run reproduces (no timings)."""

# One torch thread: with all cores' threads beside other jobs OpenMP oversubscribes the cores and
# a run here went 8x slower (20 against 172 steps/s), past the resume's time limit.
TRAIN_ARGS = [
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
"""``ane train`` flags of a small Ask & Explore run (rollouts of 2 x 16 steps)."""


def metric_rows(run: Path) -> list[dict[str, str]]:
    """The :data:`CONTENT_FIELDS` of each row of the run's ``metrics.csv``."""
    with (run / "metrics.csv").open() as f:
        return [{k: r[k] for k in CONTENT_FIELDS} for r in csv.DictReader(f)]


def policy_params(run: Path) -> dict[str, torch.Tensor]:
    """The policy's tensors in the run's ``policy.zip``."""
    with zipfile.ZipFile(run / "policy.zip") as z:
        return torch.load(io.BytesIO(z.read("policy.pth")), weights_only=True)


def ane(*args: str) -> subprocess.CompletedProcess[str]:
    """``ane ARGS`` in a subprocess, run to its end (5 minutes at most)."""
    return subprocess.run(
        [sys.executable, "-m", "curiosity.cli", *args], capture_output=True, text=True, timeout=300
    )


def start_ane(*args: str) -> subprocess.Popen[str]:
    """``ane ARGS`` started in a subprocess of its own session (so :func:`stop_process` can
    signal its process group), its output piped."""
    return subprocess.Popen(
        [sys.executable, "-m", "curiosity.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def wait_for_rows(
    paths: list[Path], rows: int, process: subprocess.Popen[Any], timeout_s: float = 180
) -> None:
    """Wait until the ``metrics.csv`` of every run in ``paths`` has more than ``rows`` lines;
    fail if the process ends first or ``timeout_s`` passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if all(
            (p / "metrics.csv").is_file()
            and len((p / "metrics.csv").read_text().splitlines()) > rows
            for p in paths
        ):
            return
        if process.poll() is not None:
            pytest.fail(f"the process ended first: {process.communicate()}")
        time.sleep(0.2)
    pytest.fail(f"no metrics in {timeout_s:g} s")


def stop_process(
    process: subprocess.Popen[Any], signum: int, target: str
) -> tuple[int, str, list[int]]:
    """Signal a process of :func:`start_ane` (``pid``) or its process group (``group``);
    returns its exit status, stderr and the descendants it had."""
    from curiosity import stopping

    family = stopping.descendants(process.pid)
    if target == "pid":
        process.send_signal(signum)
    else:
        os.killpg(process.pid, signum)
    try:
        _, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    return process.returncode, stderr, family
