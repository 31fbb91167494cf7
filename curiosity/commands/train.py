"""``ane train``: PPO with Ask & Explore (ground-truth or learned answers), ICM, RND or no bonus.

Every run directory holds the resolved config, metrics (CSV + TensorBoard), the policy, the
curiosity module and question schedule, and a checkpoint that ``--resume`` continues exactly.
Ctrl-C saves the policy and exits; the run resumes from its last checkpoint.
"""

from __future__ import annotations

import argparse

from curiosity.commands.args import positive_int


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane train``."""
    p = subparsers.add_parser("train", help="train an agent (PPO + AnE / ICM / RND)",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    p.add_argument("--task", choices=("goal", "ordering", "none"), default="goal")
    p.add_argument("--goal", help="goal text of the goal task (default: the paper's)")
    p.add_argument("--goal-family", help="sample a goal per episode from this family instead")
    p.add_argument(
        "--rung",
        choices=("full", "r1", "r3", "r10"),
        default="full",
        help="ordering task: rung of the sparsity ladder (full: the headline rule; "
        "r1, r3, r10: looser, ~1%%, 3%%, 10%% random-policy success)",
    )
    p.add_argument("--method", choices=("ppo", "ane", "ane-icm", "icm", "rnd"), default="ane")
    p.add_argument(
        "--answers",
        default="oracle",
        help="oracle (default), vqa (the VQA model answers) or vqa-positions (the "
        "exact executor on the VQA model's predicted positions)",
    )
    p.add_argument(
        "--vqa", dest="vqa_checkpoint", help="VQA checkpoint for --answers vqa or vqa-positions"
    )
    p.add_argument("--hops", type=int, choices=(1, 2, 3), default=1, help="question hops")
    p.add_argument("--questions-per-step", type=positive_int, default=1, help="n (default 1)")
    p.add_argument("--pool-size", type=positive_int, default=256, help="M (default 256)")
    p.add_argument("--alpha", type=float, default=0.9, help="retirement threshold (0.9)")
    p.add_argument(
        "--retire-rate",
        choices=("rollouts", "asked"),
        default="rollouts",
        help="rollouts (Algorithm 1) or asked (flips per time asked; a deviation)",
    )
    p.add_argument(
        "--pool-dedup",
        choices=("program", "answers"),
        default="program",
        help="S holds distinct programs (the paper) or distinct answer functions (a deviation)",
    )
    p.add_argument("--bonus", type=float, help="reward per flip (ane 1, ane-icm 10)")
    p.add_argument("--int-coef", type=float, default=1.0, help="intrinsic weight (1)")
    p.add_argument("--no-int-norm", action="store_true", help="do not normalise intrinsic reward")
    p.add_argument("--intrinsic-only", action="store_true", help="pure exploration")
    p.add_argument("--obs", choices=("pixels", "state"), default="pixels")
    p.add_argument(
        "--multisamples",
        type=int,
        default=4,
        help="MSAA samples of rendered frames (4, as the VQA datasets; 0 is ~3x "
        "faster on a CPU renderer but gives other images)",
    )
    p.add_argument("--max-episode-steps", type=positive_int, default=100)
    p.add_argument(
        "--steps",
        type=positive_int,
        help="environment steps (default 100000; with --resume: the run's own)",
    )
    p.add_argument("--envs", type=positive_int, default=8, help="parallel envs (8)")
    p.add_argument(
        "--vec-env",
        choices=("batched", "dummy", "subproc"),
        default="batched",
        help="batched (default: all envs stepped together by one worker process per "
        "core), or SB3's DummyVecEnv / SubprocVecEnv reference paths (same results)",
    )
    p.add_argument(
        "--workers",
        type=int,
        help="worker processes of the batched vec env besides the training process, "
        "which steps a share itself (default: one per further core; 0: none)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-steps", type=positive_int, default=128, help="rollout length (128)")
    p.add_argument("--n-epochs", type=positive_int, help="PPO epochs (3; RND 4)")
    p.add_argument("--batch-size", type=positive_int, help="minibatch (n_steps*envs/8)")
    p.add_argument("--lr", type=float, default=1e-4, help="learning rate (1e-4)")
    p.add_argument(
        "--gae",
        choices=("episodic", "non-episodic"),
        default="episodic",
        help="episodic (default: returns stop at episode ends) or non-episodic "
        "(the authors' code: dones ignored)",
    )
    p.add_argument("--hidden", type=positive_int, default=512, help="policy/value head width")
    p.add_argument("--threads", type=positive_int, help="torch threads (all cores)")
    p.add_argument(
        "--device",
        default="cpu",
        help="cpu (default), cuda or auto: where the policy, the ICM/RND module and a "
        "learned answerer run",
    )
    p.add_argument("--checkpoint-every", type=positive_int, default=10, help="rollouts (10)")
    p.add_argument("--run-dir", required=True, help="e.g. data/runs/NAME")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir")
    p.add_argument("--force", action="store_true", help="overwrite an existing --run-dir")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def config_from_args(args: argparse.Namespace) -> object:
    """The TrainConfig the arguments describe."""
    from curiosity.training.config import PAPER_GOAL, TrainConfig

    goal = args.goal if args.goal is not None else (None if args.goal_family else PAPER_GOAL)
    return TrainConfig(
        task=args.task, goal=goal if args.task == "goal" else None,
        goal_family=args.goal_family or "one_hop", rung=args.rung, method=args.method,
        answers=args.answers,
        vqa_checkpoint=args.vqa_checkpoint, hops=args.hops,
        questions_per_step=args.questions_per_step, pool_size=args.pool_size,
        alpha=args.alpha, retire_rate=args.retire_rate, pool_dedup=args.pool_dedup,
        bonus=args.bonus,
        int_coef=args.int_coef, normalize_intrinsic=not args.no_int_norm,
        intrinsic_only=args.intrinsic_only, obs=args.obs, multisamples=args.multisamples,
        max_episode_steps=args.max_episode_steps, steps=args.steps or 100_000, envs=args.envs,
        vec_env=args.vec_env, workers=args.workers, seed=args.seed, n_steps=args.n_steps,
        n_epochs=args.n_epochs,
        batch_size=args.batch_size, learning_rate=args.lr, gae=args.gae, hidden=args.hidden,
        threads=args.threads, device=args.device, checkpoint_every=args.checkpoint_every,
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Train and report where the run is."""
    import logging

    from curiosity.training.run import train

    config = config_from_args(args)
    if args.resume and args.steps is None:  # continue to the run's own length
        from dataclasses import replace
        from pathlib import Path

        from curiosity.training import rundir

        stored = Path(args.run_dir) / rundir.CONFIG
        if stored.is_file():
            try:
                config = replace(config, steps=int(rundir.read_json(stored)["steps"]))
            except (ValueError, KeyError, TypeError) as error:
                raise ValueError(f"{stored} is not a readable run config: {error}") from None
    status = train(config, args.run_dir, resume=args.resume, force=args.force,
                   progress=not args.no_progress)  # fmt: skip
    logging.getLogger("ane.train").info(
        "run %s: %s at %d steps (%.0f s)",
        args.run_dir,
        status["state"],
        status["timesteps"],
        status["wall_s"],
    )
    return 0
