"""``ane generate``: record a VQA dataset from episodes of the environment (HDF5).

Frames come from episodes of the real environment (reset, then pushes by a behaviour policy),
each with balanced yes/no questions answered by the question engine on the frame's exact object
positions. The same arguments and seed give the same contents whatever ``--workers``; a large
job can be split with ``--shard i/n`` on several machines and combined with ``ane merge``.
"""

from __future__ import annotations

import argparse
import os
from typing import TYPE_CHECKING, Any

from curiosity.commands.args import positive_int

if TYPE_CHECKING:
    from vqa.dataset.config import GenerateConfig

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


ALIASES = {
    "split_fractions": ["--split"],
    "holdout_fraction": ["--holdout"],
    "compression_level": ["--compression"],
}
"""The flags' shorter spellings (the ones ``ane generate`` had before its flags were generated
from :class:`~vqa.dataset.config.GenerateConfig`), kept working."""

POSITIVE = ("frames", "questions_per_frame", "resolution")
"""Fields whose flags take positive integers."""

HELP = {
    "families": "question families by hops (0-3) or name, comma-separated (e.g. 1 or 1,2,3)",
    "policy": "behaviour policy: random, cluster, wall, mixed, or an ane train run directory "
    "whose trained agent pushes (the states that agent visits)",
    "split_fractions": "train,val,test fractions of episodes",
}
"""Help of the flags whose command-line form differs from the field's (the rest is the
field's documentation)."""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane generate``: ``--out`` and the job's own options, and one flag per field
    of :class:`~vqa.dataset.config.GenerateConfig` (but ``policy_digest``, which the command
    reads from the ``--policy`` run)."""
    from curiosity.commands.config_args import add_config_arguments
    from vqa.dataset.config import GenerateConfig

    p = subparsers.add_parser(
        "generate",
        help="generate a VQA dataset (HDF5) from environment episodes",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", required=True, help="output file, e.g. data/datasets/NAME.h5")
    config = p.add_argument_group("the dataset (vqa.dataset.config.GenerateConfig)")
    add_config_arguments(
        config,
        GenerateConfig,
        aliases=ALIASES,
        types_={
            "families": parse_families,
            "split_fractions": _fractions,
            **{name: positive_int for name in POSITIVE},
        },
        help_=HELP,
        skip=("policy_digest", "_version"),
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        help="worker processes (default: 2, or 1 on a single usable CPU); contents do not "
        "depend on it",
    )
    p.add_argument("--shard", type=_shard, help="write only shard i/n (combine with ane merge)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def config_from_args(args: argparse.Namespace) -> GenerateConfig:
    """The dataset config the arguments describe (the fields given over the defaults), with the
    digest of the ``--policy`` run's policy where it names a run directory.

    Raises:
        CommandError: ``--policy`` is neither a named policy nor a run that can drive this
            generator.
    """
    import dataclasses

    from curiosity.commands.config_args import config_kwargs
    from curiosity.errors import CommandError
    from vqa.dataset.config import GenerateConfig
    from vqa.policies import POLICIES, run_policy_digest

    given = config_kwargs(GenerateConfig, args)
    settings: dict[str, Any] = {f.name: f.default for f in dataclasses.fields(GenerateConfig)}
    settings.update(given)
    digest = ""
    if settings["policy"] not in POLICIES:
        try:
            digest = run_policy_digest(
                settings["policy"],
                resolution=settings["resolution"],
                render_quality=settings["render_quality"],
            )
        except CommandError as error:  # not a run, no policy, frames it was not trained on
            raise CommandError(f"--policy: {error}") from None
    return GenerateConfig(**given, policy_digest=digest)


def run(args: argparse.Namespace) -> int:
    """Generate the dataset and log where it is with a one-line summary."""
    import logging
    import time

    from curiosity.errors import CommandError
    from curiosity.io import make_parent
    from curiosity.provenance import usable_cpus
    from vqa.dataset.generate import GenerationError, generate

    config = config_from_args(args)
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
