"""``ane evaluate``: success rate and return of a run's saved policy on fresh seeds.

With ``--video FILE.gif`` it records episodes instead: each frame is the scene after a push with
the goal, the step, the return, and the questions Ask & Explore asks with their answers before
and after the push (flips in red).
"""

from __future__ import annotations

import argparse

from curiosity.commands.args import positive_int


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane evaluate``."""
    p = subparsers.add_parser("evaluate", help="evaluate a trained policy", description=__doc__)
    p.add_argument("run_dir", help="a run directory written by ane train")
    p.add_argument("--episodes", type=int, default=20, help="episodes (default 20)")
    p.add_argument("--seed", type=int, help="seed (default: the run's seed + 10000)")
    p.add_argument("--deterministic", action="store_true", help="argmax actions")
    p.add_argument(
        "--video",
        metavar="FILE.gif",
        help="record episodes as an animated GIF instead of evaluating",
    )
    p.add_argument(
        "--video-episodes", type=positive_int, default=2, help="episodes in the video (2)"
    )
    p.add_argument(
        "--video-size",
        type=positive_int,
        default=256,
        help="display resolution of the scene in the video (256)",
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Evaluate, print JSON, write eval.json into the run directory."""
    import json

    from curiosity.errors import CommandError
    from curiosity.training.evaluate import evaluate

    if args.video is not None:
        from curiosity.training.video import record_video

        result = record_video(
            args.run_dir,
            args.video,
            episodes=args.video_episodes,
            seed=args.seed,
            deterministic=args.deterministic,
            size=args.video_size,
        )
        print(json.dumps(result, indent=2))
        return 0
    if args.episodes <= 0:
        raise CommandError(f"--episodes must be positive, got {args.episodes}")
    result = evaluate(args.run_dir, args.episodes, args.seed, args.deterministic)
    print(json.dumps(result, indent=2))
    return 0
