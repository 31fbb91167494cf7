"""``ane train-vqa``: train the CNN+LSTM VQA model on a dataset file from ``ane generate``.

Trains on the file's train split and keeps the checkpoint with the best validation accuracy;
stops after --epochs, after --patience evaluations without improvement, or after --time-limit.
The run folder (--out) gets best.pt, last.pt, config.json, metrics.csv, tb/ (TensorBoard) and
metadata.json. --resume continues a stopped run exactly (options not given are taken from the
run's config.json; only --epochs, --time-limit, --patience, --threads, --workers and --device
may change).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
from typing import Any, get_type_hints

from curiosity.commands.args import check_device, positive_float, positive_int


def _dims(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected sizes like 1024 or 1024,512, got {text!r}"
        ) from None


POSITIVE = (
    "epochs",
    "batch_frames",
    "val_frames",
    "threads",
    "film_layers",
    "cnn_layers",
    "cnn_channels",
    "keypoints",
    "wordvec_dim",
    "rnn_dim",
    "rnn_layers",
    "log_every",
)
"""Fields whose flags take positive integers."""

MODEL_ALIASES = {"classifier_dropout": ["--dropout"], "position_hidden": ["--aux-hidden"]}
"""Older spellings of model flags (``--aux-hidden`` named the training config's field)."""


@functools.cache
def model_flags() -> type:
    """A dataclass of the model's flat arguments that a training config chooses
    (:data:`vqa.model.config.CHOSEN_NAMES`), each with its part's annotation, default and
    documentation: what :func:`~curiosity.commands.config_args.add_config_arguments` makes the
    model's flags of."""
    from curiosity.commands.config_args import attribute_docs
    from vqa.model.config import CHOSEN_NAMES, flat_field

    specs: list[tuple[str, Any, Any]] = []
    docs = []
    for name in CHOSEN_NAMES:
        part, part_field = flat_field(name)
        hint = get_type_hints(part)[part_field.name]
        specs.append((name, hint, dataclasses.field(default=part_field.default)))
        docs.append(f"    {name}: {attribute_docs(part).get(part_field.name, '')}")
    flags = dataclasses.make_dataclass("ModelFlags", specs, frozen=True)
    flags.__doc__ = "The model's arguments.\n\nAttributes:\n" + "\n".join(docs)
    return flags


RECIPE_HELP = (
    "a named set of defaults, applied before the options given: grounded (default: "
    "relational with a glimpse refiner and the relation module supervised by the rule, the "
    "most accurate on every hop count), refined (positions plus a glimpse refiner of the "
    "predicted positions), "
    "positions (keypoints with an MLP position head whose detached output the classifier "
    "also sees), relational (positions with a learned parser and pair-relation head), "
    "keypoints (coordinates, keypoint head, product fusion, auxiliary position loss) or "
    "baseline (the faithful clevr-iep CNN+LSTM, which does not learn in a CPU budget); "
    "docs/vqa_model.md"
)
"""The help of ``--recipe`` (:data:`vqa.training.config.RECIPES`)."""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane train-vqa``: one flag per key of ``vqa.training.config.TrainConfig``'s flat
    form (named after it, as in the run's ``config.json``: the training fields and the model's
    arguments, :func:`model_flags`), ``--recipe`` and the run's own options."""
    from vqa.training.config import RECIPES

    p = subparsers.add_parser(
        "train-vqa",
        help="train the CNN+LSTM VQA model on a dataset file",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--recipe", choices=tuple(RECIPES), help=RECIPE_HELP)
    p.add_argument(
        "--time-limit",
        type=positive_float,
        metavar="MINUTES",
        help="stop (evaluate, save) after this many minutes (--time-limit-s in seconds)",
    )
    add_config_flags(p)
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--force", action="store_true", help="replace an existing run in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def add_config_flags(parser: argparse.ArgumentParser) -> None:
    """Add the flags of the training fields and of the model's arguments, each in its group."""
    from curiosity.commands.config_args import add_config_arguments
    from vqa.commands.generate import parse_families
    from vqa.training.config import TrainConfig

    positive = {k: positive_int for k in POSITIVE}
    config = parser.add_argument_group(
        "configuration (vqa.training.config.TrainConfig; the defaults "
        "shown are the baseline's, before the recipe)"
    )
    add_config_arguments(
        config,
        TrainConfig,
        skip=("model",),
        types_={"families": parse_families, "time_limit_s": positive_float, **positive},
        help_={
            "data": "the dataset file (.h5, ane generate); required unless --resume",
            "out": "the run folder, e.g. data/checkpoints/NAME (required)",
        },
    )
    model = parser.add_argument_group(
        "the model (vqa.model.config.ModelConfig's parts; the defaults shown are the baseline's, "
        "before the recipe)"
    )
    add_config_arguments(
        model,
        model_flags(),
        aliases=MODEL_ALIASES,
        types_={"position_hidden": _dims, "fc_dims": _dims, **positive},
    )


def run(args: argparse.Namespace) -> int:
    """Train and print the summary."""
    import json
    import logging
    from pathlib import Path

    from curiosity.commands.config_args import config_kwargs
    from curiosity.errors import CommandError
    from vqa.training.config import DEFAULT_RECIPE, TrainConfig
    from vqa.training.rundir import CONFIG
    from vqa.training.train import train

    given = {**config_kwargs(TrainConfig, args), **config_kwargs(model_flags(), args)}
    check_device(given.get("device"))
    if "out" not in given:
        raise CommandError("--out is required")
    if args.time_limit is not None:
        given["time_limit_s"] = args.time_limit * 60.0
    if args.resume and args.force:
        raise CommandError("--resume and --force exclude each other")
    if args.resume:
        if args.recipe is not None:
            raise CommandError("--recipe applies to a new run, not to --resume")
        stored_path = Path(args.out) / CONFIG
        if not stored_path.exists():
            raise CommandError(f"cannot resume: {stored_path} does not exist")
        stored = json.loads(stored_path.read_text())
        stored.pop("time_limit_s", None)
        config = TrainConfig.from_dict({**stored, **given})
    else:
        if "data" not in given:
            raise CommandError("--data is required (except with --resume)")
        preset = TrainConfig(data=given["data"], out=given["out"]).with_recipe(
            args.recipe or DEFAULT_RECIPE
        )
        config = preset.replace(**given)  # the options given win over the recipe
    summary = train(
        config, resume=args.resume, force=args.force, show_progress=not args.no_progress
    )
    logging.getLogger("ane.train-vqa").info(
        "%s: best validation accuracy %.4f (epoch %d, step %d); stopped by %s after %d steps, "
        "%.0f s of training (%.0f rows/s, %.1f frames/s)",
        summary["run"],
        summary["best_val_acc"],
        summary["best_epoch"],
        summary["best_step"],
        summary["stop_reason"],
        summary["steps"],
        summary["train_time_s"],
        summary["train_rows_per_s"],
        summary["train_frames_per_s"],
    )
    return 0
