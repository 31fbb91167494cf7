"""The report on hand-made sweep directories: known numbers, broken runs, learned answers."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from curiosity.errors import CommandError
from curiosity.experiments.report import ReportOptions, make_report
from tests.experiments.conftest import fake_run, fake_sweep

NAN = math.nan
GROUPS = {
    f"task={t},method={m}": {"task": t, "method": m}
    for t in ("goal", "ordering")
    for m in ("ppo", "ane")
}
CURVES = {
    "task=goal,method=ppo": [[0, 0.5, 1, 1], [0, 0, 0.5, 1], [NAN, 0, 0, 0]],
    "task=goal,method=ane": [[0, 0, 0, 0.5], [0, 0, 0, 0.5], [0, 0, 0, 0.5]],
    "task=ordering,method=ppo": [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]],
    "task=ordering,method=ane": [[0, 0, 0, 1], [0, 0, 1, 1], [0, 0, 0, 0]],
}
GRID = {"task": ["goal", "ordering"], "method": ["ppo", "ane"]}


def test_scores_on_known_curves(tmp_path: Path) -> None:
    sweep = fake_sweep(tmp_path / "s", GROUPS, CURVES, grid=GRID)
    result = make_report(sweep, options=ReportOptions(last=2, resamples=500))
    groups = {g["label"]: g for g in result["groups"]}
    assert list(groups) == list(GROUPS)  # in the grid's order
    ppo = groups["task=goal,method=ppo"]
    final = ppo["scores"]["final_success"]
    assert final["values"] == [1.0, 0.75, 0.0]
    assert final["iqm"] == pytest.approx((0 + 0.75 + 1) / 3)  # three seeds: rliable's, the mean
    assert final["iqm_fractional"] == pytest.approx((0 + 4 * 0.75 + 1) / 6)  # interpolated
    assert final["ci"][0] <= final["iqm"] <= final["ci"][1]
    # step-weighted mean success; the leading NaN rollout (no episode ended) counts as 0
    assert ppo["scores"]["auc_success"]["values"] == [0.625, 0.375, 0.0]
    assert ppo["scores"]["steps_to_success"]["values"] == [64, 96, 128]  # never: the budget
    assert ppo["succeeded"] == 2
    assert groups["task=goal,method=ane"]["scores"]["final_success"]["ci"] == [0.25, 0.25]
    aggregate = {a["label"]: a for a in result["aggregate"]}
    assert set(aggregate) == {"method=ppo", "method=ane"}
    assert aggregate["method=ane"]["tasks"] == ["goal", "ordering"]
    assert aggregate["method=ane"]["runs"] == 6
    # same numbers, same bootstrap: the report is deterministic
    assert (
        make_report(sweep, options=ReportOptions(last=2, resamples=500))["groups"]
        == result["groups"]
    )
    out = sweep / "report"
    with (out / "summary.csv").open() as f:
        table = {r["configuration"]: r for r in csv.DictReader(f)}
    ppo_row = table["task=goal,method=ppo"]
    assert float(ppo_row["steps_to_success_iqm"]) == pytest.approx((64 + 96 + 128) / 3)
    assert float(ppo_row["steps_to_success_iqm_fractional"]) == pytest.approx(
        (64 + 4 * 96 + 128) / 6
    )
    assert ppo_row["seed_set"] == "selection"
    assert table["task=goal,method=ppo"]["task"] == "goal"
    assert (out / "aggregate.csv").is_file() and not (out / "vqa.csv").exists()
    md = (out / "summary.md").read_text()
    assert "(2/3 succeeded)" in md and "Across tasks" in md
    assert "| 3 (selection) |" in md and "1.000, 0.750, 0.000" in md  # the per-seed values
    assert (out / "profiles_final_success.png").is_file()
    saved = json.loads((out / "report.json").read_text())
    assert saved["groups"][0]["label"] == "task=goal,method=ppo"


def test_missing_and_corrupt_runs_are_reported_not_fatal(tmp_path: Path) -> None:
    sweep = fake_sweep(tmp_path / "s", GROUPS, CURVES, grid=GRID)
    manifest = json.loads((sweep / "sweep.json").read_text())
    manifest["runs"]["task=goal,method=ppo/seed=7"] = {"state": "pending"}  # never made
    (sweep / "sweep.json").write_text(json.dumps(manifest))
    (sweep / "task=goal,method=ane/seed=0/metrics.csv").write_text("timesteps,success_rate\n1,x\n")
    (sweep / "task=goal,method=ane/seed=1/config.json").write_text("{broken")
    fake_run(
        sweep / "task=goal,method=ane/seed=2b",
        [{"timesteps": 32}],
        state="failed",
        task="goal",
        method="ane",
        seed=2,
    )
    stray = fake_run(
        sweep / "extra/seed=0",
        [{"timesteps": 32, "success_rate": 1, "ext_return_mean": 1}],
        task="goal",
        method="rnd",
    )
    truncated = sweep / "task=ordering,method=ppo/seed=0/metrics.csv"
    truncated.write_text(truncated.read_text().rstrip("\n").rsplit(",", 5)[0] + "\n")
    result = make_report(sweep, options=ReportOptions(resamples=100))
    problems = {p["run"]: p["problem"] for p in result["problems"]}
    assert problems["task=goal,method=ppo/seed=7"].startswith("missing")
    assert "corrupt metrics.csv" in problems["task=goal,method=ane/seed=0"]
    assert "not valid JSON" in problems["task=goal,method=ane/seed=1"]
    assert problems["task=goal,method=ane/seed=2b"] == "not finished (failed)"
    assert "corrupt metrics.csv" in problems["task=ordering,method=ppo/seed=0"]
    assert len(problems) == 5
    groups = {g["label"]: g for g in result["groups"]}
    assert groups["task=goal,method=ane"]["runs"] == ["task=goal,method=ane/seed=2"]
    assert "task=goal,method=rnd" in groups and stray.is_dir()  # a run found outside the manifest
    md = (sweep / "report" / "summary.md").read_text()
    assert "Left out or incomplete (5)" in md and "`task=goal,method=ane/seed=1`" in md
    unfinished = make_report(sweep, options=ReportOptions(resamples=100, include_unfinished=True))
    assert len({g["label"]: g for g in unfinished["groups"]}["task=goal,method=ane"]["runs"]) == 2


def test_a_sweep_without_usable_runs_or_manifest(tmp_path: Path) -> None:
    with pytest.raises(CommandError, match="not a sweep directory"):
        make_report(tmp_path)
    (tmp_path / "sweep.json").write_text("{oops")
    with pytest.raises(CommandError, match="not valid JSON"):
        make_report(tmp_path)
    manifest = {"kind": "ane-sweep", "runs": {"a/seed=0": {}}}
    (tmp_path / "sweep.json").write_text(json.dumps(manifest))
    with pytest.raises(CommandError, match="no usable run"):
        make_report(tmp_path)


def test_an_older_run_groups_with_newer_runs_of_its_configuration(tmp_path: Path) -> None:
    """A run trained before a config field existed (its config.json lacks ``aux_batch_size``
    and ``answer_noise``) is one configuration with newer runs whose defaults resolve to the
    same values, and still apart from a run that sets the new field otherwise."""
    groups = {"method=ppo": {"method": "ppo"}, "method=ane": {"method": "ane"}}
    curves = {"method=ppo": [[0, 0], [0, 0], [0, 0]], "method=ane": [[0, 1], [1, 1], [0, 1]]}
    sweep = fake_sweep(tmp_path / "s", groups, curves, grid={"method": ["ppo", "ane"]})
    older = sweep / "method=ane/seed=0/config.json"
    config = json.loads(older.read_text())
    for later in ("aux_batch_size", "answer_noise", "noise_rate", "noise_band"):
        del config[later]
    older.write_text(json.dumps(config))
    result = make_report(sweep, options=ReportOptions(resamples=100))
    assert [(g["label"], len(g["runs"])) for g in result["groups"]] == [
        ("method=ppo", 3),
        ("method=ane", 3),
    ]
    (row,) = result["improvement"]
    assert row["baseline"] == "ppo" and row["scores"]["final_success"]["p"] == pytest.approx(1.0)
    newer = sweep / "method=ane/seed=1/config.json"
    newer.write_text(json.dumps({**json.loads(newer.read_text()), "aux_batch_size": 8}))
    result = make_report(sweep, options=ReportOptions(resamples=100))
    assert sorted((g["label"], len(g["runs"])) for g in result["groups"]) == [
        ("method=ane,aux_batch_size=16", 2),  # the older run among them
        ("method=ane,aux_batch_size=8", 1),
        ("method=ppo,aux_batch_size=16", 3),
    ]


def test_pooled_seeds_get_the_held_out_seeds_alone_beside_them(tmp_path: Path) -> None:
    """Seeds 0-4 chose the defaults: where a configuration pools them with held-out seeds (5 and
    up), the report also gives every table on the held-out seeds only."""
    groups = {"method=ppo": {"method": "ppo"}, "method=ane": {"method": "ane"}}
    curves = {  # seeds 0-6; Ask & Explore wins on the held-out seeds 5 and 6 only
        "method=ppo": [[0, 1]] * 5 + [[0, 0]] * 2,
        "method=ane": [[0, 0]] * 5 + [[0, 1]] * 2,
    }
    sweep = fake_sweep(tmp_path / "s", groups, curves, grid={"method": ["ppo", "ane"]})
    result = make_report(sweep, options=ReportOptions(last=1, resamples=100))
    (pooled,) = result["improvement"]
    assert pooled["seed_set"] == "pooled"
    assert pooled["scores"]["final_success"]["p"] == pytest.approx((2 * 2 + 0.5 * 20) / 49)
    held = result["held_out"]
    assert [(g["label"], g["seeds"], g["seed_set"]) for g in held["groups"]] == [
        ("method=ppo", [5, 6], "held-out"),
        ("method=ane", [5, 6], "held-out"),
    ]
    assert held["groups"][1]["scores"]["final_success"]["values"] == [1.0, 1.0]
    (alone,) = held["improvement"]
    assert alone["seed_set"] == "held-out" and alone["baseline"] == "ppo"
    assert alone["scores"]["final_success"]["p"] == pytest.approx(1.0)
    md = (sweep / "report" / "summary.md").read_text()
    assert "## Held-out seeds alone (from seed 5)" in md and "| 2 (held-out) |" in md
    early = {g: c[:5] for g, c in curves.items()}  # seeds 0-4 only
    selection = fake_sweep(tmp_path / "t", groups, early, grid={"method": ["ppo", "ane"]})
    only = make_report(selection, options=ReportOptions(last=1, resamples=100))
    assert "held_out" not in only and "Held-out" not in only["markdown"]


def test_learned_answers_are_compared_with_the_oracle(tmp_path: Path) -> None:
    learned = {"method": "ane", "answers": "vqa", "vqa_checkpoint": "/m/best.pt"}
    groups = {"answers=oracle": {"method": "ane"}, "answers=vqa": learned}
    curves = {g: [[0, 0.5], [0, 1]] for g in groups}
    extra = {
        "answers=oracle": {"flips_per_step": 0.2, "int_reward_raw_mean": 0.2},
        "answers=vqa": {
            "flips_per_step": 0.3,
            "int_reward_raw_mean": 0.3,
            "answer_accuracy": 0.9,
            "flip_precision": 0.5,
            "flip_recall": 0.75,
        },
    }
    sweep = fake_sweep(
        tmp_path / "s", groups, curves, grid={"answers": ["oracle", "vqa"]}, extra=extra
    )
    result = make_report(sweep, options=ReportOptions(resamples=100))
    (vqa,) = result["vqa"]
    assert vqa["label"] == "answers=vqa" and vqa["oracle"] == "answers=oracle"
    assert vqa["scores"]["answer_accuracy"]["iqm"] == pytest.approx(0.9)
    assert vqa["scores"]["flip_recall"]["ci"] == [0.75, 0.75]
    assert vqa["flips_per_step"]["ratio"] == pytest.approx(1.5)
    assert vqa["int_reward_raw_mean"]["oracle"] == pytest.approx(0.2)
    with (sweep / "report" / "vqa.csv").open() as f:
        (row,) = list(csv.DictReader(f))
    assert float(row["flip_precision_iqm"]) == pytest.approx(0.5)
    assert "## Learned or noisy answers" in (sweep / "report" / "summary.md").read_text()


def test_noisy_answers_are_compared_with_exact_ones(tmp_path: Path) -> None:
    """Ground truth made wrong (answer noise) is reported as learned answers are: its realised
    accuracy, flip precision and recall, and its flips against the exact arm's."""
    noisy = {"method": "ane", "answer_noise": "symmetric", "noise_rate": 0.1}
    groups = {"answer_noise=none": {"method": "ane"}, "answer_noise=symmetric": noisy}
    curves = {g: [[0, 0.5], [0, 1]] for g in groups}
    extra = {
        "answer_noise=none": {"flips_per_step": 0.2, "answer_accuracy": 1.0},
        "answer_noise=symmetric": {
            "flips_per_step": 0.5,
            "answer_accuracy": 0.9,
            "flip_precision": 0.4,
            "flip_recall": 0.95,
        },
    }
    grid = {"answer_noise": ["none", "symmetric"]}
    sweep = fake_sweep(tmp_path / "s", groups, curves, grid=grid, extra=extra)
    result = make_report(sweep, options=ReportOptions(resamples=100))
    (row,) = result["vqa"]
    assert row["oracle"] == "answer_noise=none"
    assert row["scores"]["answer_accuracy"]["iqm"] == pytest.approx(0.9)
    assert row["flips_per_step"]["ratio"] == pytest.approx(2.5)


