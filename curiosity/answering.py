"""Answers to questions about object positions given as JSON lines, one line in, one out: the
stream behind ``ane answer`` (whose help describes the format, :mod:`curiosity.commands.answer`)
and its benchmark in ``ane bench``.
"""

from __future__ import annotations

from typing import Any

MAX_LINE_BYTES = 1 << 20
"""The longest input line answered (longer ones get an error; the stream goes on)."""

MAX_DEPTH = 8
"""The deepest nesting of JSON arrays and objects in a line (a valid line has 3 or 4)."""

MAX_COORDINATE = 1000.0
"""The largest coordinate (in size) of a position."""


def answer_stream(source: Any, sink: Any, errors: Any = None) -> int:
    """Answer each line of ``source`` (bytes) into ``sink`` (text), one output line per input
    line; a line that cannot be answered gets ``{"error": "line N: ..."}`` there (and on
    ``errors``, if given) and the stream goes on.

    Returns:
        The number of lines that failed.
    """
    import json

    answerer = _LineAnswerer()
    failed = 0
    for number, raw in enumerate(_lines(source), start=1):
        try:
            result = answerer.answer_line(raw)
        except (ValueError, TypeError, KeyError, RecursionError, OverflowError) as error:
            failed += 1
            result = {"error": f"line {number}: {' '.join(str(error).split())}"}
            if errors is not None:
                print(f"ane answer: {result['error']}", file=errors)
        sink.write(json.dumps(result) + "\n")
    sink.flush()
    return failed


def _lines(source: Any) -> Any:
    """Each line of ``source`` as bytes, or None for a line longer than :data:`MAX_LINE_BYTES`
    (whose rest is read and dropped, a block at a time)."""
    while True:
        line = source.readline(MAX_LINE_BYTES + 1)
        if not line:
            return
        if len(line) > MAX_LINE_BYTES and not line.endswith(b"\n"):
            while line and not line.endswith(b"\n"):
                line = source.readline(MAX_LINE_BYTES)
            yield None
        else:
            yield line


def _depth(text: str) -> int:
    """The deepest nesting of arrays and objects in a JSON text (brackets in strings left out)."""
    import re

    depth = deepest = 0
    for token in re.finditer(r'"(?:[^"\\]|\\.)*"|[\[\]{}]', text):
        mark = token.group()
        if mark in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif mark in "]}":
            depth -= 1
    return deepest


class _LineAnswerer:
    """Parses and compiles each distinct question once."""

    def __init__(self) -> None:
        from curiosity.lang import compile_questions, parse_question

        self._parse = parse_question
        self._compile = compile_questions
        self._cache: dict[str, Any] = {}

    def _compiled(self, text: str) -> Any:
        if text not in self._cache:
            if len(self._cache) > 100_000:  # a stream of ever new texts: memory stays bounded
                self._cache.clear()
            self._cache[text] = self._compile([self._parse(text)])
        return self._cache[text]

    def answer_line(self, raw: bytes | None) -> dict[str, Any]:
        """The output record of one input line.

        Raises:
            ValueError: The line is not a valid request (the message names what is wrong).
        """
        import json

        from curiosity.world import NUM_OBJECTS

        if raw is None:
            raise ValueError(f"line longer than {MAX_LINE_BYTES:,} bytes")
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError as error:
            raise ValueError(f"not UTF-8 text (byte {error.start + 1})") from None
        if not line.strip():
            raise ValueError("empty line")
        if line.count("[") + line.count("{") > MAX_DEPTH and _depth(line) > MAX_DEPTH:
            raise ValueError(f"JSON nested more than {MAX_DEPTH} deep")
        try:
            record = json.loads(line)
        except json.JSONDecodeError as error:
            raise ValueError(f"malformed JSON: {error.msg} at column {error.colno}") from None
        if not isinstance(record, dict):
            raise ValueError("each line must be a JSON object")
        if "positions" not in record:
            raise ValueError('missing "positions"')
        positions = _positions(record["positions"], NUM_OBJECTS)
        has_one, has_many = "question" in record, "questions" in record
        if has_one == has_many:
            raise ValueError('give exactly one of "question" or "questions"')
        if has_one and not isinstance(record["question"], str):
            raise ValueError(f'"question" must be a string, got {_kind(record["question"])}')
        texts = [record["question"]] if has_one else record["questions"]
        if not isinstance(texts, list) or not all(isinstance(t, str) for t in texts):
            raise ValueError(f'"questions" must be a list of strings, got {_kind(texts)}')
        answers = [bool(self._compiled(t).answer(positions)[0]) for t in texts]
        result: dict[str, Any] = {"id": record["id"]} if "id" in record else {}
        if has_one:
            result["answer"] = answers[0]
        else:
            result["answers"] = answers
        return result


def _kind(value: Any) -> str:
    """A JSON value's type in JSON's words (a list: of what)."""
    if isinstance(value, list):
        inner = sorted({_kind(v) for v in value if not isinstance(v, list)})
        return "a list" + (f" holding {' and '.join(inner)}" if inner else "")
    names = {
        bool: "a boolean",
        int: "a number",
        float: "a number",
        str: "a string",
        dict: "an object",
        type(None): "null",
    }
    return names.get(type(value), type(value).__name__)


def _positions(value: Any, count: int) -> Any:
    """The positions of a line as an array, each coordinate checked.

    Raises:
        ValueError: Not ``count`` points of 2 or 3 finite numbers within
            :data:`MAX_COORDINATE` (the message names the object and coordinate).
    """
    import math

    import numpy as np

    if not isinstance(value, list) or len(value) != count:
        got = len(value) if isinstance(value, list) else _kind(value)
        raise ValueError(
            f'"positions" must list {count} objects (red, blue, green, purple, cyan), got {got}'
        )
    widths = {len(p) if isinstance(p, list) else -1 for p in value}
    if len(widths) != 1 or widths.pop() not in (2, 3):
        raise ValueError(
            '"positions": each position must be [x, y] or [x, y, z], all of the same length'
        )
    for k, point in enumerate(value):
        for axis, x in zip("xyz", point, strict=False):
            where = f'"positions"[{k}] ({_OBJECTS[k]}) {axis}'
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise ValueError(f"{where} must be a number, got {_kind(x)}")
            if isinstance(x, int) and abs(x) > MAX_COORDINATE:  # also ints past float's range
                raise ValueError(f"{where} is outside [-{MAX_COORDINATE:g}, {MAX_COORDINATE:g}]")
            if not math.isfinite(x) or abs(x) > MAX_COORDINATE:
                raise ValueError(
                    f"{where} must be finite and within [-{MAX_COORDINATE:g}, "
                    f"{MAX_COORDINATE:g}], got {x:g}"
                )
    return np.asarray(value, dtype=np.float64)


_OBJECTS = ("red", "blue", "green", "purple", "cyan")
