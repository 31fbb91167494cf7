"""The same tiny sweep as Ray tasks on a local Ray instance."""

from __future__ import annotations

import builtins
import csv
import importlib
import json
import re
from pathlib import Path

import pytest

from curiosity.errors import CommandError
from curiosity.experiments.report import ReportOptions, make_report
from curiosity.experiments.sweep import SweepOptions, run_sweep
from tests.experiments.conftest import SEEDS, STEPS, write_grid

ROOT = Path(__file__).resolve().parents[2]


def _rows(run: Path) -> list[dict[str, str]]:
    with (run / "metrics.csv").open() as f:
        return [
            {k: v for k, v in r.items() if k not in ("steps_per_s", "wall_s")}
            for r in csv.DictReader(f)
        ]


def _require_ray() -> None:
    """Ray is part of the test extra (``make install``): a missing Ray fails these tests instead
    of skipping them unseen."""
    importlib.import_module("ray")


def test_ray_is_in_the_test_extra() -> None:
    (test_extra,) = re.findall(r"^test = \[(.*)\]$", (ROOT / "pyproject.toml").read_text(), re.M)
    assert re.search(r'"ray\b', test_extra)


@pytest.mark.slow
def test_ray_sweep_end_to_end(tiny_sweep: Path, tmp_path: Path) -> None:
    _require_ray()
    out = tmp_path / "out"
    study = str(write_grid(tmp_path / "grid.json"))
    # "local" starts ray.init(num_cpus=2, include_dashboard=False) here and shuts it down after
    summary = run_sweep(
        SweepOptions(
            study=study, seeds=SEEDS, out=out, steps=STEPS, ray="local", jobs=2, progress=False
        ),
        log=lambda _: None,
    )
    assert summary["counts"] == {"finished": 4}, summary["results"]
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["backend"] == "ray local"
    assert all(r["host"] for r in manifest["runs"].values())
    for name in manifest["runs"]:  # Ray runs equal the local processes' runs
        assert _rows(out / name) == _rows(tiny_sweep / name), name
    result = make_report(out, options=ReportOptions(resamples=100))
    assert [g["label"] for g in result["groups"]] == ["method=ppo", "method=ane"]
    assert (out / "report" / "curves_success_rate.png").is_file()
    again = run_sweep(
        SweepOptions(study=study, seeds=SEEDS, out=out, steps=STEPS, ray="local", progress=False),
        log=lambda _: None,
    )
    assert set(again["plan"].values()) == {"skip"} and not again["results"]


def test_missing_ray_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from curiosity.experiments import ray_backend

    real_import = builtins.__import__

    def no_ray(name: str, *args: object, **kwargs: object) -> object:
        if name == "ray":
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(CommandError, match=r"--ray needs Ray.*ask-and-explore\[ray\]"):
        ray_backend.run_ray([], "auto", lambda _: None)


def test_an_unreachable_cluster_fails_before_anything_is_written(tmp_path: Path) -> None:
    _require_ray()
    study = str(write_grid(tmp_path / "grid.json"))
    for address, message in (
        ("127.0.0.1:1", "cannot reach the Ray cluster"),
        ("nonsense", "expected auto, local, HOST:PORT"),
    ):
        with pytest.raises(CommandError, match=message):
            run_sweep(
                SweepOptions(
                    study=study, seeds=SEEDS, out=tmp_path / "out", steps=STEPS, ray=address
                ),
                log=lambda _: None,
            )
    assert not (tmp_path / "out").exists()
