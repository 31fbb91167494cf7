"""``ane demo``: the whole pipeline on a small default: dataset, VQA model, three agents (Ask &
Explore with ground-truth answers, with learned answers, plain PPO), evaluation and a report.
About 10-15 minutes on a 2-core CPU; ``--quick`` runs it at toy size in seconds."""

from __future__ import annotations

import argparse


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane demo``."""
    p = subparsers.add_parser("demo", help="run the end-to-end demo", description=__doc__)
    p.add_argument("--out", default="data/demo", help="output folder (default data/demo)")
    p.add_argument("--quick", action="store_true", help="toy sizes: every stage in seconds")
    p.add_argument("--seed", type=int, default=0, help="the one seed")
    p.add_argument("--force", action="store_true", help="replace an existing output folder")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the demo and say where the report is."""
    import dataclasses
    import logging

    from vqa.demo import QUICK, DemoConfig, run_demo

    base = QUICK if args.quick else DemoConfig()
    config = dataclasses.replace(base, out=args.out, seed=args.seed)
    report = run_demo(config, force=args.force or args.quick)
    logging.getLogger("ane.demo").info("demo finished; report: %s", report)
    print(f"report: {report}")
    return 0
