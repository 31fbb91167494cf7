"""``ane inspect``: what a dataset file holds: counts per split and family, answer balance,
flip rates, size and the generator config; ``--preview`` draws frames with a question each."""

from __future__ import annotations

import argparse

from curiosity.commands.args import positive_int


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane inspect``."""
    p = subparsers.add_parser("inspect", help="summarise a dataset file", description=__doc__)
    p.add_argument("file", help="the dataset (.h5)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--preview", help="write a PNG grid of frames with questions and answers")
    p.add_argument(
        "--count", type=positive_int, default=12, help="frames in the preview (default 12)"
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Print the summary; write the preview if asked."""
    import json

    from vqa.dataset.inspect import format_summary, preview, summarize

    summary = summarize(args.file)
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    if args.preview:
        preview(args.file, args.preview, count=args.count)
        print(f"preview: {args.preview}")
    return 0
