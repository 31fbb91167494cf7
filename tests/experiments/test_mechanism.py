"""The mechanism table and figure: solving against failing runs over their last steps, the same
from a sweep and from its exported results, older runs without the curves left out and said."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from curiosity.experiments.mechanism import late_means, mechanism_table
from curiosity.experiments.records import Run
from curiosity.experiments.report import ReportOptions, make_report
from tests.experiments.conftest import fake_run, write_manifest


def _rows(solves: bool, flips: float, distance: float) -> list[dict[str, float]]:
    """Eight rollouts of 32 steps; the mechanism curves step from 0.0 to their value halfway."""
    return [
        {
            "timesteps": 32 * (i + 1),
            "rollout": i + 1,
            "success_rate": float(solves and i >= 4),
            "ext_return_mean": 0.0,
            "flips_per_question": flips if i >= 4 else 0.0,
            "pair_distance": distance if i >= 4 else 0.0,
            "x_span": 0.8,
            "ordered_pairs": 2.0 if solves else 1.0,
        }
        for i in range(8)
    ]


def _sweep(root: Path) -> Path:
    runs = {}
    arms = {  # seed -> (solves, flips, pair distance)
        0: (True, 0.06, 0.52),
        1: (False, 0.08, 0.55),
        2: (False, 0.10, 0.59),
        3: (True, 0.04, 0.50),
    }
    for seed, (solves, flips, distance) in arms.items():
        fake_run(root / f"method=ane/seed={seed}", _rows(solves, flips, distance), seed=seed)
        runs[f"method=ane/seed={seed}"] = {"group": "method=ane", "seed": seed, "state": "finished"}
    older = [
        {
            k: v
            for k, v in r.items()
            if k in ("timesteps", "rollout", "success_rate", "ext_return_mean")
        }
        for r in _rows(True, 0, 0)
    ]
    for seed in (0, 1):  # a method without questions: not Ask & Explore, not in the table
        fake_run(root / f"method=ppo/seed={seed}", older, seed=seed, method="ppo")
        runs[f"method=ppo/seed={seed}"] = {"group": "method=ppo", "seed": seed, "state": "finished"}
    name = "hops=2,method=ane"  # trained before the mechanism curves were logged
    fake_run(root / f"{name}/seed=0", older, seed=0, method="ane", hops=2)
    runs[f"{name}/seed=0"] = {"group": name, "seed": 0, "state": "finished"}
    grid = [{"method": ["ppo", "ane"]}, {"method": ["ane"], "hops": [2]}]
    return write_manifest(root, runs, grid=grid)


def test_solving_and_failing_runs_are_told_apart_over_their_last_steps(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path / "s")
    options = ReportOptions(last=2, resamples=50, export=tmp_path / "results")
    result = make_report(sweep, options=options)
    table = result["mechanism"]
    assert [(r["configuration"], r["outcome"], r["seeds"]) for r in table["rows"]] == [
        ("method=ane", "solving", [0, 3]),
        ("method=ane", "failing", [1, 2]),
    ]
    solving, failing = table["rows"]
    # the whole run lies in the last 10^5 steps: half the points at 0, half at the value
    assert solving["metrics"]["flips_per_question"] == {
        "mean": pytest.approx(0.025),
        "low": pytest.approx(0.02),
        "high": pytest.approx(0.03),
    }
    assert failing["metrics"]["pair_distance"]["high"] == pytest.approx(0.295)
    assert failing["metrics"]["ordered_pairs"]["mean"] == pytest.approx(1.0)
    assert table["left_out"] == [{"configuration": "method=ane,hops=2", "runs": 1}]
    md = result["markdown"]
    assert "## Mechanism: solving against failing runs (last 100,000 steps)" in md
    assert "| `method=ane` | failing | 2 (selection): 1, 2 | 0.045 [0.040, 0.050] |" in md
    assert "Left out (Ask & Explore runs trained before these curves were logged): " in md
    assert "`method=ane,hops=2` 1 run." in md and "`method=ppo`" not in md.split("## Mechanism")[1]
    assert (sweep / "report" / "mechanism.png").stat().st_size > 10_000
    again = make_report(
        tmp_path / "results", tmp_path / "again", ReportOptions(last=2, resamples=50)
    )
    assert again["mechanism"] == table  # the exported curves give the same table


def test_the_window_takes_the_last_points_only() -> None:
    rows = _rows(True, 0.06, 0.52)
    metrics = {k: np.array([r[k] for r in rows], dtype=float) for k in rows[0]}
    run = Run(name="r", config={"seed": 0}, state="finished", metrics=metrics)
    assert late_means(run, window=128)["flips_per_question"] == pytest.approx(0.06)
    assert late_means(run, window=10**6)["flips_per_question"] == pytest.approx(0.03)
    assert math.isnan(late_means(run, window=0)["x_span"])  # no point in an empty window


def test_no_table_without_runs_that_log_flips() -> None:
    assert mechanism_table([]) is None
