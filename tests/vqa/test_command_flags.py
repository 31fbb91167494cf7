"""``ane generate`` and ``ane eval-vqa`` take their flags from their dataclasses
(GenerateConfig, EvaluationConfig): one flag per field, named after it, the older spellings
kept, and the defaults the dataclass's (and the library's)."""

from __future__ import annotations

import dataclasses
import inspect
from typing import get_args

import pytest

from curiosity.commands.config_args import config_kwargs
from tests.cli.parsers import flags, subparser


def test_every_generate_config_field_has_its_flag() -> None:
    from vqa.dataset.config import GenerateConfig

    actions = flags(subparser("generate"))
    for f in dataclasses.fields(GenerateConfig):
        if f.name in ("policy_digest", "_version"):  # read from the --policy run; internal
            assert f.name not in actions
            continue
        assert "--" + f.name.replace("_", "-") in actions[f.name].option_strings, f.name
    for field, old in (
        ("split_fractions", "--split"),
        ("holdout_fraction", "--holdout"),
        ("compression_level", "--compression"),
    ):
        assert old in actions[field].option_strings  # the older spellings still work


def test_generate_defaults_are_the_configs_and_every_flag_sets_its_field() -> None:
    from vqa.commands.generate import config_from_args
    from vqa.dataset.config import GenerateConfig

    parser = subparser("generate")
    assert config_from_args(parser.parse_args(["--out", "x.h5"])) == GenerateConfig()
    args = parser.parse_args(
        "--out x.h5 --frames 7 --questions-per-frame 3 --families 1,zero_hop --resolution 32 "
        "--seed 5 --min-pushes 1 --max-pushes 2 --policy wall --split 0.5,0.25,0.25 "
        "--holdout 0.2 --render-quality original --compression 9".split()
    )
    assert config_from_args(args) == GenerateConfig(
        frames=7,
        questions_per_frame=3,
        families=("one_hop", "zero_hop"),
        resolution=32,
        seed=5,
        min_pushes=1,
        max_pushes=2,
        policy="wall",
        split_fractions=(0.5, 0.25, 0.25),
        holdout_fraction=0.2,
        render_quality="original",
        compression_level=9,
    )
    long = parser.parse_args(
        ["--out", "x", "--split-fractions", "1,0,0", "--compression-level", "1"]
    )
    assert config_from_args(long).split_fractions == (1.0, 0.0, 0.0)


def test_the_render_qualities_are_the_renderers() -> None:
    from curiosity.env.render import RENDER_QUALITIES
    from vqa.dataset.config import RenderQuality

    assert get_args(RenderQuality) == RENDER_QUALITIES
    assert flags(subparser("generate"))["render_quality"].choices == list(RENDER_QUALITIES)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--frames", "0"], "argument --frames: must be a positive integer"),
        (["--render-quality", "bad"], "invalid choice: 'bad'"),
        (["--split", "0.5"], "expected three numbers like 0.8,0.1,0.1"),
    ],
)
def test_bad_generate_flags_are_usage_errors(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        subparser("generate").parse_args(["--out", "x.h5", *argv])
    assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_eval_vqa_flags_are_the_evaluation_configs_with_evaluates_defaults() -> None:
    from vqa.dataset.config import SPLITS
    from vqa.evaluation.config import EXECUTORS, EvaluationConfig, Split
    from vqa.evaluation.evaluate import evaluate

    parser = subparser("eval-vqa")
    actions = flags(parser)
    keywords = inspect.signature(evaluate).parameters
    for f in dataclasses.fields(EvaluationConfig):
        assert "--" + f.name.replace("_", "-") in actions[f.name].option_strings, f.name
        assert keywords[f.name].default == f.default, f.name  # the library's default too
    assert get_args(Split) == (*SPLITS, "all") and actions["split"].choices == [*SPLITS, "all"]
    assert actions["executor"].choices == list(EXECUTORS) == ["model", "positions"]
    args = parser.parse_args(
        "ck.pt --data d.h5 --split val --families 2,3 --executor positions --batch-frames 9 "
        "--threads 2 --device cuda".split()
    )
    assert EvaluationConfig(**config_kwargs(EvaluationConfig, args)) == EvaluationConfig(
        "val", ("two_hop", "three_hop"), "positions", 9, 2, "cuda"
    )
    assert not hasattr(parser.parse_args(["ck.pt", "--data", "d.h5"]), "split")


def test_the_default_recipe_is_defined_with_the_recipes() -> None:
    from vqa.commands import train_vqa
    from vqa.demo import DemoConfig
    from vqa.training.config import DEFAULT_RECIPE, RECIPES

    assert DEFAULT_RECIPE in RECIPES and DemoConfig().vqa_recipe == DEFAULT_RECIPE
    assert not hasattr(train_vqa, "DEFAULT_RECIPE")
