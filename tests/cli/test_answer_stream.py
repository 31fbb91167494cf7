"""``ane answer`` takes any stream: every line is answered or gets its own one-line error, and
no line (random bytes, deep nesting, huge numbers, wrong types, a huge line) stops the rest."""

from __future__ import annotations

import io
import json
import random
import subprocess
import sys

import numpy as np
import pytest

from curiosity.answering import MAX_LINE_BYTES, answer_stream
from curiosity.lang import compile_questions, parse_question

QUESTIONS = [
    "There is a blue sphere; are there any red spheres left of it?",
    "There is a red sphere; are there any green balls to the right of it?",
]


def _good(rng: random.Random, i: int) -> dict:
    positions = [
        [round(rng.uniform(-0.6, 0.6), 4), round(rng.uniform(-0.6, 0.6), 4)] for _ in range(5)
    ]
    return {"id": i, "positions": positions, "question": QUESTIONS[i % 2]}


def _expected(record: dict) -> bool:
    compiled = compile_questions([parse_question(record["question"])])
    return bool(compiled.answer(np.asarray(record["positions"], dtype=float))[0])


BAD: list[tuple[bytes, str]] = [
    (b"[" * 100_000, "nested more than 8 deep"),
    (b'{"a": ' * 50_000 + b"1" + b"}" * 50_000, "nested more than 8 deep"),
    (b"\xff\xfe\x00 not text", "not UTF-8"),
    (b"", "empty line"),
    (b"[1, 2]", "must be a JSON object"),
    (b'{"question": "x"}', 'missing "positions"'),
]
"""Lines that must fail, with a part of their error."""


def _positions_line(value: str, **extra: str) -> bytes:
    fields = {
        "positions": f"[[{value}, 0], [0, 0], [0, 0], [0, 0], [0, 0]]",
        "question": json.dumps(QUESTIONS[0]),
        **extra,
    }
    return ("{" + ", ".join(f'"{k}": {v}' for k, v in fields.items()) + "}").encode()


BAD += [
    (_positions_line("1" + "0" * 400), '"positions"[0] (red) x is outside'),
    (_positions_line("1e300"), '"positions"[0] (red) x must be finite'),
    (_positions_line("1e400"), "must be finite"),
    (_positions_line("NaN"), "must be finite"),
    (_positions_line("-Infinity"), "must be finite"),
    (_positions_line("true"), '"positions"[0] (red) x must be a number, got a boolean'),
    (_positions_line('"0.1"'), "must be a number, got a string"),
    (_positions_line("null"), "must be a number, got null"),
    (_positions_line("[0]"), "must be a number"),
    (_positions_line("0", question="5"), '"question" must be a string, got a number'),
    (_positions_line("0", question="[1]"), '"question" must be a string'),
    (b'{"positions": {"a": 1}, "question": "x"}', '"positions" must list 5 objects'),
    (b'{"positions": [[0, 0]], "questions": []}', '"positions" must list 5 objects'),
    (b'{"positions": [[0], [0], [0], [0], [0]], "question": "x"}', "[x, y] or [x, y, z]"),
]


def _stream(lines: list[bytes]) -> tuple[list[dict], list[str], int]:
    sink, errors = io.StringIO(), io.StringIO()
    failed = answer_stream(io.BytesIO(b"\n".join(lines) + b"\n"), sink, errors)
    return (
        [json.loads(x) for x in sink.getvalue().splitlines()],
        errors.getvalue().splitlines(),
        failed,
    )


def test_every_bad_line_gets_its_own_error_and_the_stream_goes_on() -> None:
    rng = random.Random(0)
    goods = [_good(rng, i) for i in range(len(BAD) + 1)]
    lines: list[bytes] = []
    for good, (bad, _) in zip(goods, BAD, strict=False):
        lines += [json.dumps(good).encode(), bad]
    lines.append(json.dumps(goods[-1]).encode())
    out, errors, failed = _stream(lines)
    assert len(out) == len(lines) and failed == len(BAD) == len(errors)
    for k, (good, (_, message)) in enumerate(zip(goods, BAD, strict=False)):
        assert out[2 * k] == {"id": good["id"], "answer": _expected(good)}
        error = out[2 * k + 1]["error"]
        assert error.startswith(f"line {2 * k + 2}: ") and message in error, (k, error)
        assert errors[k] == f"ane answer: {error}"
    assert out[-1] == {"id": goods[-1]["id"], "answer": _expected(goods[-1])}


