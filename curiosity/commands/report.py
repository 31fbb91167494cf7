"""``ane report``: learning curves and summary tables of a sweep directory (``ane sweep``).

Groups the runs by configuration (every field but the seed), plots success rate and extrinsic
return against steps (mean over seeds with a bootstrap 95% band) and tabulates the final success
rate, the area under the success curve, the steps to the first success and the final return:
interquartile mean over seeds (rliable's 25% trimmed mean, the fractional-weight IQM beside it)
with a stratified bootstrap 95% interval, with the per-seed values and which seeds a table holds
(selection 0-4, held-out 5 and up, or pooled), and draws performance profiles of the final
success. Sweeps with learned answers also get answer accuracy, flip precision/recall and their
intrinsic reward against oracle answers. Missing, unfinished or corrupt runs are listed and left
out. With ``--headline PNG``, a folder of results directories (docs/results) also gets the
headline figure (final success per seed on the full rule and r1 at 10^6 steps).
"""

from __future__ import annotations

import argparse

from curiosity.commands.args import positive_int


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane report``."""
    p = subparsers.add_parser(
        "report",
        help="curves, IQM tables and profiles of sweep or results directories",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "sweep_dir",
        metavar="DIR",
        nargs="+",
        help="a sweep directory written by ane sweep, a results directory (runs.csv "
        "+ curves.csv, e.g. docs/results/sparsity), or a folder of results "
        "directories (docs/results: every study's report); several sweep or results "
        "directories make one report of all their runs (with --out)",
    )
    p.add_argument("--out", help="report directory (default DIR/report)")
    p.add_argument(
        "--last", type=positive_int, default=10, help="rollouts averaged into the final scores (10)"
    )
    p.add_argument(
        "--resamples", type=positive_int, default=2000, help="bootstrap resamples (2000)"
    )
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (0)")
    p.add_argument(
        "--export",
        metavar="RESULTS_DIR",
        help="also write the sweep's runs.csv, curves.csv and study.json here",
    )
    p.add_argument(
        "--reference",
        metavar="CSV",
        help="ane reference's CSV to draw into the curves (default: reference.csv "
        "in or beside DIR)",
    )
    p.add_argument(
        "--improvement",
        metavar="FIELD=VALUE",
        help="probability of improvement of this value over the field's other values "
        "(default: the study's own comparison, method=ane for most; e.g. gae=non-episodic); "
        "several fields at once compare that combination with every other one, e.g. "
        "method=ane,questions_per_step=8 over every other method and n",
    )
    p.add_argument(
        "--blocks",
        type=positive_int,
        metavar="STEPS",
        help="also give each run's success rate per block of STEPS steps (blocks.csv and a "
        "table in summary.md); default: the study's own (100000 for sparsity and "
        "sparsity-long, none for the others)",
    )
    p.add_argument(
        "--headline",
        metavar="PNG",
        help="with a folder of results directories (docs/results): also draw the headline "
        "figure, the final success of every method on the full ordering rule and on r1 at "
        "10^6 steps (sparsity-long), one dot per seed, with the random policy and the greedy "
        "planner, to PNG (docs/figures/headline.png), and print its numbers",
    )
    p.add_argument(
        "--include-unfinished",
        action="store_true",
        help="also use runs that have not finished (partial curves)",
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Write the report; print its summary (Markdown) and list left-out runs on stderr."""
    import sys
    from pathlib import Path

    from curiosity.errors import CommandError
    from curiosity.experiments import results
    from curiosity.experiments.naming import parse_improvement

    compare = parse_improvement(args.improvement) if args.improvement else None
    from curiosity.experiments.report import make_report

    root = Path(args.sweep_dir[0])
    studies = []
    single = len(args.sweep_dir) == 1
    if (
        single
        and root.is_dir()
        and not (root / "sweep.json").exists()
        and not results.is_results_dir(root)
    ):
        studies = sorted(p for p in root.iterdir() if results.is_results_dir(p))
    if args.headline and not studies:
        raise CommandError("--headline takes a folder of results directories (docs/results)")
    if studies:  # every study of a results folder, each into its own report/
        if args.out or args.export:
            raise CommandError("--out and --export take one sweep or results directory")
        for study in studies:
            result = make_report(
                study,
                last=args.last,
                resamples=args.resamples,
                seed=args.seed,
                reference=args.reference,
                improvement_of=compare,
                blocks=args.blocks,
            )
            print(result["markdown"])
        if args.headline:
            from curiosity.experiments.headline import (
                headline_data,
                headline_markdown,
                plot_headline,
            )

            data = headline_data(root, resamples=args.resamples, seed=args.seed)
            plot_headline(data, args.headline)
            print(headline_markdown(data))
        return 0
    dirs = args.sweep_dir if len(args.sweep_dir) > 1 else args.sweep_dir[0]
    result = make_report(
        dirs,
        args.out,
        last=args.last,
        resamples=args.resamples,
        seed=args.seed,
        include_unfinished=args.include_unfinished,
        export=args.export,
        reference=args.reference,
        improvement_of=compare,
        blocks=args.blocks,
    )
    print(result["markdown"])
    for problem in result["problems"]:
        print(f"ane report: warning: {problem['run']}: {problem['problem']}", file=sys.stderr)
    return 0
