"""Shared pieces of the experiment tests: the tiny grid, a tiny real sweep, hand-made sweeps."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pytest

from curiosity.training.config import TrainConfig
from curiosity.training.rundir import METRIC_FIELDS

# The TINY runs of tests/training/test_train_runs.py, on state observations.
TINY = {
    "obs": "state",
    "envs": 2,
    "n_steps": 16,
    "max_episode_steps": 20,
    "hidden": 16,
    "checkpoint_every": 1,
    "pool_size": 32,
}
STEPS = 64
METHODS = ["ppo", "ane"]
SEEDS = [0, 1]


def write_grid(path: Path, grid: dict[str, list[Any]] | None = None, **base: Any) -> Path:
    path.write_text(json.dumps({"base": {**TINY, **base}, "grid": grid or {"method": METHODS}}))
    return path


@pytest.fixture(scope="session")
def tiny_sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two methods x two seeds x 64 steps, trained once for the session (do not modify it:
    copy it)."""
    from curiosity.experiments.sweep import SweepOptions, run_sweep

    root = tmp_path_factory.mktemp("tiny-sweep")
    study = str(write_grid(root / "grid.json"))
    summary = run_sweep(
        SweepOptions(
            study=study, seeds=SEEDS, out=root / "out", steps=STEPS, jobs=2, progress=False
        ),
        log=lambda _: None,
    )
    assert summary["counts"] == {"finished": 4}, summary
    return root / "out"


def fake_run(
    run_dir: Path, rows: list[dict[str, float]], *, state: str = "finished", **config: Any
) -> Path:
    """A run directory as ane train leaves it (config, status, metrics), without training."""
    run_dir.mkdir(parents=True)
    resolved = TrainConfig.from_dict({**TINY, **config}).resolved()
    (run_dir / "config.json").write_text(json.dumps(asdict(resolved)))
    (run_dir / "status.json").write_text(json.dumps({"state": state, "timesteps": 0}))
    lines = [",".join(METRIC_FIELDS)]
    for row in rows:
        cells = []
        for k in METRIC_FIELDS:
            v = row.get(k, "")
            cells.append("" if isinstance(v, float) and math.isnan(v) else str(v))
        lines.append(",".join(cells))
    (run_dir / "metrics.csv").write_text("\n".join(lines) + "\n")
    return run_dir


def fake_sweep(
    root: Path,
    groups: dict[str, dict[str, Any]],
    curves: dict[str, list[list[float]]],
    *,
    grid: dict[str, list[Any]] | list[dict[str, list[Any]]],
    extra: dict[str, dict[str, float]] | None = None,
    preset: str = "fake",
) -> Path:
    """A sweep directory: ``groups`` maps a group name to its config, ``curves`` the group name to
    one success-rate curve per seed (rollouts of 32 steps)."""
    runs = {}
    for group, config in groups.items():
        for seed, curve in enumerate(curves[group]):
            rows = [
                {
                    "timesteps": 32 * (i + 1),
                    "rollout": i + 1,
                    "success_rate": s,
                    "ext_return_mean": s,
                    **(extra or {}).get(group, {}),
                }
                for i, s in enumerate(curve)
            ]
            name = f"{group}/seed={seed}"
            fake_run(root / name, rows, seed=seed, **config)
            runs[name] = {"group": group, "seed": seed, "state": "finished"}
    return write_manifest(root, runs, grid=grid, preset=preset)


def write_manifest(
    root: Path,
    runs: dict[str, dict[str, Any]],
    *,
    grid: dict[str, list[Any]] | list[dict[str, list[Any]]],
    preset: str = "fake",
) -> Path:
    """``sweep.json`` of a hand-made sweep: its preset, study grid and runs (name -> group,
    seed, state); returns the sweep directory."""
    manifest = {
        "kind": "ane-sweep",
        "version": 1,
        "preset": preset,
        "study": {"name": preset, "base": {}, "grid": grid},
        "runs": runs,
    }
    (root / "sweep.json").write_text(json.dumps(manifest))
    return root
