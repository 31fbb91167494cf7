"""Stopping runs the way schedulers do (SIGTERM or SIGINT, to the PID or to the process group):
a checkpoint at the next rollout, status.json "interrupted", policy.zip, exit 143 or 130, and a
resume that continues exactly; status.json rewritten on every way out."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from curiosity import stopping
from curiosity.training.config import TrainConfig
from curiosity.training.run import train
from tests.training.helpers import (
    TINY,
    TRAIN_ARGS,
    ane,
    metric_rows,
    start_ane,
    stop_process,
    wait_for_rows,
)

LONG = {**TINY, "steps": 128, "checkpoint_every": 100}
"""Four rollouts; no periodic checkpoint after the first (the stop must write its own)."""


def _signal_self_at_rollout(monkeypatch: pytest.MonkeyPatch, rollout: int, signum: int) -> None:
    """Send ``signum`` to this process at the start of rollout ``rollout`` (as a scheduler
    would, between two Python instructions of the training loop)."""
    from curiosity.training.stop import StopAtRolloutStart

    original = StopAtRolloutStart._on_rollout_start

    def on_rollout_start(self: StopAtRolloutStart) -> None:
        if self.rollouts() == rollout:
            os.kill(os.getpid(), signum)
        original(self)

    monkeypatch.setattr(StopAtRolloutStart, "_on_rollout_start", on_rollout_start)


@pytest.mark.parametrize(
    "signum", [signal.SIGTERM, pytest.param(signal.SIGINT, marks=pytest.mark.slow)]
)
def test_a_stop_signal_checkpoints_and_the_resume_is_exact(
    signum: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    config = TrainConfig(method="ane", obs="state", **LONG)
    train(config, tmp_path / "whole", progress=False)
    with monkeypatch.context() as patch:
        _signal_self_at_rollout(patch, 2, signum)
        with pytest.raises(stopping.Interrupted) as stopped:
            train(config, tmp_path / "cut", progress=False)
    assert stopped.value.signum == signum
    cut = tmp_path / "cut"
    status = json.loads((cut / "status.json").read_text())
    assert status["state"] == "interrupted"
    assert status["timesteps"] == status["checkpoint_timesteps"] == 2 * 32  # at rollout 2
    assert (cut / "policy.zip").is_file() and len(metric_rows(cut)) == 2
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handlers restored
    resumed = train(config, cut, resume=True, progress=False)
    assert resumed["state"] == "finished" and resumed["timesteps"] == 128
    assert metric_rows(cut) == metric_rows(tmp_path / "whole")


def test_stop_requests_duplicates_a_second_signal_and_the_grace(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    with stopping.deferred_stop(grace=60) as request:
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGTERM)  # the group's and the sweep's copy: one stop
        assert request.requested and request.signum == signal.SIGTERM
        monkeypatch.setattr(stopping, "DUPLICATE_S", 0.0)
        with pytest.raises(stopping.Interrupted):  # a later one: stop at once
            os.kill(os.getpid(), signal.SIGINT)
    with pytest.raises(stopping.Interrupted), stopping.deferred_stop(grace=0.05):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):  # the grace's alarm interrupts this loop
            time.sleep(0.01)
    assert signal.getsignal(signal.SIGALRM) is signal.SIG_DFL


def test_descendants_are_found_and_killed() -> None:
    parent = subprocess.Popen(["sh", "-c", "sleep 60 & sleep 60 & wait"])
    try:
        for _ in range(200):
            found = stopping.descendants(parent.pid)
            if len(found) == 2:
                break
            time.sleep(0.02)
        assert len(found) == 2
        stopping.kill_all([parent.pid])
        assert parent.wait(timeout=10) == -signal.SIGKILL
        for _ in range(200):
            if not any(Path(f"/proc/{pid}").exists() for pid in found):
                break
            time.sleep(0.02)
        assert not [p for p in found if _alive(p)]
    finally:
        parent.kill()


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(") ", 1)[1][0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def test_sigterm_ends_any_command_cleanly() -> None:
    """Every command treats SIGTERM as Ctrl-C: one line, exit 143 (here: a blocked answer)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "curiosity.cli", "answer"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdin is not None and process.stdout is not None
        process.stdin.write(
            '{"positions": [[0, 0], [1, 0], [0, 1], [1, 1], [2, 2]], '
            '"question": "There is a blue sphere; are there any red spheres left of it?"}\n'
        )
        process.stdin.flush()
        assert "answer" in process.stdout.readline()  # running, and blocked on its input
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 143
    assert stderr.strip().splitlines()[-1] == "ane answer: interrupted (SIGTERM)"


