"""``ane generate``: record a VQA dataset from episodes of the environment (HDF5).

Frames come from episodes of the real environment (reset, then pushes by a behaviour policy),
each with balanced yes/no questions answered by the question engine on the frame's exact object
positions. The same arguments and seed give the same contents whatever ``--workers``; a large
job can be split with ``--shard i/n`` on several machines and combined with ``ane merge``.
"""

from __future__ import annotations

import argparse
import os

from curiosity.commands.args import positive_int

FAMILY_ALIASES = {"0": "zero_hop", "1": "one_hop", "2": "two_hop", "3": "three_hop"}


def parse_families(text: str) -> tuple[str, ...]:
    """``"1,2"`` or ``"one_hop,two_hop"`` to family names."""
    names = tuple(FAMILY_ALIASES.get(x.strip(), x.strip()) for x in text.split(",") if x.strip())
    if not names:
        raise argparse.ArgumentTypeError("give at least one family, e.g. 1 or 1,2,3")
    return names


def _fractions(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected three numbers like 0.8,0.1,0.1, got {text!r}"
        ) from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers like 0.8,0.1,0.1, got {text!r}")
    return values


def _shard(text: str) -> tuple[int, int]:
    try:
        index, count = (int(x) for x in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected i/n like 0/4, got {text!r}") from None
    if count < 1 or not 0 <= index < count:
        raise argparse.ArgumentTypeError(f"shard index must be in 0..n-1, got {text!r}")
    return index, count


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane generate``."""
    p = subparsers.add_parser(
        "generate",
        help="generate a VQA dataset (HDF5) from environment episodes",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", required=True, help="output file, e.g. data/datasets/NAME.h5")
    p.add_argument("--frames", type=positive_int, default=1000, help="frames (default 1000)")
    p.add_argument(
        "--questions-per-frame",
        type=positive_int,
        default=10,
        help="question/answer rows per frame (default 10)",
    )
    p.add_argument(
        "--families",
        type=parse_families,
        default=("one_hop",),
        help="question families by hops (0-3) or name, comma-separated (default 1)",
    )
    p.add_argument("--resolution", type=positive_int, default=64, help="frame size (default 64)")
    p.add_argument("--seed", type=int, default=0, help="the one seed (default 0)")
    p.add_argument(
        "--workers",
        type=positive_int,
        help="worker processes (default: 2, or 1 on a single usable CPU); contents do not "
        "depend on it",
    )
    p.add_argument("--min-pushes", type=int, default=4, help="fewest pushes per episode (4)")
    p.add_argument("--max-pushes", type=int, default=16, help="most pushes per episode (16)")
    p.add_argument(
        "--policy",
        default="mixed",
        help="behaviour policy: random, cluster, wall, mixed (default), or an ane train run "
        "directory whose trained agent pushes (the states that agent visits)",
    )
    p.add_argument(
        "--split",
        type=_fractions,
        default=(0.8, 0.1, 0.1),
        help="train,val,test fractions of episodes (default 0.8,0.1,0.1)",
    )
    p.add_argument(
        "--holdout",
        type=float,
        default=0.0,
        help="fraction of (colour, relation, colour) triples kept out of training",
    )
    p.add_argument("--render-quality", choices=("fast", "original"), default="fast")
    p.add_argument("--compression", type=int, default=4, help="gzip level of images (1-9)")
    p.add_argument("--shard", type=_shard, help="write only shard i/n (combine with ane merge)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Generate the dataset and print where it is with a one-line summary."""
    import logging
    import time

    from curiosity.errors import CommandError
    from curiosity.io import make_parent
    from curiosity.provenance import usable_cpus
    from vqa.dataset.config import GenerateConfig
    from vqa.dataset.generate import GenerationError, generate
    from vqa.policies import POLICIES, run_policy_digest

    digest = ""
    if args.policy not in POLICIES:
        try:
            digest = run_policy_digest(
                args.policy, resolution=args.resolution, render_quality=args.render_quality
            )
        except CommandError as error:  # not a run, no policy, frames it was not trained on
            raise CommandError(f"--policy: {error}") from None
    config = GenerateConfig(
        frames=args.frames,
        questions_per_frame=args.questions_per_frame,
        families=args.families,
        resolution=args.resolution,
        seed=args.seed,
        min_pushes=args.min_pushes,
        max_pushes=args.max_pushes,
        policy=args.policy,
        policy_digest=digest,
        split_fractions=args.split,
        holdout_fraction=args.holdout,
        render_quality=args.render_quality,
        compression_level=args.compression,
    )
    # The default is counted here, not in the parser: provenance asks git for the commit on
    # import, which every ``ane`` command would otherwise pay for.
    workers = args.workers if args.workers is not None else min(2, usable_cpus())
    make_parent(args.out)
    start = time.perf_counter()
    try:
        path = generate(
            config,
            args.out,
            workers=workers,
            shard=args.shard,
            overwrite=args.overwrite,
            show_progress=not args.no_progress,
        )
    except GenerationError as error:
        raise CommandError(str(error)) from None
    elapsed = time.perf_counter() - start
    size = os.path.getsize(path)
    logging.getLogger("ane.generate").info(
        "wrote %s: %d frames x %d questions in %.1f s (%.0f frames/s, %.0f B/frame)",
        path,
        config.frames,
        config.questions_per_frame,
        elapsed,
        config.frames / elapsed,
        size / config.frames,
    )
    return 0
