"""``ane sweep``: train a study (a paper preset or a JSON grid) over seeds, resumably.

The presets (listed below) are the paper's studies; each sets its observations and steps in its
base (state observations, 3 x 10^5 steps for the paper's studies). A grid file is {"base":
{...}, "grid": {field: [values]}} (or a list of such grids) over the fields of ane train's
configuration.

Runs go to OUT/FIELD=VALUE,.../seed=S. Rerunning the same command skips finished runs, resumes
interrupted ones from their checkpoint and retrains broken ones; OUT/sweep.json records the
state of every run. Runs execute in fresh local processes (--jobs) or as Ray tasks (--ray).

A study longer than one sitting goes on in a later clone from its committed results: export
what finished (ane report OUT --export docs/results/STUDY), commit it, and in the next clone
run the same sweep with --results docs/results/STUDY: runs held there are kept, the rest are
trained, and the next export holds them all.

Runs train seed by seed, so a sitting cut short leaves every configuration with the same
seeds; --order config trains every seed of one configuration before the next, so whole
configurations (and the comparisons that need them) finish first.

Studies share configurations (Ask & Explore with one-hop questions, one per step and
ground-truth answers is a run of the sparsity, complexity, density and vqa studies): with
--borrow docs/results/sparsity, a run that another study's results hold finished with the same
configuration, seed and steps is kept from there instead of trained again.
"""

from __future__ import annotations

import argparse

from curiosity.commands.args import positive_int


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane sweep``: one flag per field of ``SweepOptions``."""
    import textwrap

    from curiosity.commands.config_args import add_config_arguments
    from curiosity.experiments.presets import PRESETS
    from curiosity.experiments.sweep import SweepOptions

    listing = "\n".join(
        textwrap.fill(
            f"{name}: {study.description}", 96, initial_indent="  ", subsequent_indent="      "
        )
        for name, study in PRESETS.items()
    )
    p = subparsers.add_parser(
        "sweep",
        help="train a study over seeds (local processes or Ray)",
        description=__doc__,
        epilog=f"presets:\n{listing}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_arguments(
        p,
        SweepOptions,
        types_={name: positive_int for name in ("steps", "jobs", "envs")},
        help_={"study": f"a preset ({', '.join(PRESETS)}) or a grid file"},
        metavars={
            "study": "PRESET|GRID.json",
            "ray": "auto|ADDRESS|local",
            "vqa": "CKPT",
            "results": "RESULTS_DIR",
            "borrow": "RESULTS_DIR",
            "only": "FIELD=VALUE[,VALUE]",
        },
        positional=("study",),
        required=("out",),
        repeatable=("borrow", "only"),
        switches=("dry_run", "progress"),
        accept_none=False,
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Plan and run the sweep; exit 1 when a run did not finish."""
    from curiosity.commands.config_args import config_kwargs
    from curiosity.experiments.sweep import SweepOptions, run_sweep

    options = SweepOptions(**config_kwargs(SweepOptions, args))
    summary = run_sweep(options)
    if options.dry_run:
        width = max(len(a) for a in summary["plan"].values())
        for name, action in summary["plan"].items():
            print(f"{action:<{width}}  {name}")
        return 0
    counts = summary["counts"]
    print(f"{summary['out']}: " + ", ".join(f"{n} {s}" for s, n in counts.items()))
    failed = {n: r for n, r in summary["results"].items() if r["state"] != "finished"}
    for name, result in failed.items():
        print(f"  {result['state']}: {name}: {result.get('error') or ''}")
    if failed:
        print("rerun the same command to resume or retry them")
    return 1 if failed else 0