# -- from the command line, as a scheduler sends them ----------------------------------------

ARGS = [*TRAIN_ARGS, "--checkpoint-every", "1000"]


def _survivors(family: list[int]) -> list[int]:
    for _ in range(100):  # the fork server leaves once its sweep has gone
        alive = [pid for pid in family if _alive(pid)]
        if not alive:
            break
        time.sleep(0.1)
    return alive


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "target"), [(signal.SIGTERM, "pid"), (signal.SIGINT, "group")])
def test_ane_train_stopped_by_a_scheduler(signum: int, target: str, tmp_path: Path) -> None:
    run = tmp_path / "run"
    process = start_ane("train", *ARGS, "--steps", "8192", "--run-dir", str(run))
    wait_for_rows([run], 3, process)
    code, stderr, family = stop_process(process, signum, target)
    assert code == 128 + signum and "Traceback" not in stderr, stderr
    assert stderr.strip().splitlines()[-1].startswith("ane train: interrupted")
    status = json.loads((run / "status.json").read_text())
    assert status["state"] == "interrupted"
    assert status["timesteps"] == status["checkpoint_timesteps"]
    assert len(metric_rows(run)) == status["timesteps"] // 32 and (run / "policy.zip").is_file()
    assert not _survivors(family)
    evaluated = ane("evaluate", str(run), "--episodes", "1")
    assert evaluated.returncode == 0, evaluated.stderr


def _grid(path: Path) -> Path:
    base = {
        "obs": "state",
        "envs": 2,
        "n_steps": 16,
        "max_episode_steps": 20,
        "hidden": 16,
        "checkpoint_every": 1000,
        "pool_size": 32,
        "threads": 1,
    }
    path.write_text(json.dumps({"base": base, "grid": {"method": ["ppo"]}}))
    return path


@pytest.mark.slow
@pytest.mark.parametrize(
    ("signum", "target"),
    [(signal.SIGTERM, "pid"), (signal.SIGINT, "pid"), (signal.SIGTERM, "group")],
)
def test_a_sweep_stopped_by_its_pid_stops_its_runs(
    signum: int, target: str, tmp_path: Path
) -> None:
    """The sweep forwards the signal: its runs checkpoint and stop, no process it started
    outlives it, and the same command resumes them exactly."""
    out = tmp_path / "out"
    sweep = [
        "sweep",
        str(_grid(tmp_path / "g.json")),
        "--seeds",
        "0,1",
        "--jobs",
        "2",
        "--steps",
        "640",
        "--out",
        str(out),
        "--no-progress",
    ]
    process = start_ane(*sweep)
    runs = [out / "method=ppo" / f"seed={seed}" for seed in (0, 1)]
    wait_for_rows(runs, 3, process)
    code, stderr, family = stop_process(process, signum, target)
    assert code == 128 + signum and "Traceback" not in stderr, stderr
    assert len(family) >= 2 and not _survivors(family)
    for run in runs:
        status = json.loads((run / "status.json").read_text())
        assert status["state"] == "interrupted", status
        assert status["timesteps"] == status["checkpoint_timesteps"] < 640
    if (signum, target) != (signal.SIGTERM, "pid"):
        return
    command = [sys.executable, "-m", "curiosity.cli", *sweep]
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    whole = tmp_path / "whole"
    config = {**json.loads((runs[0] / "config.json").read_text()), "steps": 640}
    train(TrainConfig.from_dict(config), whole, progress=False)
    assert metric_rows(runs[0]) == metric_rows(whole)
