"""``ane answer``: answer questions about object positions, one JSON line in, one out.

Each input line is ``{"positions": [[x, y] or [x, y, z] x 5], "question": "..."}`` or the same
with ``"questions": [...]``; objects are in the fixed order red, blue, green, purple, cyan, and
each coordinate is a finite number (not a boolean) of at most 1000 in size (the table is about
1.2 across). The output line has ``"answer"`` (a boolean) or ``"answers"`` (a list), and echoes
``"id"`` if the input has one. A bad line (not UTF-8, not JSON, longer than 1 MiB, nested more
than 8 deep, a wrong field) gets ``{"error": "line N: ..."}`` on the output and the same line on
stderr, and the stream goes on with the next line; the exit status is 1 if any line failed.
"""

from __future__ import annotations

import argparse
import sys


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane answer``."""
    parser = subparsers.add_parser(
        "answer",
        help="answer questions about scenes given as JSON lines",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--input", "-i", default="-", help="JSON-lines file (default: stdin)")
    parser.add_argument("--output", "-o", default="-", help="JSON-lines file (default: stdout)")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Answer every line of the input; return 1 if any line failed."""
    from curiosity.answering import answer_stream
    from curiosity.errors import CommandError
    from curiosity.io import atomic_output

    try:
        source = sys.stdin.buffer if args.input == "-" else open(args.input, "rb")
    except OSError as error:
        raise CommandError(f"--input {args.input}: {error.strerror}") from None
    try:
        if args.output == "-":
            failed = answer_stream(source, sys.stdout, sys.stderr)
        else:
            with atomic_output(args.output) as tmp, open(tmp, "w", encoding="utf-8") as sink:
                failed = answer_stream(source, sink, sys.stderr)
    finally:
        if source is not sys.stdin.buffer:
            source.close()
    return 1 if failed else 0
