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

Studies share configurations (Ask & Explore with one-hop questions, one per step and
ground-truth answers is a run of the sparsity, complexity, density and vqa studies): with
--borrow docs/results/sparsity, a run that another study's results hold finished with the same
configuration, seed and steps is kept from there instead of trained again.
"""

from __future__ import annotations

import argparse

from curiosity.commands.args import positive_int


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane sweep``."""
    import textwrap

    from curiosity.experiments.presets import PRESETS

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
    p.add_argument(
        "study",
        metavar="PRESET|GRID.json",
        help=f"a preset ({', '.join(PRESETS)}) or a grid file",
    )
    p.add_argument(
        "--seeds",
        default="3",
        help="a count (3: seeds 0-2), a list (0,1,2) or a range (0-4); default 3",
    )
    p.add_argument(
        "--steps",
        type=positive_int,
        help="environment steps of every run (default: the grid's base, else ane train's 100000)",
    )
    p.add_argument("--out", required=True, help="the sweep directory, e.g. data/sweeps/sparsity")
    p.add_argument(
        "--jobs",
        type=positive_int,
        help="runs in parallel (local: default 1; with "
        "--ray local: the local Ray's CPUs, default all)",
    )
    p.add_argument(
        "--ray",
        metavar="auto|ADDRESS|local",
        help="run as Ray tasks: auto (this node's cluster), HOST:6379 / "
        "ray://HOST:10001, or local (start one here)",
    )
    p.add_argument(
        "--obs",
        choices=("state", "pixels"),
        help="observations of every run (default: the study's base, else pixels)",
    )
    p.add_argument("--envs", type=positive_int, help="parallel envs per run (default 8)")
    p.add_argument("--vqa", metavar="CKPT", help="VQA checkpoint for runs with learned answers")
    p.add_argument(
        "--results",
        metavar="RESULTS_DIR",
        help="a results directory of this "
        "study (ane report --export, e.g. docs/results/sparsity): runs it holds "
        "finished with the same config are kept, not trained again",
    )
    p.add_argument(
        "--borrow",
        action="append",
        metavar="RESULTS_DIR",
        help="another study's "
        "results directory (repeatable; e.g. docs/results/sparsity): runs it holds "
        "finished with a planned run's configuration, seed and steps are kept from "
        "there, under this study's names, not trained again",
    )
    p.add_argument(
        "--only",
        action="append",
        metavar="FIELD=VALUE[,VALUE]",
        help="train only "
        "the runs with these values (repeatable, all must hold; e.g. rung=full,r1): "
        "the rest are left for another sitting",
    )
    p.add_argument("--dry-run", action="store_true", help="print the plan, run nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Plan and run the sweep; exit 1 when a run did not finish."""
    from curiosity.experiments.naming import parse_only
    from curiosity.experiments.presets import resolve_study
    from curiosity.experiments.sweep import parse_seeds, run_sweep

    study = resolve_study(args.study)
    summary = run_sweep(
        study,
        parse_seeds(args.seeds),
        args.out,
        steps=args.steps,
        obs=args.obs,
        envs=args.envs,
        vqa=args.vqa,
        jobs=args.jobs,
        ray=args.ray,
        dry_run=args.dry_run,
        progress=not args.no_progress,
        results=args.results,
        only=parse_only(args.only),
        borrow=args.borrow,
    )
    if args.dry_run:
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
