"""One-line errors that name what is wrong: a dead world worker, a run in progress, the inputs
of ane report; and no more generation workers than there is work."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from curiosity.errors import CommandError
from curiosity.experiments.results import read_results
from tests.experiments.test_results import FIXTURE


def test_a_dead_world_worker_is_a_one_line_error_naming_it() -> None:
    from curiosity.env.pool import WorkerError, WorldPool

    pool = WorldPool(2, {"obs_type": "state"}, 20, workers=1)
    try:
        pool.reset([0, 1])
        _, process = pool._workers[0]
        os.kill(process.pid, signal.SIGKILL)
        process.join(timeout=10)
        with pytest.raises(WorkerError) as error:
            for _ in range(3):  # the send or the reply fails, whichever comes first
                pool.step(np.zeros(2, dtype=int))
        assert isinstance(error.value, CommandError)  # a user-facing error, not "internal"
        message = str(error.value)
        assert f"clevr-worlds-1-2 (pid {process.pid}) was killed by SIGKILL" in message
        assert "\n" not in message
    finally:
        pool.close()


def test_evaluating_a_run_in_progress_says_so(tmp_path: Path) -> None:
    from curiosity.runs import writer_lock
    from curiosity.training.config import TrainConfig
    from curiosity.training.policy import read_run_config

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(TrainConfig(obs="state").to_json())
    with writer_lock(run), pytest.raises(FileNotFoundError, match=r"is in progress \(process"):
        read_run_config(run)
    with pytest.raises(FileNotFoundError, match="has no saved policy"):
        read_run_config(run)  # stopped: no longer in progress


Edit = Callable[[list[str], list[dict[str, str]]], tuple[list[str], list[dict[str, str]]]]


def _edit_runs(root: Path, edit: Edit) -> None:
    path = root / "runs.csv"
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        fields, rows = list(reader.fieldnames or []), list(reader)
    fields, rows = edit(fields, rows)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)


def _no_final_success(
    fields: list[str], rows: list[dict[str, str]]
) -> tuple[list[str], list[dict[str, str]]]:
    for row in rows:
        del row["final_success"]
    return [f for f in fields if f != "final_success"], rows


def _text_seed(
    fields: list[str], rows: list[dict[str, str]]
) -> tuple[list[str], list[dict[str, str]]]:
    config = json.loads(rows[0]["config"])
    rows[0]["config"] = json.dumps({**config, "seed": "zero"})
    return fields, rows


def _text_seed_cell(
    fields: list[str], rows: list[dict[str, str]]
) -> tuple[list[str], list[dict[str, str]]]:
    rows[0]["seed"] = "one"
    return fields, rows


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_no_final_success, r"runs\.csv has no column final_success"),
        (_text_seed, r"runs\.csv: run .* has a non-integer seed 'zero'"),
        (_text_seed_cell, r"runs\.csv: run .* has a non-integer seed 'one'"),
    ],
)
def test_report_refuses_runs_it_cannot_read(edit: Edit, message: str, tmp_path: Path) -> None:
    root = tmp_path / "tiny"
    shutil.copytree(FIXTURE / "tiny", root)
    _edit_runs(root, edit)
    with pytest.raises(CommandError, match=message):
        read_results(root)


def test_report_refuses_an_empty_curve_and_a_bad_or_missing_study(tmp_path: Path) -> None:
    root = tmp_path / "tiny"
    shutil.copytree(FIXTURE / "tiny", root)
    read_results(root)  # as committed: fine
    curves = root / "curves.csv"
    with curves.open(newline="") as f:
        reader = csv.DictReader(f)
        fields, rows = list(reader.fieldnames or []), list(reader)
    first = rows[0]["run"]
    for row in rows:
        if row["run"] == first:
            row["success_rate"] = ""
    with curves.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    with pytest.raises(CommandError, match=rf"curves\.csv: the success_rate curve of run {first}"):
        read_results(root)
    shutil.copy(FIXTURE / "tiny" / "curves.csv", curves)
    study = json.loads((root / "study.json").read_text())
    for bad in (5, "x", [1]):
        (root / "study.json").write_text(json.dumps({**study, "study": bad}))
        with pytest.raises(CommandError, match=r"study\.json: 'study' must be an object"):
            read_results(root)
    (root / "study.json").unlink()
    with pytest.raises(CommandError, match=r"missing study\.json"):
        read_results(root)


def test_generation_starts_no_worker_without_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from vqa.dataset import generate as generation
    from vqa.dataset.generate import GenerateConfig, generate

    started: list[int] = []
    real = generation._run_children

    def run_children(jobs: list[Any], *args: Any, **kwargs: Any) -> None:
        started.append(len(jobs))
        real(jobs, *args, **kwargs)

    monkeypatch.setattr(generation, "_run_children", run_children)
    config = GenerateConfig(frames=5, questions_per_frame=2, families=("one_hop",), resolution=32)
    generate(config, tmp_path / "five.h5", workers=50, show_progress=False)
    assert started == [1]  # one episode: one worker, no merge
