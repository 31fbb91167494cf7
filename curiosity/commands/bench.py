"""``ane bench``: measure the environment and the question engine against their floors."""

from __future__ import annotations

import argparse

from curiosity.commands.args import positive_int


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane bench``."""
    parser = subparsers.add_parser(
        "bench",
        help="benchmark the env, question answering, datasets, VQA or training (prints JSON)",
        description=__doc__,
    )
    parser.add_argument("--steps", type=positive_int, default=500, help="steps timed (default 500)")
    parser.add_argument("--resets", type=positive_int, default=500, help="resets timed")
    parser.add_argument("--quick", action="store_true", help="a few seconds, rougher figures")
    parser.add_argument("--seed", type=int, default=0, help="seed of env and scenes")
    parser.add_argument(
        "--suite",
        default="env",
        help="what to measure: env (the world and question engine, default), a registered "
        "suite such as dataset, or all",
    )
    parser.add_argument("--frames", type=positive_int, help="frames per run of the dataset suite")
    parser.add_argument("--vqa", help="a VQA checkpoint, for suites that measure learned answers")
    parser.add_argument("--out", help="also write the JSON to this file")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the benchmarks, print them as JSON."""
    import json
    from pathlib import Path

    from curiosity.bench import BenchConfig, machine, run_benchmarks, suites
    from curiosity.errors import CommandError
    from curiosity.io import atomic_output

    available = suites()
    names = ["env", *available] if args.suite == "all" else [args.suite]
    unknown = [n for n in names if n != "env" and n not in available]
    if unknown:
        raise CommandError(
            f"unknown suite {unknown[0]!r}; available: env, {', '.join(available)}, all"
        )
    if args.vqa and not Path(args.vqa).is_file():  # checked before any suite runs
        raise CommandError(f"--vqa {args.vqa}: no such checkpoint")
    if args.quick:
        config = BenchConfig(steps=50, resets=50, answer_repeats=20, seed=args.seed)
    else:
        config = BenchConfig(steps=args.steps, resets=args.resets, seed=args.seed)
    result = {}
    for name in names:
        if name == "env":
            result["env"] = run_benchmarks(config)
        else:
            options = {"vqa": args.vqa} if args.vqa else {}
            result[name] = available[name](
                quick=args.quick, frames=args.frames, seed=args.seed, **options
            )
            result[name].setdefault("machine", machine())
    if len(result) == 1:
        result = next(iter(result.values()))
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        with atomic_output(args.out) as tmp:
            tmp.write_text(text + "\n", encoding="utf-8")
    return 0
