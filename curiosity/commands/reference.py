"""``ane reference``: the floor and the ceiling of every study's curves.

Plays a random policy and a one-step look-ahead greedy planner (which tries every push on a copy
of the state) on the dense goal task and on every rung of the ordering ladder, with the studies'
time limit and start states, and writes their success per episode with a 95% Wilson interval.
The random policy's rate is how sparse a rung is. ``ane report`` draws the rows into the curves
of a study when the CSV is beside its results.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from curiosity.commands.args import positive_int
from curiosity.training.config import RUNGS
from curiosity.world import EPISODE_STEPS

if TYPE_CHECKING:
    from pathlib import Path

SETTINGS = ",".join(
    ["goal", *(f"ordering/{r}" for r in reversed(RUNGS) if r != "full"), "ordering"]
)
"""The default settings: the goal task and every rung of the ordering ladder, sparsest last."""


@dataclass(frozen=True, kw_only=True)
class ReferenceOptions:
    """What ``ane reference`` plays and where it writes (its flags).

    Attributes:
        settings: Tasks and rungs, comma-separated (the goal task and every ordering rung).
        policies: Random and/or greedy.
        random_episodes: Episodes of the random policy per setting.
        greedy_episodes: Episodes of the greedy planner per setting.
        max_episode_steps: The time limit of an episode.
        seed: Episode i resets with seed + i.
        jobs: Worker processes.
        out: The CSV.
        progress: Show a progress bar (--no-progress: no progress bar).
    """

    settings: str = SETTINGS
    policies: str = "random,greedy"
    random_episodes: int = 2000
    greedy_episodes: int = 200
    max_episode_steps: int = EPISODE_STEPS
    seed: int = 0
    jobs: int = 1
    out: str = "data/reference.csv"
    progress: bool = True


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane reference``: one flag per field of ``ReferenceOptions``."""
    from curiosity.commands.config_args import add_config_arguments

    p = subparsers.add_parser(
        "reference",
        help="random-policy and greedy-planner success rates",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    positive = ("random_episodes", "greedy_episodes", "max_episode_steps", "jobs")
    add_config_arguments(
        p,
        ReferenceOptions,
        types_={name: positive_int for name in positive},
        switches=("progress",),
        accept_none=False,
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Evaluate, write the CSV atomically, print a Markdown table."""
    from pathlib import Path

    from tqdm import tqdm

    from curiosity.commands.config_args import config_kwargs
    from curiosity.errors import CommandError
    from curiosity.experiments.reference import POLICIES, evaluate_references, parse_settings

    options = ReferenceOptions(**config_kwargs(ReferenceOptions, args))
    settings = parse_settings(options.settings)
    policies = [p.strip() for p in options.policies.split(",") if p.strip()]
    bad = [p for p in policies if p not in POLICIES]
    if bad or not policies:
        raise CommandError(f"--policies: expected random and/or greedy, got {options.policies!r}")
    out = Path(options.out)
    if not out.parent.is_dir():
        raise CommandError(f"--out: directory {out.parent} does not exist")
    counts = {"random": options.random_episodes, "greedy": options.greedy_episodes}
    total = len(settings) * sum(counts[p] for p in policies)
    with tqdm(total=total, unit="episode", disable=not options.progress, dynamic_ncols=True) as bar:
        rows = evaluate_references(
            settings,
            policies=policies,
            episodes=counts,
            seed=options.seed,
            max_episode_steps=options.max_episode_steps,
            jobs=options.jobs,
            on_progress=bar.update,
        )
    _write_csv(out, rows)
    _print_table(rows)
    print(f"written {out}")
    return 0


def _write_csv(out: Path, rows: list[dict[str, Any]]) -> None:
    import csv

    from curiosity.experiments.reference import REFERENCE_FIELDS
    from curiosity.io import atomic_output

    with atomic_output(out) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(REFERENCE_FIELDS))
        writer.writeheader()
        writer.writerows(rows)


def _print_table(rows: list[dict[str, Any]]) -> None:
    """The rows as a Markdown table on stdout."""
    import math

    print("| task | rung | policy | episodes | success per episode [95% CI] | median steps |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        steps = r["median_steps_to_success"]
        print(
            f"| {r['task']} | {r['rung']} | {r['policy']} | {r['episodes']} | "
            f"{r['success_rate']:.4f} [{r['ci_low']:.4f}, {r['ci_high']:.4f}] | "
            f"{'-' if math.isnan(steps) else f'{steps:g}'} |"
        )
