"""``ane eval-vqa``: evaluate a VQA checkpoint on one split of a dataset file.

Reports accuracy overall and per family / hops / relation / colour pair against the
majority-answer baseline, the yes/no confusion table, flip detection (precision, recall and F1
of "the answer changed" on the file's consecutive-frame transitions) and how many errors sit
near the relation thresholds. Writes PREFIX.json, PREFIX.txt (the table, also printed) and
PREFIX.png; PREFIX defaults to eval-<dataset>-<split> beside the checkpoint (with
-positions appended for --executor positions).
"""

from __future__ import annotations

import argparse

from curiosity.commands.args import check_device, positive_int


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane eval-vqa``: the checkpoint, the file and the output prefix, and one flag
    per field of :class:`vqa.evaluation.config.EvaluationConfig`."""
    from curiosity.commands.config_args import add_config_arguments
    from vqa.commands.generate import parse_families
    from vqa.evaluation.config import EvaluationConfig

    p = subparsers.add_parser(
        "eval-vqa",
        help="evaluate a VQA checkpoint on a dataset split",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("checkpoint", help="best.pt (or its run folder)")
    p.add_argument("--data", required=True, help="the dataset file (.h5)")
    p.add_argument("--out", metavar="PREFIX", help="output prefix (default: beside the checkpoint)")
    evaluation = p.add_argument_group("evaluation (vqa.evaluation.config.EvaluationConfig)")
    add_config_arguments(
        evaluation,
        EvaluationConfig,
        types_={"families": parse_families, "batch_frames": positive_int, "threads": positive_int},
    )
    p.add_argument("--json", action="store_true", help="print the JSON report, not the table")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Evaluate, write the report files, print the table."""
    import json
    import sys
    from pathlib import Path

    from curiosity.commands.config_args import config_kwargs
    from vqa.evaluation.config import EvaluationConfig

    config = EvaluationConfig(**config_kwargs(EvaluationConfig, args))
    check_device(config.device)
    from vqa.evaluation.evaluate import evaluate, write_report
    from vqa.evaluation.report import format_report
    from vqa.training.rundir import evaluation_prefix

    report = evaluate(
        args.checkpoint,
        args.data,
        split=config.split,
        families=config.families,
        batch_frames=config.batch_frames,
        device=config.device,
        threads=config.threads,
        show_progress=not args.no_progress,
        executor=config.executor,
    )
    if args.out:
        prefix = Path(args.out)
    else:
        prefix = evaluation_prefix(args.checkpoint, args.data, config.split, config.executor)
    paths = write_report(report, prefix)
    print(json.dumps(report, indent=2) if args.json else format_report(report), end="")
    print("wrote " + ", ".join(str(p) for p in paths), file=sys.stderr)
    return 0
