"""``ane merge``: combine the shards written by ``ane generate --shard i/n`` into one file."""

from __future__ import annotations

import argparse


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane merge``."""
    p = subparsers.add_parser(
        "merge", help="merge dataset shards into one file", description=__doc__
    )
    p.add_argument("shards", nargs="+", help="the shard files (any order)")
    p.add_argument("--out", required=True, help="the merged dataset file")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Merge, atomically."""
    import logging

    from curiosity.io import atomic_output, make_parent
    from vqa.dataset.merge import merge_files

    make_parent(args.out)
    with atomic_output(args.out, overwrite=args.overwrite) as tmp:
        merge_files(args.shards, tmp)
    logging.getLogger("ane.merge").info("merged %d shards into %s", len(args.shards), args.out)
    return 0
