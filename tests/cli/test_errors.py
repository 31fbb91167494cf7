"""How ``ane`` fails: the user's error in one line (exit 2); a bug in one line naming the file
that holds its traceback (exit 1), a ``ValueError`` from deep inside included; ``--debug``
raises both."""

from __future__ import annotations

import argparse
import re
import tempfile
from pathlib import Path

import pytest

from curiosity.cli import main
from curiosity.commands import evaluate
from curiosity.errors import CommandError


def _a_bug(args: argparse.Namespace) -> int:
    raise ValueError("an index past the end, deep inside")


def _stderr_lines(capsys: pytest.CaptureFixture[str]) -> list[str]:
    return capsys.readouterr().err.strip().splitlines()


def _traceback_text(
    capsys: pytest.CaptureFixture[str], command: str, error: str, tmp_path: Path
) -> str:
    """The one stderr line of a bug in ``ane COMMAND`` (``error``: the regex of its
    ``Type: message``); returns the text of the traceback file it names, checked to be a fresh
    file of that command in ``tmp_path``."""
    (line,) = _stderr_lines(capsys)
    found = re.fullmatch(
        rf"ane {command}: internal error: {error} \(traceback in (.+); --debug raises it\)",
        line,
    )
    assert found, line
    saved = Path(found[1])
    assert saved.parent == tmp_path and saved.name.startswith(f"ane-{command}-")
    return saved.read_text()


def test_a_bad_input_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "no-such-run", "--episodes", "0"]) == 2
    assert _stderr_lines(capsys) == ["ane evaluate: error: --episodes must be positive, got 0"]


def test_a_bug_names_the_file_of_its_traceback_and_exits_1(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(evaluate, "run", _a_bug)
    assert main(["evaluate", "some-run"]) == 1
    error = "ValueError: an index past the end, deep inside"
    text = _traceback_text(capsys, "evaluate", error, tmp_path)
    assert text.startswith("ane evaluate some-run\n")
    assert "Traceback (most recent call last)" in text and "in _a_bug" in text


@pytest.mark.parametrize("error", [ValueError("a bug"), CommandError("bad input")])
def test_debug_raises_either(error: Exception, monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(args: argparse.Namespace) -> int:
        raise error

    monkeypatch.setattr(evaluate, "run", fail)
    with pytest.raises(type(error), match=str(error)):
        main(["--debug", "evaluate", "some-run"])


# The commands of vqa (``ane.commands`` entry points) fail the same way as the built-in ones.


def test_a_vqa_commands_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "none.pt"
    assert main(["eval-vqa", str(missing), "--data", str(tmp_path / "none.h5")]) == 2
    assert _stderr_lines(capsys) == [f"ane eval-vqa: error: no such checkpoint: {missing}"]


@pytest.mark.parametrize("bug", [ValueError("a bad index"), OSError("a file the code lost")])
def test_a_bug_in_a_vqa_command_is_internal_and_exits_1(
    bug: Exception,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """A ``ValueError`` or ``OSError`` from inside a vqa command is a bug, not bad input."""
    from vqa.evaluation import evaluate as evaluation

    def broken(*args: object, **kwargs: object) -> None:
        raise bug

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(evaluation, "evaluate", broken)
    assert main(["eval-vqa", "run/best.pt", "--data", "d.h5"]) == 1
    text = _traceback_text(capsys, "eval-vqa", f"{type(bug).__name__}: {bug}", tmp_path)
    assert text.startswith("ane eval-vqa run/best.pt --data d.h5\n") and "in broken" in text


@pytest.mark.parametrize("error", [ValueError("a bug"), CommandError("bad input")])
def test_debug_raises_either_from_a_vqa_command(
    error: Exception, monkeypatch: pytest.MonkeyPatch
) -> None:
    from vqa.commands import eval_vqa

    def fail(args: argparse.Namespace) -> int:
        raise error

    monkeypatch.setattr(eval_vqa, "run", fail)
    with pytest.raises(type(error), match=str(error)):
        main(["--debug", "eval-vqa", "run/best.pt", "--data", "d.h5"])
