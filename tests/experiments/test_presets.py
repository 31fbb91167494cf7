"""Presets, grid files and the expansion of a study into named runs (no training)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from curiosity.errors import CommandError
from curiosity.experiments.naming import group_name
from curiosity.experiments.presets import PRESETS, SWEEP_BASE, load_grid, resolve_study
from curiosity.experiments.sweep import expand, format_value, parse_seeds


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_expands_to_its_grid_over_its_base(name: str, tmp_path: Path) -> None:
    """Each study's runs are its grids' products x the seeds, named by their grid values, with
    the grid's values over the study's base over SWEEP_BASE (read from the preset, not
    restated)."""
    study = PRESETS[name]
    vqa = tmp_path / "best.pt" if study.needs_vqa else None
    if vqa is not None:
        vqa.write_bytes(b"x")
    runs = expand(study, [0, 3], vqa=vqa)
    assert len(runs) == 2 * sum(math.prod(len(v) for v in g.values()) for g in study.grids)
    assert len({r.name for r in runs}) == len(runs)
    for run in runs:
        assert run.name == f"{group_name(run.params)}/seed={run.seed}"
        assert run.config["seed"] == run.seed
        assert {k: run.config[k] for k in run.params} == run.params
        expected = {**SWEEP_BASE, **study.base}
        assert {k: run.config[k] for k in expected if k not in run.params} == {
            k: v for k, v in expected.items() if k not in run.params
        }
        if run.config["task"] == "goal":
            assert run.config["rung"] == "full"  # the dense task has no rung


def test_overrides_apply_to_every_run() -> None:
    runs = expand(PRESETS["sparsity"], [0, 1, 2], steps=1000, obs="pixels", envs=2)
    assert {(r.config["steps"], r.config["obs"], r.config["envs"]) for r in runs} == {
        (1000, "pixels", 2)
    }


def test_vqa_study_needs_a_checkpoint(tmp_path: Path) -> None:
    with pytest.raises(CommandError, match="needs --vqa"):
        expand(PRESETS["vqa"], [0])
    with pytest.raises(CommandError, match="no VQA checkpoint"):
        expand(PRESETS["vqa"], [0], vqa=tmp_path / "missing.pt")
    ckpt = tmp_path / "best.pt"
    ckpt.write_bytes(b"x")
    runs = {r.name: r.config for r in expand(PRESETS["vqa"], [0], vqa=ckpt)}
    assert runs["task=goal,answers=vqa/seed=0"]["vqa_checkpoint"] == str(ckpt.resolve())
    assert runs["task=goal,answers=oracle/seed=0"]["vqa_checkpoint"] is None


def test_grid_file(tmp_path: Path) -> None:
    path = tmp_path / "g.json"
    grid = {"alpha": [0.5, 0.9], "intrinsic_only": [True]}
    path.write_text(json.dumps({"base": {"obs": "state"}, "grid": grid}))
    study = resolve_study(str(path))
    assert study.name == "grid:g.json"
    names = [r.name for r in expand(study, [3, 4])]
    assert names == [
        "alpha=0.5,intrinsic_only=true/seed=3",
        "alpha=0.5,intrinsic_only=true/seed=4",
        "alpha=0.9,intrinsic_only=true/seed=3",
        "alpha=0.9,intrinsic_only=true/seed=4",
    ]
    path.write_text(
        json.dumps(
            {
                "base": {"obs": "state"},
                "grid": [{"task": ["goal"]}, {"task": ["ordering"], "rung": ["r10", "full"]}],
            }
        )
    )
    assert [r.name for r in expand(load_grid(path), [0])] == [
        "task=goal/seed=0",
        "task=ordering,rung=r10/seed=0",
        "task=ordering,rung=full/seed=0",
    ]
    with pytest.raises(CommandError, match="--envs sets envs"):
        path.write_text(json.dumps({"grid": {"envs": [1, 2]}}))
        expand(load_grid(path), [0], envs=4)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "does not exist"),
        ("{not json", "not valid JSON"),
        ("[1, 2]", "expected an object"),
        ('{"grid": {"lr": [1]}}', "unknown TrainConfig fields in grid: \\['lr'\\]"),
        ('{"grid": {"method": "ane"}}', "must be a non-empty list"),
        ('{"grid": {"seed": [1, 2]}}', "--seeds"),
        ('{"grids": {}}', "unknown keys"),
        ('{"base": {"method": "ane"}, "grid": {"method": ["ppo"]}}', "in both base and grid"),
        ('{"grid": [{"method": ["ppo"]}, 3]}', "or a non-empty list of such objects"),
        ('{"grid": {"method": ["ppo"]}, "improvement": "ane"}', '"improvement" must be'),
        ('{"grid": {"method": ["ppo"]}, "blocks": 0}', '"blocks" must be a positive number'),
        ('{"grid": {"method": ["ppo"]}, "blocks": "1e5"}', '"blocks" must be a positive number'),
    ],
)
def test_bad_grid_files(tmp_path: Path, content: str | None, message: str) -> None:
    path = tmp_path / "grid.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(CommandError, match=message):
        load_grid(path)


def test_invalid_configs_and_names(tmp_path: Path) -> None:
    path = tmp_path / "g.json"
    path.write_text(json.dumps({"grid": {"method": ["ane", "nope"]}}))
    with pytest.raises(CommandError, match="run method=nope/seed=0: unknown method"):
        expand(load_grid(path), [0])
    path.write_text(json.dumps({"grid": [{"task": ["ordering"], "rung": ["r9"]}]}))
    with pytest.raises(CommandError, match="unknown rung 'r9'"):
        expand(load_grid(path), [0])
    path.write_text(json.dumps({"grid": {"task": ["goal"], "rung": ["r3"]}}))
    with pytest.raises(CommandError, match="a rung of the ordering ladder was given but the task"):
        expand(load_grid(path), [0])
    with pytest.raises(CommandError, match="unknown preset 'sparse'"):
        resolve_study("sparse")
    goal = "There is a green sphere; are there any rubber cyan balls in front of it?"
    name = format_value(goal)  # a sentence becomes a path-safe slug with a digest of the text
    assert "/" not in name and " " not in name and name.startswith("There_is_a_green_sphere")
    assert name != format_value(goal.replace("green", "red"))
    assert (
        name
        == "There_is_a_green_sphere_~" + __import__("hashlib").sha1(goal.encode()).hexdigest()[:6]
    )
    assert "/" not in format_value("a/b") and format_value("a/b") != format_value("a_b")
    assert format_value(1e-4) == "0.0001" and format_value(None) == "null"


def test_parse_seeds() -> None:
    assert parse_seeds("3") == [0, 1, 2]
    assert parse_seeds("0,4,7") == [0, 4, 7]
    assert parse_seeds("5-7") == [5, 6, 7]
    for bad in ("x", "0", "1,1", "-2"):
        with pytest.raises(CommandError):
            parse_seeds(bad)


@pytest.mark.parametrize(
    "path", sorted(Path(__file__).parents[2].glob("scripts/grids/*.json")), ids=lambda p: p.name
)
def test_the_grids_of_the_results_page_load(path: Path) -> None:
    runs = expand(load_grid(path), [0, 1, 2], steps=100_000, obs="state")
    if path.name.startswith("goal_"):  # the two checks of the dense-goal collapse
        assert len(runs) == 6 and {r.config["task"] for r in runs} == {"goal"}
        assert {r.params["method"] for r in runs} == {"icm", "ane"}
    elif path.name == "defaults_two_stream.json":  # two-stream GAE (PPO's: episodic)
        assert len(runs) == 8 * 3 and {r.config["gae"] for r in runs} == {"two-stream"}
        assert {r.config["batch_size"] for r in runs} == {16}
        assert {r.params["method"] for r in runs} == {"icm", "rnd", "ane", "ppo"}
    elif path.name == "density_full.json":  # n = 1 vs 8 on the full ordering rule
        assert len(runs) == 2 * 3 and {r.config["rung"] for r in runs} == {"full"}
        assert {r.config["task"] for r in runs} == {"ordering"}
        assert {r.params["questions_per_step"] for r in runs} == {1, 8}
        assert {(r.config["method"], r.config["steps"]) for r in runs} == {("ane", 100_000)}
        assert load_grid(path).improvement == "questions_per_step=8"
    else:  # the minibatch comparison of the defaults study
        assert path.name == "defaults_minibatch.json" and len(runs) == 8 * 3
        settings = {
            (
                r.config["task"],
                r.config["rung"] if r.config["task"] == "ordering" else "",
                r.config["batch_size"],
            )
            for r in runs
        }
        assert settings == {("ordering", "r3", 16), ("goal", "", 16)}
        assert {r.params["method"] for r in runs} == {"ppo", "icm", "rnd", "ane"}


def test_sweep_help_lists_every_preset(capsys: pytest.CaptureFixture[str]) -> None:
    from curiosity.cli import main
    from curiosity.experiments.presets import PRESETS

    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    out = capsys.readouterr().out
    for name, study in PRESETS.items():
        assert f"  {name}: {study.description[:40]}" in out.replace("\n      ", " "), name


def test_every_preset_compares_a_value_of_its_own_grid(tmp_path: Path) -> None:
    """The comparison a study's report gives by default names values its runs have, of a field
    it varies (several fields: each a value of one run, the first a field of its grid)."""
    from curiosity.experiments.naming import format_value, parse_improvements

    checkpoint = tmp_path / "best.pt"
    checkpoint.touch()  # expand() only checks that a learned-answer study's checkpoint exists
    for study in PRESETS.values():
        configs = [
            r.config for r in expand(study, [0], vqa=checkpoint if study.needs_vqa else None)
        ]
        for compared in parse_improvements(study.improvement):
            first, value = compared[0]
            values = [format_value(v) for g in study.grids for v in g.get(first, [])]
            assert value in values, study.name
            assert any(all(format_value(c[k]) == v for k, v in compared) for c in configs), (
                study.name
            )
    assert PRESETS["defaults"].improvement == "gae=non-episodic"
    assert PRESETS["vqa"].to_json()["improvement"] == "answers=oracle"


def test_a_grid_file_names_its_comparison(tmp_path: Path) -> None:
    path = tmp_path / "g.json"
    path.write_text(
        json.dumps({"grid": {"gae": ["episodic", "two-stream"]}, "improvement": "gae=two-stream"})
    )
    assert load_grid(path).improvement == "gae=two-stream"
    path.write_text(json.dumps({"grid": {"method": ["ppo", "ane"]}}))
    assert load_grid(path).improvement == "method=ane"
    assert load_grid(path).blocks is None  # no per-block table unless the study asks
    path.write_text(json.dumps({"grid": {"method": ["ppo"]}, "blocks": 50_000}))
    assert load_grid(path).to_json()["blocks"] == 50_000
    assert PRESETS["sparsity-long"].blocks == PRESETS["sparsity"].blocks == 100_000


RESULTS = Path(__file__).parents[2] / "docs" / "results"


def test_the_confirmation_borrows_exactly_the_selection_seeds(tmp_path: Path) -> None:
    """The plan (docs/results/confirm/PLAN.md) trains seeds 5-14 of the four methods and 0-14 of
    n = 8, keeping sparsity-long's seeds 0-4, whose configurations must match to the field."""
    from curiosity.experiments.sweep import SweepOptions, run_sweep

    summary = run_sweep(
        SweepOptions(
            study="confirm",
            seeds="0-14",
            out=tmp_path / "c",
            dry_run=True,
            borrow=(str(RESULTS / "sparsity-long"),),
        )
    )
    plan = summary["plan"]
    kept = sorted(name for name, action in plan.items() if action == "kept")
    assert kept == sorted(
        f"method={m}/seed={s}" for m in ("ppo", "icm", "rnd", "ane") for s in range(5)
    )
    assert sum(action == "new" for action in plan.values()) == 55
    eight = [r for r in expand(PRESETS["confirm"], [5]) if r.config.get("questions_per_step") == 8]
    assert [r.name for r in eight] == ["method=ane,questions_per_step=8/seed=5"]
    assert {(r.config["task"], r.config["rung"], r.config["steps"]) for r in eight} == {
        ("ordering", "full", 1_000_000)
    }
    noise = run_sweep(
        SweepOptions(
            study="noise",
            seeds="0-9",
            out=tmp_path / "n",
            dry_run=True,
            borrow=(str(RESULTS / "sparsity"),),
        )
    )["plan"]
    assert sorted(n for n, a in noise.items() if a == "kept") == [
        f"answer_noise=none/seed={s}" for s in range(5)
    ]
    arms = {
        (r.config["answer_noise"], r.config["noise_rate"], r.config["noise_band"])
        for r in expand(PRESETS["noise"], [0])
    }
    assert arms == {("none", 0.0, 0.02), ("band", 0.0, 0.02)} | {
        ("symmetric", p, 0.02) for p in (0.01, 0.03, 0.1)
    }
    assert PRESETS["confirm-vqa"].needs_vqa


def test_the_noise_study_compares_every_noise_arm_with_exact_answers() -> None:
    """P(noise arm vs exact) needs each arm matched with the exact one on every field but the
    compared ones: the symmetric arms differ in ``noise_rate`` too, so the comparison holds it."""
    from curiosity.experiments.naming import parse_improvements

    study = PRESETS["noise"]
    (comparison,) = parse_improvements(study.improvement)
    compared = [k for k, _ in comparison]
    rest = {
        json.dumps(
            {k: v for k, v in r.config.items() if k not in compared}, sort_keys=True, default=str
        )
        for r in expand(study, [0])
    }
    assert len(rest) == 1  # five arms, one other-fields key: every arm meets the exact one
    values = {tuple(format_value(r.config[k]) for k in compared) for r in expand(study, [0])}
    assert len(values) == 5 and ("none", "0.0") in values
