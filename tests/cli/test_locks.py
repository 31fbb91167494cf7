"""One writer per output: a run directory or a file being written by another process is refused
at once, a lock left by a killed process does not block, and partial files of a killed writer
are cleaned by the next write."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from curiosity.io import atomic_output
from curiosity.io.lock import LockedError, exclusive
from curiosity.training.config import TrainConfig
from curiosity.training.run import train


def test_second_writer_of_a_file_is_refused_and_partials_are_cleaned(tmp_path: Path) -> None:
    out = tmp_path / "data.h5"
    with atomic_output(out) as tmp:
        tmp.write_text("first")
        with pytest.raises(LockedError, match="being written by process"):
            with atomic_output(out):
                pass
    assert out.read_text() == "first" and not list(tmp_path.glob(".*lock"))
    stale = tmp_path / ".data.h5.partial-killed.part0"  # what a kill -9 leaves
    stale.write_text("x")
    with atomic_output(out) as tmp:
        tmp.write_text("second")
    assert out.read_text() == "second" and not stale.exists()


def test_second_train_on_a_run_directory_is_refused(tmp_path: Path) -> None:
    run = tmp_path / "run"
    config = TrainConfig(method="ppo", obs="state", envs=2, n_steps=16, steps=32, hidden=16)
    with exclusive(tmp_path / ".run.lock", "run"):
        with pytest.raises(LockedError, match="run directory"):
            train(config, run, progress=False)
        assert not run.exists()
    train(config, run, progress=False)
    with exclusive(tmp_path / ".run.lock", "run"):
        before = sorted(p.name for p in run.iterdir())
        with pytest.raises(LockedError):
            train(config, run, force=True, progress=False)  # --force never deletes a held run
        assert sorted(p.name for p in run.iterdir()) == before


def test_a_killed_holder_does_not_block(tmp_path: Path) -> None:
    lock = tmp_path / ".out.lock"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\nfrom curiosity.io.lock import exclusive\n"
            f"with exclusive({str(lock)!r}, 'out'):\n    print('held', flush=True)\n"
            "    time.sleep(60)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        with pytest.raises(LockedError, match=str(holder.pid)):
            with exclusive(lock, "out"):
                pass
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=10)
        assert lock.exists()  # left behind by the killed process ...
        with exclusive(lock, "out"):  # ... and taken again at once
            pass
    finally:
        if holder.poll() is None:
            holder.kill()


def test_cli_second_generate_to_the_same_output_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "d.h5"
    with exclusive(tmp_path / ".d.h5.lock", str(out)):
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "curiosity.cli",
                "generate",
                "--out",
                str(out),
                "--frames",
                "4",
                "--no-progress",
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert result.returncode == 2 and "being written by process" in result.stderr
    assert "Traceback" not in result.stderr and not out.exists()
