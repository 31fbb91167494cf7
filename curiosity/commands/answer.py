"""``ane answer``: answer questions about object positions, one JSON line in, one out.

Each input line is ``{"positions": [[x, y] or [x, y, z] x 5], "question": "..."}`` or the same
with ``"questions": [...]``; objects are in the fixed order red, blue, green, purple, cyan. The
output line has ``"answer"`` (a boolean) or ``"answers"`` (a list), and echoes ``"id"`` if the
input has one. A bad line gets ``{"error": "line N: ..."}`` and the others go on; the exit
status is 1 if any line failed.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any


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
    from curiosity.io import atomic_output

    source = sys.stdin if args.input == "-" else open(args.input, encoding="utf-8")  # noqa: SIM115
    try:
        if args.output == "-":
            failed = _answer_stream(source, sys.stdout)
        else:
            with atomic_output(args.output) as tmp, open(tmp, "w", encoding="utf-8") as sink:
                failed = _answer_stream(source, sink)
    finally:
        if source is not sys.stdin:
            source.close()
    return 1 if failed else 0


def _answer_stream(source: Any, sink: Any) -> int:
    import json

    answerer = _LineAnswerer()
    failed = 0
    for number, line in enumerate(source, start=1):
        try:
            result = answerer.answer_line(line)
        except (ValueError, TypeError, KeyError) as error:
            failed += 1
            result = {"error": f"line {number}: {' '.join(str(error).split())}"}
        sink.write(json.dumps(result) + "\n")
    sink.flush()
    return failed


class _LineAnswerer:
    """Parses and compiles each distinct question once."""

    def __init__(self) -> None:
        from curiosity.lang import compile_questions, parse_question

        self._parse = parse_question
        self._compile = compile_questions
        self._cache: dict[str, Any] = {}

    def _compiled(self, text: str) -> Any:
        if text not in self._cache:
            self._cache[text] = self._compile([self._parse(text)])
        return self._cache[text]

    def answer_line(self, line: str) -> dict[str, Any]:
        import json

        import numpy as np

        from curiosity.world import NUM_OBJECTS

        if not line.strip():
            raise ValueError("empty line")
        try:
            record = json.loads(line)
        except json.JSONDecodeError as error:
            raise ValueError(f"malformed JSON: {error.msg} at column {error.colno}") from None
        if not isinstance(record, dict):
            raise ValueError("each line must be a JSON object")
        if "positions" not in record:
            raise ValueError('missing "positions"')
        positions = _positions(record["positions"], NUM_OBJECTS, np)
        has_one, has_many = "question" in record, "questions" in record
        if has_one == has_many:
            raise ValueError('give exactly one of "question" or "questions"')
        texts = [record["question"]] if has_one else record["questions"]
        if not isinstance(texts, list) or not all(isinstance(t, str) for t in texts):
            raise ValueError('"questions" must be a list of strings')
        answers = [bool(self._compiled(t).answer(positions)[0]) for t in texts]
        result: dict[str, Any] = {"id": record["id"]} if "id" in record else {}
        if has_one:
            result["answer"] = answers[0]
        else:
            result["answers"] = answers
        return result


def _positions(value: Any, count: int, np: Any) -> Any:
    if not isinstance(value, list) or len(value) != count:
        got = len(value) if isinstance(value, list) else type(value).__name__
        raise ValueError(
            f'"positions" must list {count} objects (red, blue, green, purple, cyan), got {got}'
        )
    widths = {len(p) if isinstance(p, list) else -1 for p in value}
    if len(widths) != 1 or widths.pop() not in (2, 3):
        raise ValueError("each position must be [x, y] or [x, y, z], all of the same length")
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("positions must be numbers") from None
    if not np.all(np.isfinite(array)):
        raise ValueError("positions must be finite numbers")
    return array