def _random_json(rng: random.Random, depth: int) -> object:
    kind = rng.randrange(7 if depth < 12 else 4)
    if kind == 0:
        return rng.choice([True, False, None])
    if kind == 1:
        return rng.choice([0, -1, 10 ** rng.randrange(1, 500), rng.uniform(-1e308, 1e308)])
    if kind == 2:
        return "".join(chr(rng.randrange(1, 0x2FFF)) for _ in range(rng.randrange(8)))
    if kind == 3:
        return rng.uniform(-2, 2)
    if kind in (4, 5):
        return [_random_json(rng, depth + 1) for _ in range(rng.randrange(6))]
    keys = ["positions", "question", "questions", "id", "x"]
    return {rng.choice(keys): _random_json(rng, depth + 1) for _ in range(rng.randrange(4))}


def _fuzz_line(rng: random.Random, i: int) -> bytes:
    """Random bytes, random JSON, a valid line with bytes changed, or one with a coordinate
    replaced by random JSON."""
    case = i % 4
    if case == 0:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(200))).replace(b"\n", b"")
    if case == 1:
        return json.dumps(_random_json(rng, 0)).encode()
    if case == 2:
        text = bytearray(json.dumps(_good(rng, i)).encode())
        for _ in range(rng.randrange(1, 4)):
            text[rng.randrange(len(text))] = rng.choice(b'[]{}",:0e-9tn\\ x\xff')
        return bytes(text).replace(b"\n", b"")
    record = _good(rng, i)
    record["positions"][rng.randrange(5)][rng.randrange(2)] = _random_json(rng, 0)
    return json.dumps(record).encode()


def test_fuzzed_lines_never_stop_the_stream() -> None:
    """One output line per input line, and every valid line among the fuzzed ones answered
    right."""
    rng = random.Random(1)
    lines, goods = [], {}
    for i in range(1500):
        if i % 5 == 0:
            goods[len(lines)] = _good(rng, i)
            lines.append(json.dumps(goods[len(lines)]).encode())
        else:
            lines.append(_fuzz_line(rng, i))
    out, errors, failed = _stream(lines)
    assert len(out) == len(lines)
    assert failed == len(errors) == sum("error" in r for r in out) >= 600
    for k, record in goods.items():
        assert out[k] == {"id": record["id"], "answer": _expected(record)}
    for k, result in enumerate(out, start=1):
        assert set(result) <= {"id", "answer", "answers", "error"}
        if "error" in result:
            assert result["error"].startswith(f"line {k}: ") and "\n" not in result["error"]


def test_a_line_over_the_limit_is_skipped_whole() -> None:
    rng = random.Random(2)
    good = _good(rng, 0)
    huge = b'{"positions": "' + b"x" * (MAX_LINE_BYTES + 10) + b'"}'
    out, _, failed = _stream([huge, json.dumps(good).encode()])
    assert failed == 1 and "longer than" in out[0]["error"]
    assert out[1] == {"id": 0, "answer": _expected(good)}


def test_the_command_reports_bad_lines_on_stderr_with_their_numbers() -> None:
    rng = random.Random(3)
    text = "\n".join(
        [json.dumps(_good(rng, 0)), "[" * 100_000, "1" * 400, json.dumps(_good(rng, 1))]
    )
    done = subprocess.run(
        [sys.executable, "-m", "curiosity.cli", "answer"],
        input=text + "\n",
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 1 and "Traceback" not in done.stderr
    out = [json.loads(x) for x in done.stdout.splitlines()]
    assert [("answer" in r, "error" in r) for r in out] == [(1, 0), (0, 1), (0, 1), (1, 0)]
    assert done.stderr.splitlines() == [
        "ane answer: line 2: JSON nested more than 8 deep",
        "ane answer: line 3: each line must be a JSON object",
    ]


@pytest.mark.slow
def test_a_stream_of_100k_lines_is_answered_whole() -> None:
    rng = random.Random(4)
    records = [_good(rng, i) for i in range(100_000)]
    out, errors, failed = _stream([json.dumps(r).encode() for r in records])
    assert failed == 0 and not errors and len(out) == len(records)
    expected = {q: compile_questions([parse_question(q)]) for q in QUESTIONS}
    for record, result in zip(records[::997], out[::997], strict=True):
        answer = expected[record["question"]].answer(np.asarray(record["positions"]))[0]
        assert result == {"id": record["id"], "answer": bool(answer)}
