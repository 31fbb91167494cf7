"""Results a clone keeps: export of a sweep to runs.csv + curves.csv, the report rebuilt from
them (on a committed fixture of a tiny real sweep), rungs, reference rows and the probability of
improvement."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from curiosity.cli import main
from curiosity.errors import CommandError
from curiosity.experiments import results
from curiosity.experiments.report import ReportOptions, make_report, parse_improvement
from tests.experiments.conftest import fake_sweep

FIXTURE = Path(__file__).parent / "fixtures" / "results"
NAN = math.nan
GROUPS = {
    f"task={t}{',rung=r3' if t == 'ordering' else ''},method={m}": {
        "task": t,
        "method": m,
        **({"rung": "r3"} if t == "ordering" else {}),
    }
    for t in ("goal", "ordering")
    for m in ("ppo", "ane")
}
CURVES = {
    "task=goal,method=ppo": [[0, 0.5, 1, 1], [0, 0, 0.5, 1], [NAN, 0, 0, 0]],
    "task=goal,method=ane": [[0, 0, 0, 0.5], [0, 0, 0, 0.5], [0, 0, 0, 0.5]],
    "task=ordering,rung=r3,method=ppo": [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]],
    "task=ordering,rung=r3,method=ane": [[0, 0, 0, 1], [0, 0, 1, 1], [0, 0, 0, 0]],
}
GRID = [
    {"task": ["goal"], "method": ["ppo", "ane"]},
    {"task": ["ordering"], "rung": ["r3"], "method": ["ppo", "ane"]},
]


def _rows(path: Path) -> dict[str, dict[str, str]]:
    with path.open(newline="") as f:
        return {r["configuration"]: r for r in csv.DictReader(f)}


def test_export_and_report_from_the_results_alone(tmp_path: Path) -> None:
    sweep = fake_sweep(tmp_path / "s", GROUPS, CURVES, grid=GRID)  # type: ignore[arg-type]
    full = make_report(
        sweep, options=ReportOptions(last=2, resamples=300, export=tmp_path / "results" / "fake")
    )
    runs = {r["run"]: r for r in csv.DictReader((tmp_path / "results/fake/runs.csv").open())}
    assert len(runs) == 12
    one = runs["task=ordering,rung=r3,method=ane/seed=1"]
    assert (one["task"], one["rung"], one["method"], one["seed"]) == ("ordering", "r3", "ane", "1")
    assert float(one["final_success"]) == 1.0 and float(one["steps_to_success"]) == 96
    shutil.rmtree(sweep)  # the report needs nothing but the results directory now
    again = make_report(
        tmp_path / "results" / "fake", tmp_path / "again", options=ReportOptions(resamples=300)
    )
    assert [g["scores"] for g in again["groups"]] == [g["scores"] for g in full["groups"]]
    assert [g["label"] for g in again["groups"]] == [
        "task=goal,method=ppo",
        "task=goal,method=ane",
        "task=ordering,rung=r3,method=ppo",
        "task=ordering,rung=r3,method=ane",
    ]
    # strata of the aggregate are the settings (task and rung)
    assert {a["label"]: a["tasks"] for a in again["aggregate"]}["method=ane"] == [
        "goal",
        "ordering/r3",
    ]
    # probability of improvement of ane over ppo: on r3, ane's runs (1, 1, 0) beat ppo's zeros
    # in 6 of 9 pairs and tie in 3
    pois = {(p["setting"], p["baseline"]): p for p in again["improvement"]}
    r3 = pois[("ordering/r3", "ppo")]["scores"]["final_success"]
    assert r3["p"] == pytest.approx((6 + 0.5 * 3) / 9)
    assert r3["ci"][0] <= r3["p"] <= r3["ci"][1]
    assert ("all", "ppo") in pois
    # any field and value: ppo over ane is the complement (ties count half on both sides)
    flipped = make_report(
        tmp_path / "results" / "fake",
        tmp_path / "flip",
        options=ReportOptions(resamples=300, improvement=("method", "ppo")),
    )
    back = {(p["setting"], p["baseline"]): p for p in flipped["improvement"]}
    assert back[("ordering/r3", "ane")]["scores"]["final_success"]["p"] == pytest.approx(
        1 - r3["p"]
    )
    assert main(["report", str(tmp_path / "results" / "fake"), "--improvement", "gae"]) == 2
    assert "Probability of improvement" in (tmp_path / "again" / "summary.md").read_text()
    for name in ("curves_success_rate.png", "curves_ext_return.png", "summary.csv"):
        assert (tmp_path / "again" / name).stat().st_size > 0


def test_downsampled_curves_keep_their_ends_and_means() -> None:
    t = np.arange(1, 251) * 1024.0
    success = np.where(np.arange(250) < 125, 0.0, 1.0)
    success[3] = NAN  # a rollout in which no episode ended is skipped, not zero
    d = results.downsample(
        {"timesteps": t, "success_rate": success, "ext_return_mean": success * 10}
    )
    assert len(d["timesteps"]) == results.CURVE_POINTS and d["timesteps"][-1] == t[-1]
    assert d["success_rate"][0] == 0.0 and d["success_rate"][-1] == 1.0
    assert np.nanmean(d["success_rate"]) == pytest.approx(0.5, abs=0.01)
    short = results.downsample({"timesteps": t[:7], "success_rate": success[:7]})
    assert list(short["timesteps"]) == list(t[:7])  # fewer rollouts than points: unchanged
    assert np.isnan(short["ext_return_mean"]).all()


def test_success_per_block_is_the_same_from_a_sweep_and_from_its_results(tmp_path: Path) -> None:
    """``--blocks``: each run's success rate per block of steps, from the down-sampled curve,
    so the results directory a clone keeps gives the numbers the sweep gave."""
    sweep = fake_sweep(tmp_path / "s", GROUPS, CURVES, grid=GRID)  # type: ignore[arg-type]
    full = make_report(
        sweep, options=ReportOptions(resamples=50, blocks=64, export=tmp_path / "results")
    )
    runs = {b["run"]: b["success_rate"] for b in full["blocks"]["runs"]}
    # rollouts of 32 steps: blocks of 64 steps hold two each; a rollout without an ended
    # episode (NaN) is skipped, not counted as zero
    assert runs["task=goal,method=ppo/seed=0"] == [0.25, 1.0]
    assert runs["task=goal,method=ppo/seed=2"] == [0.0, 0.0]
    assert runs["task=ordering,rung=r3,method=ane/seed=0"] == [0.0, 0.5]
    again = make_report(
        tmp_path / "results", tmp_path / "again", options=ReportOptions(resamples=50, blocks=64)
    )
    assert again["blocks"] == full["blocks"]
    with (tmp_path / "again" / "blocks.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 12 * 2
    assert rows[1] == {
        "configuration": "task=goal,method=ppo",
        "seed": "0",
        "run": "task=goal,method=ppo/seed=0",
        "block": "2",
        "first_step": "65",
        "last_step": "128",
        "success_rate": "1.0",
    }
    md = (tmp_path / "again" / "summary.md").read_text()
    assert "## Success rate per block of 64 steps (%)" in md
    assert "| `task=goal,method=ppo` | 0 | 25.0, 100.0 |" in md

    def first_run(steps: int) -> list[float]:
        report = make_report(
            tmp_path / "results",
            tmp_path / str(steps),
            options=ReportOptions(resamples=50, blocks=steps),
        )
        return report["blocks"]["runs"][0]["success_rate"]  # task=goal,method=ppo/seed=0

    # blocks longer than the run: one block, the whole run; past the last whole block: in it
    assert first_run(1000) == [0.625]
    assert first_run(56) == [0.0, 2.5 / 3]  # 128 / 56 rounds to 2 blocks
    assert "blocks" not in make_report(
        tmp_path / "results", tmp_path / "none", options=ReportOptions(resamples=50)
    )
    with pytest.raises(SystemExit) as refused:
        main(["report", str(tmp_path / "results"), "--blocks", "0"])
    assert refused.value.code == 2


def test_a_study_gives_its_own_blocks(tmp_path: Path) -> None:
    """A study's report has the per-block table its study names (``blocks``) without the flag;
    results exported before studies recorded one take their preset's."""
    root = tmp_path / "r"
    shutil.copytree(FIXTURE / "tiny", root)
    study_json = root / "study.json"
    study = json.loads(study_json.read_text())
    assert "blocks" not in study["study"]
    assert "blocks" not in make_report(
        root, options=ReportOptions(resamples=20)
    )  # tiny: no preset, no table
    study["preset"] = "sparsity-long"  # recorded no blocks: the preset's
    study_json.write_text(json.dumps(study))
    assert make_report(root, options=ReportOptions(resamples=20))["blocks"]["steps"] == 100_000
    study["study"]["blocks"] = 64  # the study's own, over its preset's
    study_json.write_text(json.dumps(study))
    assert make_report(root, options=ReportOptions(resamples=20))["blocks"]["steps"] == 64
    assert (
        make_report(root, options=ReportOptions(resamples=20, blocks=32))["blocks"]["steps"] == 32
    )  # the flag's
    study["study"]["blocks"] = None  # a study that records none has none
    study_json.write_text(json.dumps(study))
    assert "blocks" not in make_report(root, options=ReportOptions(resamples=20))
    for bad in (0, -5, "64", 1.5, True):  # a hand-edited study.json: one line, no traceback
        study["study"]["blocks"] = bad
        study_json.write_text(json.dumps(study))
        refused = f"^{re.escape(str(root))}: the study's blocks .* is not a positive"
        with pytest.raises(CommandError, match=refused):
            make_report(root, tmp_path / "bad", options=ReportOptions(resamples=20))
        assert not (tmp_path / "bad").exists()  # refused before anything is written
    assert main(["report", str(root)]) == 2


