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
headline figure (final success per seed on the full rule, the confirm study's 15 seeds, and
on r1, sparsity-long's 5, at 10^6 steps).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

from curiosity.commands.args import positive_int

if TYPE_CHECKING:
    from pathlib import Path

    from curiosity.experiments.report import ReportOptions

POSITIVE: dict[str, Callable[[str], Any]] = {"last": positive_int, "resamples": positive_int}
"""Options whose flags take positive integers (a one-line argparse error otherwise)."""
FLAGS: dict[str, dict[str, object]] = {
    "export": {"metavar": "RESULTS_DIR", "type": str},
    "reference": {
        "metavar": "CSV",
        "type": str,
        "help": "ane reference's CSV to draw into the curves (default: reference.csv in or "
        "beside DIR)",
    },
    "improvement": {
        "metavar": "FIELD=VALUE",
        "type": str,
        "help": "probability of improvement of this value over the field's other values "
        "(default: the study's own comparison, method=ane for most; e.g. gae=non-episodic); "
        "several fields at once compare that combination with every other one, e.g. "
        "method=ane,questions_per_step=8 over every other method and n; several "
        "comparisons separated by ';' get a table each",
    },
    "blocks": {
        "metavar": "STEPS",
        "type": positive_int,
        "help": "also give each run's success rate per block of STEPS steps (blocks.csv and a "
        "table in summary.md); default: the study's own (100000 for sparsity and "
        "sparsity-long, none for the others)",
    },
    "include_unfinished": {"action": "store_true"},
}
"""How some of ``ReportOptions``' flags differ from the generated ones: their metavars, their
types as they were (an unset option is no flag, not ``none``), the help of the options whose
default is the study's own, and ``--include-unfinished`` without a ``--no-`` form."""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane report``: the directories, ``--out`` and ``--headline``, and one flag per
    field of ``ReportOptions``."""
    from curiosity.commands.config_args import add_config_arguments
    from curiosity.experiments.report import ReportOptions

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

    def add_options(skip: Iterable[str]) -> list[str]:  # ReportOptions' flags but ``skip``
        return add_config_arguments(
            p, ReportOptions, types_=POSITIVE, argparse_kwargs=FLAGS, skip=skip
        )

    first = add_options(["include_unfinished"])
    p.add_argument(
        "--headline",
        metavar="PNG",
        help="with a folder of results directories (docs/results): also draw the headline "
        "figure, the final success of every method on the full ordering rule (confirm, 15 "
        "seeds) and on r1 (sparsity-long, 5 seeds) at 10^6 steps, one dot per seed, with the "
        "random policy and the greedy planner, to PNG (docs/figures/headline.png), and print "
        "its numbers",
    )
    add_options(first)  # --include-unfinished after --headline, as before
    p.set_defaults(func=run)
    return p


def options_from_args(args: argparse.Namespace) -> ReportOptions:
    """The ReportOptions the arguments describe (given flags over the defaults; the
    ``--improvement`` text parsed).

    Raises:
        CommandError: An ``--improvement`` that is not ``FIELD=VALUE[,FIELD=VALUE...]`` (several
            separated by ``;``).
    """
    from curiosity.commands.config_args import config_kwargs
    from curiosity.experiments.naming import parse_improvements
    from curiosity.experiments.report import ReportOptions

    given = config_kwargs(ReportOptions, args)
    if "improvement" in given:
        given["improvement"] = parse_improvements(given["improvement"])
    return ReportOptions(**given)


def studies_of(dirs: list[str]) -> list[Path]:
    """The results directories of a folder of them (``docs/results``), given as the one
    directory; [] for anything else (a sweep, a results directory, several directories)."""
    from pathlib import Path

    from curiosity.experiments import results

    root = Path(dirs[0])
    if (
        len(dirs) == 1
        and root.is_dir()
        and not (root / "sweep.json").exists()
        and not results.is_results_dir(root)
    ):
        return sorted(p for p in root.iterdir() if results.is_results_dir(p))
    return []


def report_studies(
    root: Path, studies: list[Path], options: ReportOptions, headline: str | None
) -> None:
    """Every study of a results folder, each into its own ``report/``; with ``headline``, the
    headline figure too. Prints each summary (and the headline's numbers)."""
    from curiosity.experiments.report import make_report

    for study in studies:
        print(make_report(study, options=options)["markdown"])
    if headline:
        from curiosity.experiments.headline import headline_data, headline_markdown, plot_headline

        data = headline_data(root, resamples=options.resamples, seed=options.seed)
        plot_headline(data, headline)
        print(headline_markdown(data))


def run(args: argparse.Namespace) -> int:
    """Write the report; print its summary (Markdown) and list left-out runs on stderr."""
    import sys
    from pathlib import Path

    from curiosity.errors import CommandError
    from curiosity.experiments.report import make_report

    options = options_from_args(args)
    studies = studies_of(args.sweep_dir)
    if args.headline and not studies:
        raise CommandError("--headline takes a folder of results directories (docs/results)")
    if studies:
        if args.out or options.export:
            raise CommandError("--out and --export take one sweep or results directory")
        report_studies(Path(args.sweep_dir[0]), studies, options, args.headline)
        return 0
    dirs = args.sweep_dir if len(args.sweep_dir) > 1 else args.sweep_dir[0]
    result = make_report(dirs, args.out, options)
    print(result["markdown"])
    for problem in result["problems"]:
        print(f"ane report: warning: {problem['run']}: {problem['problem']}", file=sys.stderr)
    return 0
