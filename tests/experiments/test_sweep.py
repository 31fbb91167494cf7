"""Real tiny sweeps: end to end through the report, resumption, refusals, failures."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from curiosity.errors import CommandError
from curiosity.experiments.report import ReportOptions, make_report
from curiosity.experiments.sweep import SweepOptions, run_sweep
from curiosity.training.config import TrainConfig
from curiosity.training.run import train
from tests.experiments.conftest import SEEDS, STEPS, write_grid

CONTENT = (
    "timesteps",
    "episodes",
    "ext_return_mean",
    "success_rate",
    "int_reward_raw_mean",
    "flips_per_step",
    "questions_retired",
)
NAMES = [f"method={m}/seed={s}" for m in ("ppo", "ane") for s in SEEDS]


def rows(run: Path) -> list[dict[str, str]]:
    with (run / "metrics.csv").open() as f:
        return [{k: r[k] for k in CONTENT} for r in csv.DictReader(f)]


def _mtimes(run: Path) -> list[int]:
    return [(run / f).stat().st_mtime_ns for f in ("status.json", "policy.zip", "metrics.csv")]


def sweep(root: Path, out: Path, **kwargs: object) -> dict:
    study = str(write_grid(root / "grid.json"))
    return run_sweep(
        SweepOptions(
            study=study, seeds=SEEDS, out=out, steps=STEPS, jobs=2, progress=False, **kwargs
        ),
        log=lambda _: None,
    )


def test_tiny_sweep_end_to_end(tiny_sweep: Path) -> None:
    manifest = json.loads((tiny_sweep / "sweep.json").read_text())
    assert manifest["kind"] == "ane-sweep" and manifest["preset"] == "grid:grid.json"
    assert manifest["seeds"] == SEEDS and manifest["steps"] == STEPS
    assert manifest["study"]["grid"] == {"method": ["ppo", "ane"]}
    assert sorted(manifest["runs"]) == sorted(NAMES)
    for name, entry in manifest["runs"].items():
        assert entry["state"] == "finished" and entry["timesteps"] == STEPS, name
        config = json.loads((tiny_sweep / name / "config.json").read_text())
        assert config["threads"] == 1 and config["obs"] == "state" and config["envs"] == 2
        assert config["seed"] == entry["seed"] and config["method"] == entry["params"]["method"]
        assert len(rows(tiny_sweep / name)) == 2

    result = make_report(tiny_sweep, options=ReportOptions(resamples=200))
    out = tiny_sweep / "report"
    assert [g["label"] for g in result["groups"]] == ["method=ppo", "method=ane"]
    assert all(g["seeds"] == SEEDS for g in result["groups"]) and not result["problems"]
    for name in (
        "summary.md",
        "summary.csv",
        "report.json",
        "curves_success_rate.png",
        "curves_ext_return.png",
    ):
        assert (out / name).stat().st_size > 0, name
    assert (out / "curves_success_rate.png").read_bytes()[:4] == b"\x89PNG"
    with (out / "summary.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [r["configuration"] for r in table] == ["method=ppo", "method=ane"]
    assert {r["n_seeds"] for r in table} == {"2"}
    assert all(0 <= float(r["final_success_iqm"]) <= 1 for r in table)
    assert "| `method=ane` | 2 (selection) |" in (out / "summary.md").read_text()


def test_a_sweep_run_is_the_run_ane_train_makes(tiny_sweep: Path, tmp_path: Path) -> None:
    name = "method=ane/seed=1"
    config = json.loads((tiny_sweep / name / "config.json").read_text())
    train(TrainConfig.from_dict(config), tmp_path / "direct", progress=False)
    assert rows(tmp_path / "direct") == rows(tiny_sweep / name)


def test_rerun_skips_finished_runs_and_repairs_broken_ones(
    tiny_sweep: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    shutil.copytree(tiny_sweep, out, ignore=shutil.ignore_patterns("report"))
    before = {n: rows(out / n) for n in NAMES}
    killed, interrupted = out / "method=ppo/seed=0", out / "method=ane/seed=1"
    (killed / "status.json").unlink()  # killed before its first checkpoint: no status, no ckpt
    shutil.rmtree(killed / "checkpoint")
    (interrupted / "status.json").write_text('{"state": "running"}')
    (interrupted / "policy.zip").unlink()
    untouched = [n for n in NAMES if out / n not in (killed, interrupted)]
    mtimes = {n: _mtimes(out / n) for n in untouched}
    messages: list[str] = []
    summary = sweep(tmp_path, out, dry_run=True)
    assert summary["plan"] == {
        "method=ppo/seed=0": "rerun",
        "method=ppo/seed=1": "skip",
        "method=ane/seed=0": "skip",
        "method=ane/seed=1": "resume",
    }
    summary = run_sweep(
        SweepOptions(
            study=str(tmp_path / "grid.json"),
            seeds=SEEDS,
            out=out,
            steps=STEPS,
            jobs=2,
            progress=False,
        ),
        log=messages.append,
    )
    assert any("method=ppo/seed=0: no status.json" in m for m in messages), messages
    assert any("method=ane/seed=1: status running; resume" in m for m in messages), messages
    assert sorted(summary["results"]) == ["method=ane/seed=1", "method=ppo/seed=0"]
    assert summary["counts"] == {"finished": 4}
    for name in untouched:  # finished runs were not touched
        assert _mtimes(out / name) == mtimes[name]
    assert (interrupted / "policy.zip").is_file()
    assert {n: rows(out / n) for n in NAMES} == before  # rerun and resume give the same curves
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["runs"]["method=ppo/seed=0"]["action"] == "rerun"
    assert manifest["runs"]["method=ane/seed=1"]["action"] == "resume"
    # more steps continue the finished runs from their checkpoints; a new seed starts
    plan = run_sweep(
        SweepOptions(
            study=str(tmp_path / "grid.json"), seeds=[0, 1, 2], out=out, steps=96, dry_run=True
        ),
        log=lambda _: None,
    )["plan"]
    assert plan["method=ane/seed=0"] == "extend" and plan["method=ane/seed=2"] == "new"


def test_a_run_of_another_configuration_is_refused(tiny_sweep: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    shutil.copytree(tiny_sweep, out, ignore=shutil.ignore_patterns("report"))
    study = str(write_grid(tmp_path / "grid.json", hidden=32))
    with pytest.raises(CommandError, match=r"another configuration \(hidden 16 -> 32\)"):
        run_sweep(
            SweepOptions(study=study, seeds=SEEDS, out=out, steps=STEPS, dry_run=True),
            log=lambda _: None,
        )
    with pytest.raises(CommandError, match="another configuration"):  # fewer steps
        run_sweep(
            SweepOptions(
                study=str(write_grid(tmp_path / "grid.json")),
                seeds=SEEDS,
                out=out,
                steps=32,
                dry_run=True,
            ),
            log=lambda _: None,
        )
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(CommandError, match="not a sweep directory"):
        sweep(tmp_path, other, dry_run=True)


def test_run_directories_copied_from_another_sweep_are_extended(
    tiny_sweep: Path, tmp_path: Path
) -> None:
    """A longer study starts from another sweep's run directories copied into its --out (no
    sweep.json there): they are planned one by one, finished ones extended from their
    checkpoints; anything else in the directory is still refused."""
    out = tmp_path / "long"
    out.mkdir()
    shutil.copytree(tiny_sweep / "method=ane", out / "method=ane")
    messages: list[str] = []
    study = str(write_grid(tmp_path / "grid.json"))
    plan = run_sweep(
        SweepOptions(study=study, seeds=SEEDS, out=out, steps=96, dry_run=True), log=messages.append
    )["plan"]
    assert plan == {
        "method=ppo/seed=0": "new",
        "method=ppo/seed=1": "new",
        "method=ane/seed=0": "extend",
        "method=ane/seed=1": "extend",
    }
    assert any(
        "no sweep.json; planning the run directories of 1 configurations" in m for m in messages
    ), messages
    (out / "method=icm").mkdir()  # not a configuration of this study
    with pytest.raises(CommandError, match="nor holds only run directories of"):
        run_sweep(
            SweepOptions(study=study, seeds=SEEDS, out=out, steps=96, dry_run=True),
            log=lambda _: None,
        )


def test_a_failing_run_is_reported_not_fatal(tmp_path: Path) -> None:
    bad = tmp_path / "bad.pt"
    bad.write_text("not a checkpoint")
    grid = write_grid(tmp_path / "grid.json", {"answers": ["vqa"]}, method="ane")
    summary = run_sweep(
        SweepOptions(
            study=str(grid), seeds=[0], out=tmp_path / "out", steps=32, vqa=bad, progress=False
        ),
        log=lambda _: None,
    )
    result = summary["results"]["answers=vqa/seed=0"]
    assert result["state"] == "failed" and "not a readable VQA checkpoint" in result["error"]
    manifest = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert manifest["runs"]["answers=vqa/seed=0"]["state"] == "failed"


def _sweep_seeds_0_to_2(study: str, out: Path, **options: Any) -> dict[str, Any]:
    """``run_sweep`` of seeds 0, 1 and 2 at :data:`STEPS` steps into ``out``, without a log."""
    sweep = SweepOptions(study=study, seeds=[0, 1, 2], out=out, steps=STEPS, **options)
    return run_sweep(sweep, log=lambda _: None)


def test_a_study_goes_on_from_its_committed_results(tiny_sweep: Path, tmp_path: Path) -> None:
    """A sitting exports what finished; the next clone keeps those runs and trains the rest."""
    results_dir = tmp_path / "docs" / "results" / "tiny"
    make_report(
        tiny_sweep,
        tmp_path / "first-report",
        options=ReportOptions(resamples=100, export=results_dir),
    )
    study = str(write_grid(tmp_path / "grid.json"))
    out = tmp_path / "next-clone"  # no run directories: only the committed results
    plan = _sweep_seeds_0_to_2(study, out, dry_run=True, results=results_dir)["plan"]
    assert plan == {
        **{n: "kept" for n in NAMES},
        "method=ppo/seed=2": "new",
        "method=ane/seed=2": "new",
    }
    summary = _sweep_seeds_0_to_2(study, out, jobs=2, progress=False, results=results_dir)
    assert sorted(summary["results"]) == ["method=ane/seed=2", "method=ppo/seed=2"]
    assert summary["counts"] == {"finished": 2, "kept": 4}
    assert not any((out / n).exists() for n in NAMES)  # kept runs were not trained again
    report = make_report(out, options=ReportOptions(resamples=100, export=results_dir))
    assert not report["problems"]
    assert all(g["seeds"] == [0, 1, 2] for g in report["groups"])
    first = json.loads((tmp_path / "first-report" / "report.json").read_text())
    kept_scores = {g["label"]: g["scores"]["final_success"]["values"][:2] for g in first["groups"]}
    assert {
        g["label"]: g["scores"]["final_success"]["values"][:2] for g in report["groups"]
    } == kept_scores
    with (results_dir / "runs.csv").open() as f:
        assert sorted(r["run"] for r in csv.DictReader(f)) == sorted(
            [*NAMES, "method=ppo/seed=2", "method=ane/seed=2"]
        )
    # the next sitting keeps all six; another configuration or more steps are refused
    plan = run_sweep(
        SweepOptions(
            study=study,
            seeds=[0, 1, 2],
            out=tmp_path / "third",
            steps=STEPS,
            dry_run=True,
            results=results_dir,
        ),
        log=lambda _: None,
    )["plan"]
    assert set(plan.values()) == {"kept"}
    other = str(write_grid(tmp_path / "other.json", hidden=32))
    with pytest.raises(CommandError, match=r"another configuration \(hidden 16 -> 32\)"):
        run_sweep(
            SweepOptions(
                study=other,
                seeds=SEEDS,
                out=tmp_path / "x",
                steps=STEPS,
                dry_run=True,
                results=results_dir,
            ),
            log=lambda _: None,
        )
    with pytest.raises(CommandError, match="more than the 32 planned"):
        run_sweep(
            SweepOptions(
                study=study,
                seeds=SEEDS,
                out=tmp_path / "x",
                steps=32,
                dry_run=True,
                results=results_dir,
            ),
            log=lambda _: None,
        )
    with pytest.raises(CommandError, match="is not a results directory"):
        run_sweep(
            SweepOptions(
                study=study,
                seeds=SEEDS,
                out=tmp_path / "x",
                steps=STEPS,
                dry_run=True,
                results=tmp_path / "nowhere",
            ),
            log=lambda _: None,
        )
    # a kept run its results directory no longer holds is a problem listed, not a crash
    shutil.rmtree(results_dir)
    broken = make_report(out, tmp_path / "broken-report", options=ReportOptions(resamples=100))
    assert len(broken["problems"]) == 4 and "not readable" in broken["problems"][0]["problem"]
    assert all(g["seeds"] == [2] for g in broken["groups"])


def test_a_study_borrows_the_runs_another_study_holds(tiny_sweep: Path, tmp_path: Path) -> None:
    """One configuration is trained once: a study planning it under another name keeps it."""
    lender = tmp_path / "docs" / "results" / "tiny"
    first = make_report(
        tiny_sweep, tmp_path / "first-report", options=ReportOptions(resamples=100, export=lender)
    )
    study = str(write_grid(tmp_path / "hops.json", {"method": ["ane"], "hops": [1, 2]}))
    out = tmp_path / "hops"
    plan = run_sweep(
        SweepOptions(
            study=study, seeds=SEEDS, out=out, steps=STEPS, dry_run=True, borrow=(lender,)
        ),
        log=lambda _: None,
    )["plan"]
    # hops=1 is the default: the lender's method=ane runs are the same configuration and seed
    assert plan == {
        f"method=ane,hops={h}/seed={s}": "kept" if h == 1 else "new" for h in (1, 2) for s in SEEDS
    }
    # other steps are another run: nothing is borrowed
    longer = run_sweep(
        SweepOptions(
            study=study,
            seeds=SEEDS,
            out=tmp_path / "x",
            steps=2 * STEPS,
            dry_run=True,
            borrow=(lender,),
        ),
        log=lambda _: None,
    )
    assert set(longer["plan"].values()) == {"new"}
    summary = run_sweep(
        SweepOptions(
            study=study, seeds=SEEDS, out=out, steps=STEPS, jobs=2, progress=False, borrow=(lender,)
        ),
        log=lambda _: None,
    )
    assert summary["counts"] == {"finished": 2, "kept": 2}
    assert not (out / "method=ane,hops=1").exists()
    manifest = json.loads((out / "sweep.json").read_text())
    borrowed = manifest["runs"]["method=ane,hops=1/seed=1"]["borrowed"]
    assert borrowed == {"results": str(lender), "run": "method=ane/seed=1"}
    assert "borrowed" not in manifest["runs"]["method=ane,hops=2/seed=1"]
    mine = tmp_path / "docs" / "results" / "hops"
    report = make_report(out, options=ReportOptions(resamples=100, export=mine))
    assert not report["problems"]
    lent = next(g for g in first["groups"] if g["label"] == "method=ane")
    kept = next(g for g in report["groups"] if g["label"] == "hops=1")
    assert kept["seeds"] == SEEDS
    assert kept["scores"]["final_success"]["values"] == lent["scores"]["final_success"]["values"]
    with (mine / "runs.csv").open() as f:  # the export holds them under this study's names
        assert sorted(r["run"] for r in csv.DictReader(f)) == sorted(plan)
    with pytest.raises(CommandError, match="--borrow .* is not a results directory"):
        run_sweep(
            SweepOptions(
                study=study,
                seeds=SEEDS,
                out=tmp_path / "x",
                steps=STEPS,
                dry_run=True,
                borrow=(tmp_path / "nowhere",),
            ),
            log=lambda _: None,
        )
    # a borrowed run its lender no longer holds is a problem listed, not a crash
    shutil.rmtree(lender)
    broken = make_report(out, tmp_path / "broken-report", options=ReportOptions(resamples=100))
    assert len(broken["problems"]) == 2 and "not readable" in broken["problems"][0]["problem"]


def test_results_of_another_versions_rung_are_neither_kept_nor_borrowed(tmp_path: Path) -> None:
    """An exported run records its rung's thresholds; a run of the same rung name under other
    thresholds is refused by --results and not borrowed."""
    from curiosity.env.tasks import LADDER

    study = str(write_grid(tmp_path / "r1.json", {"method": ["ppo"]}, task="ordering", rung="r1"))
    out = tmp_path / "out"
    summary = run_sweep(
        SweepOptions(study=study, seeds=[0], out=out, steps=STEPS, jobs=1, progress=False),
        log=lambda _: None,
    )
    assert summary["counts"] == {"finished": 1}
    exported = tmp_path / "results"
    make_report(out, options=ReportOptions(resamples=50, export=exported))
    with (exported / "runs.csv").open(newline="") as f:
        table = list(csv.DictReader(f))
    assert json.loads(table[0]["task_rule"]) == {"ordering_min_cosine": LADDER["r1"].min_cosine}
    plan = run_sweep(
        SweepOptions(
            study=study, seeds=[0], out=tmp_path / "a", steps=STEPS, dry_run=True, results=exported
        ),
        log=lambda _: None,
    )["plan"]
    assert plan == {"method=ppo/seed=0": "kept"}
    table[0]["task_rule"] = json.dumps({"ordering_min_cosine": 0.35})  # r1 of an older version
    with (exported / "runs.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    with pytest.raises(CommandError, match="another task rule .*rung r1 was"):
        run_sweep(
            SweepOptions(
                study=study,
                seeds=[0],
                out=tmp_path / "b",
                steps=STEPS,
                dry_run=True,
                results=exported,
            ),
            log=lambda _: None,
        )
    plan = run_sweep(
        SweepOptions(
            study=study,
            seeds=[0],
            out=tmp_path / "c",
            steps=STEPS,
            dry_run=True,
            borrow=(exported,),
        ),
        log=lambda _: None,
    )["plan"]
    assert plan == {"method=ppo/seed=0": "new"}


def test_only_trains_a_part_and_leaves_the_rest(tiny_sweep: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    shutil.copytree(tiny_sweep, out, ignore=shutil.ignore_patterns("report"))
    study = str(write_grid(tmp_path / "grid.json"))
    plan = _sweep_seeds_0_to_2(study, out, dry_run=True, only=("method=ane",))["plan"]
    assert plan == {
        "method=ppo/seed=0": "skip",
        "method=ppo/seed=1": "skip",
        "method=ppo/seed=2": "left",
        "method=ane/seed=0": "skip",
        "method=ane/seed=1": "skip",
        "method=ane/seed=2": "new",
    }
    summary = _sweep_seeds_0_to_2(study, out, jobs=1, progress=False, only=("method=ane", "seed=2"))
    assert sorted(summary["results"]) == ["method=ane/seed=2"]
    assert summary["counts"] == {"finished": 5, "pending": 1}
    assert not (out / "method=ppo/seed=2").exists()
    with pytest.raises(CommandError, match="selects no run"):
        run_sweep(
            SweepOptions(
                study=study, seeds=SEEDS, out=out, steps=STEPS, dry_run=True, only=("method=icm",)
            ),
            log=lambda _: None,
        )
    with pytest.raises(CommandError, match="not a field"):
        run_sweep(
            SweepOptions(
                study=study, seeds=SEEDS, out=out, steps=STEPS, dry_run=True, only=("colour=red",)
            ),
            log=lambda _: None,
        )


def test_order_config_trains_one_configuration_after_another(tmp_path: Path) -> None:
    study = str(write_grid(tmp_path / "grid.json"))

    def plan(**kwargs: Any) -> list[str]:
        options = SweepOptions(
            study=study, seeds=SEEDS, out=tmp_path / "out", steps=STEPS, dry_run=True, **kwargs
        )
        return list(run_sweep(options, log=lambda _: None)["plan"])

    assert plan() == [
        "method=ppo/seed=0",
        "method=ane/seed=0",
        "method=ppo/seed=1",
        "method=ane/seed=1",
    ]
    assert plan(order="config") == NAMES
    lines: list[str] = []
    options = SweepOptions(
        study=study,
        seeds=SEEDS,
        out=tmp_path / "out",
        steps=STEPS,
        jobs=1,
        progress=False,
        order="config",
    )
    summary = run_sweep(options, log=lines.append)  # one job: the runs finish in training order
    assert list(summary["results"]) == NAMES
    assert [line.split()[1] for line in lines if line.startswith("finished")] == list(
        summary["results"]
    )
