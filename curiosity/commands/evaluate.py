"""``ane evaluate``: success rate and return of a run's saved policy on fresh seeds.

With ``--video FILE.gif`` it records episodes instead: each frame is the scene after a push with
the goal, the step, the return, and the questions Ask & Explore asks with their answers before
and after the push (flips in red).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from curiosity.commands.args import positive_int


@dataclass(frozen=True, kw_only=True)
class EvaluateOptions:
    """What ``ane evaluate`` evaluates or records (its flags).

    Attributes:
        run_dir: A run directory written by ane train.
        episodes: Episodes evaluated.
        seed: Seed of the evaluation envs (none: the run's seed + 10000).
        deterministic: Argmax actions.
        video: Record episodes as an animated GIF instead of evaluating.
        video_episodes: Episodes in the video.
        video_size: Display resolution of the scene in the video.
    """

    run_dir: str
    episodes: int = 20
    seed: int | None = None
    deterministic: bool = False
    video: str | None = None
    video_episodes: int = 2
    video_size: int = 256


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane evaluate``: one flag per field of ``EvaluateOptions``."""
    from curiosity.commands.config_args import add_config_arguments

    p = subparsers.add_parser("evaluate", help="evaluate a trained policy", description=__doc__)
    add_config_arguments(
        p,
        EvaluateOptions,
        types_={"video_episodes": positive_int, "video_size": positive_int},
        metavars={"video": "FILE.gif"},
        positional=("run_dir",),
        switches=("deterministic",),
        accept_none=False,
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Evaluate, print JSON, write eval.json into the run directory."""
    import json

    from curiosity.commands.config_args import config_kwargs
    from curiosity.errors import CommandError
    from curiosity.training.evaluate import evaluate

    options = EvaluateOptions(**config_kwargs(EvaluateOptions, args))
    if options.video is not None:
        from curiosity.training.video import record_video

        result = record_video(
            options.run_dir,
            options.video,
            episodes=options.video_episodes,
            seed=options.seed,
            deterministic=options.deterministic,
            size=options.video_size,
        )
        print(json.dumps(result, indent=2))
        return 0
    if options.episodes <= 0:
        raise CommandError(f"--episodes must be positive, got {options.episodes}")
    result = evaluate(options.run_dir, options.episodes, options.seed, options.deterministic)
    print(json.dumps(result, indent=2))
    return 0