def test_the_committed_fixture_regenerates_every_report(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    root = tmp_path / "results"
    shutil.copytree(FIXTURE, root)
    assert main(["report", str(root), "--resamples", "200"]) == 0  # every study of the folder
    out = root / "tiny" / "report"
    table = _rows(out / "summary.csv")
    # labelled as the sweep named the runs: the goal task's runs do not name a rung
    assert set(table) == {
        f"task={t},method={m}" for t in ("goal", "ordering,rung=r10") for m in ("ppo", "ane")
    }
    assert all(row["n_seeds"] == "2" for row in table.values())
    md = (out / "summary.md").read_text()
    assert "## Reference policies" in md and "ordering/r10 | greedy" in md  # reference.csv beside
    assert (out / "curves_success_rate.png").stat().st_size > 10_000
    assert "# Sweep report: tiny" in capsys.readouterr().out


def test_results_errors_are_one_line(tmp_path: Path) -> None:
    root = tmp_path / "r"
    shutil.copytree(FIXTURE / "tiny", root)
    with pytest.raises(CommandError, match="already a results directory"):
        make_report(root, options=ReportOptions(export=tmp_path / "x"))
    (root / "curves.csv").unlink()
    with pytest.raises(CommandError, match="missing curves.csv"):
        make_report(root)
    shutil.copy(FIXTURE / "tiny" / "curves.csv", root / "curves.csv")
    with (FIXTURE / "tiny" / "runs.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    with (root / "runs.csv").open("w", newline="") as f:  # every column, one config not JSON
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows([{**rows[0], "config": "{not json"}, *rows[1:]])
    with pytest.raises(CommandError, match="corrupt results file"):
        make_report(root)
    with pytest.raises(CommandError, match="--reference .* does not exist"):
        make_report(
            FIXTURE / "tiny", tmp_path / "o", options=ReportOptions(reference=tmp_path / "none.csv")
        )


def test_video_of_a_trained_run(
    tiny_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from PIL import Image

    from curiosity.training.video import PANEL_WIDTH

    run = tiny_sweep / "method=ane" / "seed=0"
    out = tmp_path / "ane.gif"
    assert (
        main(
            [
                "evaluate",
                str(run),
                "--video",
                str(out),
                "--video-episodes",
                "2",
                "--video-size",
                "96",
            ]
        )
        == 0
    )
    printed = json.loads(capsys.readouterr().out)
    with Image.open(out) as gif:
        assert gif.size == (96 + PANEL_WIDTH, 96)
        # the start, then one frame per step: two episodes of at most 20 steps
        assert gif.n_frames == printed["frames"] and 3 <= gif.n_frames <= 41
        gif.seek(1)
        caption = np.asarray(gif.convert("RGB"))[:, 96:]
        assert (caption < 128).any()  # text was drawn beside the scene
    assert main(["evaluate", str(run), "--video", str(tmp_path / "a.mp4")]) == 2
    assert "only animated GIFs" in capsys.readouterr().err
    assert main(["evaluate", str(tmp_path), "--video", str(out)]) == 2
    assert not (tmp_path / "config.json").exists()


def test_two_studies_in_one_report(tmp_path: Path) -> None:
    """An option measured in one study against the default measured in another: the runs share
    names, and one report holds both, told apart by the field that differs."""
    base = {"task=goal,method=ane": {"task": "goal", "method": "ane", "gae": "non-episodic"}}
    default = fake_sweep(
        tmp_path / "a",
        base,
        {"task=goal,method=ane": [[0, 0, 0, 0]] * 3},
        grid={"method": ["ane"]},
        preset="defaults",
    )
    option = fake_sweep(
        tmp_path / "b",
        {k: {**v, "gae": "two-stream"} for k, v in base.items()},
        {"task=goal,method=ane": [[0, 1, 1, 1]] * 3},
        grid={"method": ["ane"]},
        preset="two-stream",
    )
    make_report(
        default,
        options=ReportOptions(last=2, resamples=100, export=tmp_path / "results" / "defaults"),
    )
    result = make_report(
        [tmp_path / "results" / "defaults", option],
        tmp_path / "both",
        options=ReportOptions(last=2, resamples=100, improvement=("gae", "two-stream")),
    )
    assert result["preset"] == "defaults + two-stream" and result["runs_used"] == 6
    # neither sweep names gae in its runs, so the labels keep every parameter to differ
    assert sorted(g["label"] for g in result["groups"]) == ["gae=non-episodic", "gae=two-stream"]
    runs = {g["label"]: g["runs"] for g in result["groups"]}
    assert runs["gae=two-stream"][0] == "two-stream/task=goal,method=ane/seed=0"
    poi = [p for p in result["improvement"] if p["baseline"] == "non-episodic"]
    assert poi and poi[0]["scores"]["final_success"]["p"] == 1.0
    with pytest.raises(CommandError, match="give --out"):
        make_report([default, option])
    with pytest.raises(CommandError, match="given twice"):
        make_report([default, default], tmp_path / "twice")
    assert (
        main(
            [
                "report",
                str(default),
                str(option),
                "--out",
                str(tmp_path / "cli"),
                "--resamples",
                "100",
            ]
        )
        == 0
    )
    assert (tmp_path / "cli" / "summary.md").is_file()


def test_an_option_of_one_study_against_the_baselines_of_another(tmp_path: Path) -> None:
    """``--improvement`` on several fields: eight questions per step (a density-like study)
    against every other method and n (a sparsity-like study); the run both studies hold, one
    borrowed from the other, counts once."""
    base = {"task": "ordering", "rung": "r1"}
    sparsity = fake_sweep(
        tmp_path / "sparsity",
        {f"method={m}": {**base, "method": m} for m in ("ppo", "ane")},
        {"method=ppo": [[0, 0, 0, 0]] * 3, "method=ane": [[0, 0, 0.5, 0.5]] * 3},
        grid={"method": ["ppo", "ane"]},
        preset="sparsity",
    )
    density = fake_sweep(
        tmp_path / "density",
        {
            f"questions_per_step={n}": {**base, "method": "ane", "questions_per_step": n}
            for n in (1, 8)
        },
        {
            "questions_per_step=1": [[0, 0, 0.5, 0.5]] * 3,
            "questions_per_step=8": [[0, 1, 1, 1]] * 3,
        },
        grid={"questions_per_step": [1, 8]},
        preset="density",
    )
    eight = (("method", "ane"), ("questions_per_step", "8"))
    result = make_report(
        [density, sparsity],
        tmp_path / "both",
        options=ReportOptions(last=2, resamples=100, improvement=eight),
    )
    # the n = 1 runs of Ask & Explore are in both studies: three runs, not six
    assert result["runs_used"] == 9
    assert len(result["shared_runs"]) == 3
    assert result["shared_runs"][0] == {
        "run": "sparsity/method=ane/seed=0",
        "same_as": "density/questions_per_step=1/seed=0",
    }
    assert sorted(len(g["seeds"]) for g in result["groups"]) == [3, 3, 3]
    pois = {
        (p["setting"], p["baseline"]): p["scores"]["final_success"]["p"]
        for p in result["improvement"]
    }
    assert pois == {
        ("ordering/r1", "method=ppo,questions_per_step=1"): 1.0,
        ("ordering/r1", "method=ane,questions_per_step=1"): 1.0,
    }
    summary = (tmp_path / "both" / "summary.md").read_text()
    assert "## Probability of improvement of method=ane,questions_per_step=8" in summary
    assert "3 runs that two of the studies hold (borrowed) are counted once" in summary
    # the command line takes the same comparison; a malformed one is refused in one line
    assert (
        main(
            [
                "report",
                str(density),
                str(sparsity),
                "--out",
                str(tmp_path / "cli"),
                "--resamples",
                "100",
                "--improvement",
                "method=ane,questions_per_step=8",
            ]
        )
        == 0
    )
    for bad in ("method=ane,questions_per_step", "method=ane,method=ppo"):
        with pytest.raises(CommandError, match="--improvement"):
            parse_improvement(bad)


def test_a_study_reports_its_own_comparison(tmp_path: Path) -> None:
    """Without --improvement a report gives the comparison its study names (the defaults study:
    non-episodic returns over episodic), also when regenerated from the results alone."""
    groups = {
        f"gae={g},method=ane": {"method": "ane", "gae": g} for g in ("episodic", "non-episodic")
    }
    curves = {
        "gae=episodic,method=ane": [[0, 0, 0, 0]] * 3,
        "gae=non-episodic,method=ane": [[0, 1, 1, 1]] * 3,
    }
    grid = {"gae": ["episodic", "non-episodic"], "method": ["ane"]}
    sweep = fake_sweep(tmp_path / "s", groups, curves, grid=grid, preset="defaults")

    def compared(result: dict) -> set[tuple[str, str]]:
        return {(p["field"], p["value"]) for p in result["improvement"]}

    first = make_report(
        sweep,
        options=ReportOptions(last=2, resamples=100, export=tmp_path / "results" / "defaults"),
    )
    assert compared(first) == {("gae", "non-episodic")}
    assert first["improvement"][0]["scores"]["final_success"]["p"] == 1.0
    again = make_report(
        tmp_path / "results" / "defaults", tmp_path / "again", options=ReportOptions(resamples=100)
    )
    assert compared(again) == {("gae", "non-episodic")}
    chosen = make_report(
        tmp_path / "results" / "defaults",
        tmp_path / "o",
        options=ReportOptions(resamples=100, improvement=("gae", "episodic")),
    )
    assert compared(chosen) == {("gae", "episodic")}
    # what the manifest records wins over the preset's
    manifest = json.loads((sweep / "sweep.json").read_text())
    manifest["study"]["improvement"] = "gae=episodic"
    (sweep / "sweep.json").write_text(json.dumps(manifest))
    assert compared(
        make_report(sweep, tmp_path / "m", options=ReportOptions(last=2, resamples=100))
    ) == {("gae", "episodic")}


def test_a_learned_answer_run_is_matched_by_its_checkpoint_content(tmp_path: Path) -> None:
    """A committed run with learned answers is kept in another clone, where the same VQA
    checkpoint lies at another path; a different checkpoint at the planned path is refused."""
    import hashlib

    from curiosity.experiments.plan import ConfigMismatch, expand, kept_runs
    from curiosity.experiments.presets import load_grid
    from tests.experiments.conftest import write_grid

    first = tmp_path / "clone-a" / "best.pt"
    first.parent.mkdir()
    first.write_bytes(b"the weights")
    learned = {"method": "ane", "answers": "vqa", "vqa_checkpoint": str(first), "steps": 128}
    curves = {"answers=vqa": [[0, 1, 1, 1]] * 2}
    sweep = fake_sweep(tmp_path / "s", {"answers=vqa": learned}, curves, grid={"answers": ["vqa"]})
    make_report(sweep, options=ReportOptions(last=2, resamples=50, export=tmp_path / "results"))
    rows = list(csv.DictReader((tmp_path / "results" / "runs.csv").open()))
    assert {r["vqa_sha256"] for r in rows} == {hashlib.sha256(b"the weights").hexdigest()}
    other = tmp_path / "clone-b" / "best.pt"
    other.parent.mkdir()
    shutil.copy(first, other)
    first.unlink()  # the first clone is gone
    study = load_grid(write_grid(tmp_path / "g.json", {"answers": ["vqa"]}, method="ane"))
    planned = expand(study, [0, 1], steps=128, vqa=other)
    assert set(kept_runs(tmp_path / "results", planned)) == {
        "answers=vqa/seed=0",
        "answers=vqa/seed=1",
    }
    other.write_bytes(b"retrained weights")
    with pytest.raises(ConfigMismatch, match="another configuration .*vqa_checkpoint 'sha256:"):
        kept_runs(tmp_path / "results", expand(study, [0, 1], steps=128, vqa=other))


def test_mechanism_curves_are_exported_and_read_back(tmp_path: Path) -> None:
    groups = {"task=goal,method=ane": {"task": "goal", "method": "ane"}}
    extra = {
        "task=goal,method=ane": {
            "flips_per_question": 0.04,
            "int_reward_mean": 0.5,
            "x_span": 1.25,
            "pair_distance": 0.75,
            "ordered_pairs": 1.5,
        }
    }
    curves = {"task=goal,method=ane": [[0, 0, 1, 1], [0, 1, 1, 1]]}
    grid = {"task": ["goal"], "method": ["ane"]}
    sweep = fake_sweep(tmp_path / "s", groups, curves, grid=grid, extra=extra)
    make_report(sweep, options=ReportOptions(last=2, resamples=100, export=tmp_path / "r"))
    with (tmp_path / "r" / "curves.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [float(r["x_span"]) for r in rows] == [1.25] * 8
    assert {float(r["ordered_pairs"]) for r in rows} == {1.5}
    with (tmp_path / "r" / "runs.csv").open() as f:
        run = next(csv.DictReader(f))
    assert float(run["final_pair_distance"]) == 0.75
    assert float(run["flips_per_question"]) == 0.04
    _, back = results.read_results(tmp_path / "r")
    assert back[0].metrics["int_reward_mean"].tolist() == [0.5] * 4
    # a results directory written before runs logged them reads as NaN curves
    _, old = results.read_results(FIXTURE / "tiny")
    assert np.isnan(old[0].metrics["x_span"]).all()
    assert math.isnan(old[0].scores["final_x_span"])
