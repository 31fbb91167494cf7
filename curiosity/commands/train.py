"""``ane train``: PPO with Ask & Explore (ground-truth or learned answers), ICM, RND or no bonus.

Every run directory holds the resolved config, metrics (CSV + TensorBoard), the policy, the
curiosity module and question schedule, and a checkpoint that ``--resume`` continues exactly.
Ctrl-C or SIGTERM (what Slurm, Ray, Kubernetes and ``timeout`` send to stop a job) saves a
checkpoint at the start of the next rollout, writes the policy and ``status.json``
("interrupted") and exits with 130 or 143; ``--resume`` continues from there exactly. The stop
takes at most ANE_STOP_GRACE_S seconds (default 20, below the usual 30 s before a scheduler's
SIGKILL); past that, or on a second signal, the run stops at once and resumes from its previous
checkpoint.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from curiosity.commands.args import positive_int

if TYPE_CHECKING:
    from curiosity.training.config import TrainConfig

POSITIVE = (
    "questions_per_step",
    "pool_size",
    "max_episode_steps",
    "steps",
    "envs",
    "n_steps",
    "n_epochs",
    "batch_size",
    "hidden",
    "threads",
    "checkpoint_every",
)
"""Fields whose flags take positive integers (a one-line argparse error otherwise)."""
ALIASES = {
    "learning_rate": ["--lr"],
    "vqa_checkpoint": ["--vqa"],
    "normalize_intrinsic": ["--int-norm"],
}
"""Older spellings of some flags, kept working (``--no-int-norm`` included)."""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane train``: one flag per field of ``TrainConfig`` (its attribute names, as
    in grid files and ``config.json``), plus the run directory's own options."""
    from curiosity.commands.config_args import add_config_arguments
    from curiosity.training.config import TrainConfig

    p = subparsers.add_parser(
        "train",
        help="train an agent (PPO + AnE / ICM / RND)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    config = p.add_argument_group("configuration (TrainConfig; with --resume, the run's own)")
    add_config_arguments(
        config,
        TrainConfig,
        aliases=ALIASES,
        types_={name: positive_int for name in POSITIVE},
        help_={
            "goal": "goal text of the goal task (default: the paper's; "
            "--goal-family alone samples one per episode)"
        },
    )
    p.add_argument("--run-dir", required=True, help="e.g. data/runs/NAME")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --run-dir (with "
        "--steps: train it longer; its steps can only be raised)",
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing --run-dir")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The TrainConfig the arguments describe (given fields over the defaults)."""
    from curiosity.commands.config_args import config_kwargs
    from curiosity.training.config import TrainConfig

    given = config_kwargs(TrainConfig, args)
    if "goal_family" in given and "goal" not in given:
        given["goal"] = None  # sample a goal of the family per episode
    if given.get("task", "goal") != "goal" and "goal" not in given:
        given["goal"] = None
    return TrainConfig(**given)


def run(args: argparse.Namespace) -> int:
    """Train and report where the run is."""
    import logging

    from curiosity.training.run import train

    config = config_from_args(args)
    if args.resume:
        from dataclasses import replace
        from pathlib import Path

        from curiosity.errors import CommandError
        from curiosity.training import rundir

        stored = Path(args.run_dir) / rundir.CONFIG
        if stored.is_file():
            try:
                steps = int(rundir.read_json(stored)["steps"])
            except (ValueError, KeyError, TypeError) as error:
                raise CommandError(f"{stored} is not a readable run config: {error}") from None
            if "steps" not in vars(args):  # continue to the run's own length
                config = replace(config, steps=steps)
            elif args.steps < steps:
                raise CommandError(
                    f"--steps {args.steps:,} is below the {steps:,} steps of the run "
                    f"in {args.run_dir}: --resume can only raise a run's steps"
                )
    status = train(
        config, args.run_dir, resume=args.resume, force=args.force, progress=not args.no_progress
    )
    logging.getLogger("ane.train").info(
        "run %s: %s at %d steps (%.0f s)",
        args.run_dir,
        status["state"],
        status["timesteps"],
        status["wall_s"],
    )
    return 0
