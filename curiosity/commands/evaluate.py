"""``ane evaluate``: success rate and return of a run's saved policy on fresh seeds."""

from __future__ import annotations

import argparse


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane evaluate``."""
    p = subparsers.add_parser("evaluate", help="evaluate a trained policy", description=__doc__)
    p.add_argument("run_dir", help="a run directory written by ane train")
    p.add_argument("--episodes", type=int, default=20, help="episodes (default 20)")
    p.add_argument("--seed", type=int, help="seed (default: the run's seed + 10000)")
    p.add_argument("--deterministic", action="store_true", help="argmax actions")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Evaluate, print JSON, write eval.json into the run directory."""
    import json

    from curiosity.training.evaluate import evaluate

    if args.episodes <= 0:
        raise ValueError(f"--episodes must be positive, got {args.episodes}")
    print(json.dumps(evaluate(args.run_dir, args.episodes, args.seed, args.deterministic), indent=2))
    return 0
