"""``ane bench``: measure the environment and the question engine against their floors."""

from __future__ import annotations

import argparse

from curiosity.commands.args import positive_int


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane bench``: one flag per field of ``BenchOptions``."""
    from curiosity.bench import BenchOptions
    from curiosity.commands.config_args import add_config_arguments

    parser = subparsers.add_parser(
        "bench",
        help="benchmark the env, question answering, datasets, VQA or training (prints JSON)",
        description=__doc__,
    )
    add_config_arguments(
        parser,
        BenchOptions,
        types_={name: positive_int for name in ("steps", "resets", "frames")},
        switches=("quick",),
        accept_none=False,
    )
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the benchmarks, print them as JSON."""
    import json

    from curiosity.bench import BenchOptions, run_bench
    from curiosity.commands.config_args import config_kwargs
    from curiosity.io import atomic_output

    options = BenchOptions(**config_kwargs(BenchOptions, args))
    text = json.dumps(run_bench(options), indent=2)
    print(text)
    if options.out:
        with atomic_output(options.out) as tmp:
            tmp.write_text(text + "\n", encoding="utf-8")
    return 0