def test_many_configurations_put_the_legend_below_the_curves(tmp_path: Path) -> None:
    from PIL import Image

    def figure_height(methods: list[str], name: str) -> int:
        groups = {f"task=goal,method={m}": {"task": "goal", "method": m} for m in methods}
        curves = {g: [[0, 0.5, 1, 1], [0, 0, 0.5, 1]] for g in groups}
        sweep = fake_sweep(tmp_path / name, groups, curves, grid={"method": methods})
        make_report(sweep, options=ReportOptions(last=2, resamples=50))
        with Image.open(sweep / "report" / "curves_success_rate.png") as png:
            return png.height

    few = figure_height(["ppo", "icm", "rnd", "ane"], "few")  # legend inside the panel
    many = figure_height(["ppo", "icm", "rnd", "ane", "ane-icm"], "many")
    # room below the panel for five lines and the two reference rows: 0.16 in each + 0.3 in,
    # at 110 dpi
    assert many - few == pytest.approx((0.16 * 7 + 0.3) * 110, abs=2)


def test_a_study_with_two_comparisons_gets_a_table_for_each(tmp_path: Path) -> None:
    """The confirmation tests Ask & Explore (n = 1) over each baseline and n = 8 over every other
    arm: a study record ``method=ane; method=ane,questions_per_step=8`` gives both, pooled and on
    the held-out seeds, in order, each with its own heading; ``--improvement`` takes the same."""
    arms = {"method=ppo": ("ppo", 1), "method=ane": ("ane", 1), "n=8": ("ane", 8)}
    groups = {g: {"method": m, "questions_per_step": n} for g, (m, n) in arms.items()}
    curves = {  # seeds 0-5: n = 8 solves every seed, n = 1 every other one, PPO none
        "method=ppo": [[0, 0]] * 6,
        "method=ane": [[0, 1], [0, 0]] * 3,
        "n=8": [[0, 1]] * 6,
    }
    grid = [{"method": ["ppo", "ane"]}, {"method": ["ane"], "questions_per_step": [8]}]
    sweep = fake_sweep(tmp_path / "s", groups, curves, grid=grid)
    manifest = json.loads((sweep / "sweep.json").read_text())
    manifest["study"]["improvement"] = "method=ane; method=ane,questions_per_step=8"
    (sweep / "sweep.json").write_text(json.dumps(manifest))
    result = make_report(sweep, options=ReportOptions(last=1, resamples=100))
    rows = [(r["value"], r["baseline"], r["seed_set"]) for r in result["improvement"]]
    assert rows == [
        ("ane", "ppo", "pooled"),
        ("method=ane,questions_per_step=8", "method=ppo,questions_per_step=1", "pooled"),
        ("method=ane,questions_per_step=8", "method=ane,questions_per_step=1", "pooled"),
    ]
    p = {
        (r["value"], r["baseline"]): r["scores"]["final_success"]["p"]
        for r in result["improvement"]
    }
    assert p[("ane", "ppo")] == pytest.approx(0.75)  # half the seeds win, the rest tie
    assert p[
        ("method=ane,questions_per_step=8", "method=ane,questions_per_step=1")
    ] == pytest.approx(0.75)
    held = [(r["value"], r["baseline"], r["seed_set"]) for r in result["held_out"]["improvement"]]
    assert held == [(v, b, "held-out") for v, b, _ in rows]
    md = result["markdown"]
    assert md.count("\n## Probability of improvement of method=ane\n") == 1
    assert md.count("\n## Probability of improvement of method=ane,questions_per_step=8\n") == 1
    assert md.count("### Probability of improvement of method=ane") == 2  # the held-out ones
    from curiosity.experiments.naming import parse_improvements

    assert parse_improvements("method=ane;method=ane,questions_per_step=8") == (
        (("method", "ane"),),
        (("method", "ane"), ("questions_per_step", "8")),
    )
    for bad in ("method=ane;", "method=ane; method=ane", "method=ane; ane"):
        with pytest.raises(CommandError, match="--improvement"):
            parse_improvements(bad)
