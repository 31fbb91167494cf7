"""The configuration dataclasses are their commands' interfaces: one flag per field, named after
it, with the field's type, choices and documentation."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Literal

import pytest

from curiosity.commands.config_args import _plain, attribute_docs, config_kwargs
from curiosity.training.config import PAPER_GOAL, TrainConfig
from tests.cli.parsers import flags, subparser


def test_every_train_config_field_has_its_flag() -> None:
    actions = flags(subparser("train"))
    docs = attribute_docs(TrainConfig)
    for f in dataclasses.fields(TrainConfig):
        assert f.name in actions, f"TrainConfig.{f.name} has no flag"
        action = actions[f.name]
        assert "--" + f.name.replace("_", "-") in action.option_strings
        assert f.name in docs, f"TrainConfig.{f.name} is not documented"
        if f.name != "goal":  # the help is the field's documentation (goal's is the CLI's own)
            assert action.help.startswith(_plain(docs[f.name])), f.name
    assert actions["method"].choices == ["ppo", "ane", "ane-icm", "icm", "rnd"]
    assert actions["gae"].choices == ["episodic", "non-episodic", "two-stream"]
    assert "--lr" in actions["learning_rate"].option_strings  # older spellings still work
    assert "--vqa" in actions["vqa_checkpoint"].option_strings


def test_flags_set_every_field() -> None:
    from curiosity.commands.train import config_from_args

    parser = subparser("train")
    argv = [
        "--run-dir",
        "x",
        "--task",
        "ordering",
        "--rung",
        "r3",
        "--method",
        "icm",
        "--gamma",
        "0.97",
        "--gae-lambda",
        "0.9",
        "--clip-range",
        "0.2",
        "--ent-coef",
        "0.01",
        "--vf-coef",
        "0.4",
        "--max-grad-norm",
        "1.0",
        "--resolution",
        "48",
        "--lr",
        "3e-4",
        "--no-int-norm",
        "--intrinsic-only",
        "--workers",
        "none",
        "--n-epochs",
        "5",
        "--pool-dedup",
        "answers",
        "--multisamples",
        "0",
    ]
    config = config_from_args(parser.parse_args(argv))
    assert isinstance(config, TrainConfig)
    assert (config.task, config.rung, config.method, config.goal) == ("ordering", "r3", "icm", None)
    assert (config.gamma, config.gae_lambda, config.clip_range, config.ent_coef) == (
        0.97,
        0.9,
        0.2,
        0.01,
    )
    assert (config.vf_coef, config.max_grad_norm, config.resolution) == (0.4, 1.0, 48)
    assert config.learning_rate == 3e-4 and not config.normalize_intrinsic
    assert config.intrinsic_only and config.workers is None and config.n_epochs == 5
    assert config.pool_dedup == "answers" and config.multisamples == 0
    default = config_from_args(parser.parse_args(["--run-dir", "x"]))
    assert default == TrainConfig() and default.goal == PAPER_GOAL
    family = config_from_args(parser.parse_args(["--run-dir", "x", "--goal-family", "two_hop"]))
    assert family.goal is None and family.goal_family == "two_hop"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--method", "dqn"], "invalid choice: 'dqn'"),
        (["--steps", "0"], "must be a positive integer"),
        (["--hops", "4"], "invalid choice: 4"),
    ],
)
def test_bad_flags_are_usage_errors(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        subparser("train").parse_args(["--run-dir", "x", *argv])
    assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_every_vqa_config_field_has_its_flag() -> None:
    from vqa.commands.train_vqa import model_flags, run
    from vqa.training.train import RECIPES
    from vqa.training.train import TrainConfig as VQATrainConfig

    parser = subparser("train-vqa")
    actions = flags(parser)
    docs = {**attribute_docs(VQATrainConfig), **attribute_docs(model_flags())}
    for name in VQATrainConfig(data="d.h5", out="o").to_dict():  # the flat form, config.json
        assert name in actions, f"vqa TrainConfig's {name} has no flag"
        assert "--" + name.replace("_", "-") in actions[name].option_strings
        assert docs.get(name), f"vqa TrainConfig's {name} is not documented"
    assert "--aux-hidden" in actions["position_hidden"].option_strings  # the older spelling
    assert actions["fusion"].choices == ["concat", "film", "product", "relational"]
    assert actions["recipe"].choices == tuple(RECIPES)
    args = parser.parse_args(
        [
            "--out",
            "o",
            "--data",
            "d.h5",
            "--recipe",
            "keypoints",
            "--lr-schedule",
            "constant",
            "--rnn-layers",
            "1",
            "--log-every",
            "10",
            "--fc-dims",
            "64,32",
            "--no-preload",
        ]
    )
    assert args.func is run and args.lr_schedule == "constant" and args.rnn_layers == 1
    assert args.fc_dims == (64, 32) and args.preload is False and not hasattr(args, "epochs")


@dataclasses.dataclass
class _Knobs:
    """A config for the flags' own tests.

    Attributes:
        path: Where it goes (None: nowhere).
        flag: Switch it on.
    """

    path: str | None = None
    flag: bool = False


def test_argparse_kwargs_replace_the_generated_ones(capsys: pytest.CaptureFixture[str]) -> None:
    from curiosity.commands.config_args import add_config_arguments, config_kwargs

    plain = argparse.ArgumentParser()
    add_config_arguments(plain, _Knobs)
    assert config_kwargs(_Knobs, plain.parse_args(["--path", "none", "--no-flag"])) == {
        "path": None,
        "flag": False,
    }
    parser = argparse.ArgumentParser()
    kwargs = {"path": {"metavar": "DIR", "type": str}, "flag": {"action": "store_true"}}
    add_config_arguments(parser, _Knobs, argparse_kwargs=kwargs)
    given = config_kwargs(_Knobs, parser.parse_args(["--path", "none", "--flag"]))
    assert given == {"path": "none", "flag": True}  # the type as given: "none" is a name
    assert config_kwargs(_Knobs, parser.parse_args([])) == {}  # unset flags stay unset
    assert "--path DIR" in parser.format_help() and "Where it goes" in parser.format_help()
    with pytest.raises(SystemExit):
        parser.parse_args(["--no-flag"])  # a store_true flag has no --no- form
    assert "unrecognized arguments: --no-flag" in capsys.readouterr().err


def test_every_report_option_has_its_flag() -> None:
    from curiosity.commands.report import options_from_args, run
    from curiosity.experiments.report import ReportOptions

    parser = subparser("report")
    actions = flags(parser)
    docs = attribute_docs(ReportOptions)
    for f in dataclasses.fields(ReportOptions):
        assert "--" + f.name.replace("_", "-") in actions[f.name].option_strings
        assert docs.get(f.name), f"ReportOptions.{f.name} is not documented"
    order = [a.option_strings[0] for a in parser._actions if a.option_strings][1:]
    assert order == [
        "--out",
        "--last",
        "--resamples",
        "--seed",
        "--export",
        "--reference",
        "--improvement",
        "--blocks",
        "--headline",
        "--include-unfinished",
    ]
    assert options_from_args(parser.parse_args(["d"])) == ReportOptions()
    argv = ["d", "--last", "3", "--resamples", "50", "--seed", "2", "--export", "x"]
    argv += ["--reference", "r.csv", "--improvement", "gae=episodic", "--blocks", "64"]
    args = parser.parse_args([*argv, "--include-unfinished", "--out", "o"])
    assert args.func is run and args.out == "o" and args.sweep_dir == ["d"]
    assert options_from_args(args) == ReportOptions(
        last=3,
        resamples=50,
        seed=2,
        export="x",
        reference="r.csv",
        improvement=((("gae", "episodic"),),),  # one comparison of one field
        blocks=64,
        include_unfinished=True,
    )


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Options:
    """A command's options.

    Attributes:
        source: Where from.
        out: Where to.
        count: How many.
        label: A name.
        tag: Tags.
        dry_run: Plan only.
        progress: Show progress.
        mode: The mode.
    """

    source: str
    out: str
    count: int | None = None
    label: str = "x"
    tag: tuple[str, ...] = ()
    dry_run: bool = False
    progress: bool = True
    mode: Literal["fast", "slow"] | None = None


def _options(argv: list[str], *, accept_none: bool = False) -> _Options:
    from curiosity.commands.config_args import add_config_arguments, config_kwargs

    parser = argparse.ArgumentParser(prog="x")
    add_config_arguments(
        parser,
        _Options,
        metavars={"source": "SRC", "tag": "T"},
        positional=("source",),
        required=("out",),
        repeatable=("tag",),
        switches=("dry_run", "progress"),
        accept_none=accept_none,
    )
    usage = " ".join(parser.format_usage().split())
    assert usage == (
        "usage: x [-h] --out OUT [--count COUNT] [--label LABEL] [--tag T] [--dry-run] "
        "[--no-progress] [--mode {fast,slow}] SRC"
    )
    return _Options(**config_kwargs(_Options, parser.parse_args(argv)))


def test_positional_required_repeatable_and_switch_fields() -> None:
    assert _options(["a", "--out", "o"]) == _Options(source="a", out="o")
    given = ["a", "--out", "o", "--tag", "t1", "--tag", "t2", "--dry-run", "--no-progress"]
    options = _options([*given, "--count", "3", "--mode", "slow", "--label", "y"])
    assert options == _Options(
        source="a",
        out="o",
        count=3,
        label="y",
        tag=("t1", "t2"),
        dry_run=True,
        progress=False,
        mode="slow",
    )
    assert _options(["a", "--out", "o", "--count", "none"], accept_none=True).count is None


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "the following arguments are required: SRC, --out"),
        (["a"], "the following arguments are required: --out"),
        (["a", "--out", "o", "--count", "none"], "invalid int value: 'none'"),
        (["a", "--out", "o", "--mode", "none"], "invalid choice: 'none'"),
        (["a", "--out", "o", "--progress"], "unrecognized arguments: --progress"),
        (["a", "--out", "o", "--no-dry-run"], "unrecognized arguments: --no-dry-run"),
    ],
)
def test_options_refused(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        _options(argv)
    assert exit_.value.code == 2 and message in capsys.readouterr().err


def _option_classes() -> dict[str, type]:
    from curiosity.bench import BenchOptions
    from curiosity.commands.evaluate import EvaluateOptions
    from curiosity.commands.reference import ReferenceOptions
    from curiosity.experiments.sweep import SweepOptions

    return {
        "sweep": SweepOptions,
        "bench": BenchOptions,
        "evaluate": EvaluateOptions,
        "reference": ReferenceOptions,
    }


@pytest.mark.parametrize("command", ["sweep", "bench", "evaluate", "reference"])
def test_every_option_has_its_flag(command: str) -> None:
    """Each command's options dataclass is its interface: a flag per field (named after it, or
    the field's name for a positional), documented, and no flag besides."""
    cls = _option_classes()[command]
    parser = subparser(command)
    actions = flags(parser)
    docs = attribute_docs(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    assert set(actions) - {"help"} == names
    for name in names:
        assert docs.get(name), f"{cls.__name__}.{name} is not documented"
        flag = name.replace("_", "-")
        strings = actions[name].option_strings
        assert not strings or {"--" + flag, "--no-" + flag} & set(strings), name
    defaults = cls(
        **{f.name: "x" for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING}
    )
    required = {"sweep": ["x", "--out", "x"], "evaluate": ["x"]}.get(command, [])
    given = config_kwargs(cls, parser.parse_args(required))
    assert cls(**given) == defaults  # the flags' defaults are the dataclass's


def test_sweep_flags_make_its_options() -> None:
    from curiosity.experiments.sweep import SweepOptions

    argv = ["density", "--out", "X", "--seeds", "0-4", "--steps", "5", "--jobs", "2"]
    argv += ["--ray", "auto", "--obs", "state", "--envs", "3", "--vqa", "c.pt", "--results", "R"]
    argv += ["--borrow", "a", "--borrow", "b", "--only", "rung=full", "--only", "method=ane"]
    args = subparser("sweep").parse_args([*argv, "--dry-run", "--no-progress"])
    assert SweepOptions(**config_kwargs(SweepOptions, args)) == SweepOptions(
        study="density",
        out="X",
        seeds="0-4",
        steps=5,
        jobs=2,
        ray="auto",
        obs="state",
        envs=3,
        vqa="c.pt",
        results="R",
        borrow=("a", "b"),
        only=("rung=full", "method=ane"),
        dry_run=True,
        progress=False,
    )
