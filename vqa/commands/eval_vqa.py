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
    """Register ``ane eval-vqa``."""
    from vqa.commands.generate import parse_families

    p = subparsers.add_parser(
        "eval-vqa",
        help="evaluate a VQA checkpoint on a dataset split",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("checkpoint", help="best.pt (or its run folder)")
    p.add_argument("--data", required=True, help="the dataset file (.h5)")
    p.add_argument(
        "--split",
        default="test",
        choices=("train", "val", "test", "all"),
        help="which split (default test)",
    )
    p.add_argument("--families", type=parse_families, help="only these families (e.g. 1,2)")
    p.add_argument(
        "--executor",
        choices=("model", "positions"),
        default="model",
        help="model (default: the network answers) or positions (the exact question "
        "executor on the positions the model's position head predicts)",
    )
    p.add_argument("--out", metavar="PREFIX", help="output prefix (default: beside the checkpoint)")
    p.add_argument("--batch-frames", type=positive_int, default=256, help="frames per batch (256)")
    p.add_argument("--threads", type=int, help="torch threads (default: torch's own)")
    p.add_argument("--device", default="cpu", help="cpu (default) or cuda")
    p.add_argument("--json", action="store_true", help="print the JSON report, not the table")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Evaluate, write the report files, print the table."""
    import json
    import sys
    from pathlib import Path

    check_device(args.device)
    from vqa.evaluation.evaluate import evaluate, write_report
    from vqa.evaluation.report import format_report
    from vqa.training.rundir import evaluation_prefix

    report = evaluate(
        args.checkpoint,
        args.data,
        split=args.split,
        families=args.families,
        batch_frames=args.batch_frames,
        device=args.device,
        threads=args.threads,
        show_progress=not args.no_progress,
        executor=args.executor,
    )
    if args.out:
        prefix = Path(args.out)
    else:
        prefix = evaluation_prefix(args.checkpoint, args.data, args.split, args.executor)
    paths = write_report(report, prefix)
    print(json.dumps(report, indent=2) if args.json else format_report(report), end="")
    print("wrote " + ", ".join(str(p) for p in paths), file=sys.stderr)
    return 0
