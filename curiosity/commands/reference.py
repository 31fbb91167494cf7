"""``ane reference``: the floor and the ceiling of every study's curves.

Plays a random policy and a one-step look-ahead greedy planner (which tries every push on a copy
of the state) on the dense goal task and on every rung of the ordering ladder, with the studies'
time limit and start states, and writes their success per episode with a 95% Wilson interval.
The random policy's rate is how sparse a rung is. ``ane report`` draws the rows into the curves
of a study when the CSV is beside its results.
"""

from __future__ import annotations

import argparse

from curiosity.commands.args import positive_int
from curiosity.world import EPISODE_STEPS


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane reference``."""
    p = subparsers.add_parser(
        "reference",
        help="random-policy and greedy-planner success rates",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--settings",
        default="goal,ordering/r10,ordering/r3,ordering/r1,ordering",
        help="tasks and rungs, comma-separated (default: the goal task and every ordering rung)",
    )
    p.add_argument("--policies", default="random,greedy", help="random and/or greedy")
    p.add_argument(
        "--random-episodes",
        type=positive_int,
        default=2000,
        help="episodes of the random policy per setting (2000)",
    )
    p.add_argument(
        "--greedy-episodes",
        type=positive_int,
        default=200,
        help="episodes of the greedy planner per setting (200)",
    )
    p.add_argument(
        "--max-episode-steps",
        type=positive_int,
        default=EPISODE_STEPS,
        help=f"the time limit of an episode ({EPISODE_STEPS})",
    )
    p.add_argument("--seed", type=int, default=0, help="episode i resets with seed + i (0)")
    p.add_argument("--jobs", type=positive_int, default=1, help="worker processes (1)")
    p.add_argument("--out", default="data/reference.csv", help="CSV (default data/reference.csv)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Evaluate, write the CSV atomically, print a Markdown table."""
    import csv
    import math
    from pathlib import Path

    from tqdm import tqdm

    from curiosity.errors import CommandError
    from curiosity.experiments.reference import (
        POLICIES,
        REFERENCE_FIELDS,
        evaluate_references,
        parse_settings,
    )
    from curiosity.io import atomic_output

    settings = parse_settings(args.settings)
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    bad = [p for p in policies if p not in POLICIES]
    if bad or not policies:
        raise CommandError(f"--policies: expected random and/or greedy, got {args.policies!r}")
    out = Path(args.out)
    if not out.parent.is_dir():
        raise CommandError(f"--out: directory {out.parent} does not exist")
    counts = {"random": args.random_episodes, "greedy": args.greedy_episodes}
    total = len(settings) * sum(counts[p] for p in policies)
    with tqdm(total=total, unit="episode", disable=args.no_progress, dynamic_ncols=True) as bar:
        rows = evaluate_references(
            settings,
            policies=policies,
            episodes=counts,
            seed=args.seed,
            max_episode_steps=args.max_episode_steps,
            jobs=args.jobs,
            on_progress=bar.update,
        )
    with atomic_output(out) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(REFERENCE_FIELDS))
        writer.writeheader()
        writer.writerows(rows)
    print("| task | rung | policy | episodes | success per episode [95% CI] | median steps |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        steps = r["median_steps_to_success"]
        print(
            f"| {r['task']} | {r['rung']} | {r['policy']} | {r['episodes']} | "
            f"{r['success_rate']:.4f} [{r['ci_low']:.4f}, {r['ci_high']:.4f}] | "
            f"{'-' if math.isnan(steps) else f'{steps:g}'} |"
        )
    print(f"written {out}")
    return 0
