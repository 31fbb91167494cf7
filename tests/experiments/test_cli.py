"""``ane sweep`` and ``ane report`` as a user runs them: plans, reports and one-line errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from curiosity.cli import main


def ane(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "curiosity.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_dry_run_of_a_preset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sweep"
    assert (
        main(
            [
                "sweep",
                "sparsity",
                "--steps",
                "1000",
                "--out",
                str(out),
                "--obs",
                "state",
                "--dry-run",
            ]
        )
        == 0
    )
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == (1 + 4) * 4 * 3  # (dense + 4 rungs) x methods x the default 3 seeds
    assert lines[0].split() == ["new", "task=goal,method=ppo/seed=0"]
    # in training order: every configuration's seed 0, then seed 1, ...
    assert lines[4].split() == ["new", "task=ordering,rung=r10,method=ppo/seed=0"]
    assert lines[20].split() == ["new", "task=goal,method=ppo/seed=1"]
    assert not out.exists()  # a dry run writes nothing
    args = ["sweep", "sparsity", "--out", str(out), "--obs", "state", "--dry-run"]
    assert main([*args, "--order", "config"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[1] for line in lines[:4]] == [
        f"task=goal,method=ppo/seed={s}" for s in (0, 1, 2)
    ] + ["task=goal,method=icm/seed=0"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["sweep", "sparse", "--out", "X"], "unknown preset 'sparse'"),
        (["sweep", "BAD", "--out", "X"], "not valid JSON"),
        (["sweep", "vqa", "--out", "X"], "needs --vqa"),
        (["sweep", "density", "--out", "X", "--seeds", "two"], "--seeds must be"),
        (["sweep", "sparsity", "--out", "X", "--only", "rung"], "--only takes FIELD=VALUE"),
        (["sweep", "sparsity", "--out", "X", "--only", "rung=r7"], "selects no run of sparsity"),
        (
            ["sweep", "sparsity", "--out", "X", "--results", "NOTSWEEP"],
            "is not a results directory",
        ),
        (["report", "X"], "x does not exist"),
        (["report", "NOTSWEEP"], "is not a sweep directory"),
    ],
)
def test_one_line_errors(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "bad.json").write_text("{oops")
    (tmp_path / "notsweep").mkdir()
    names = {
        "X": str(tmp_path / "x"),
        "BAD": str(tmp_path / "bad.json"),
        "NOTSWEEP": str(tmp_path / "notsweep"),
    }
    assert main([names.get(a, a) for a in args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_report_command(tiny_sweep: Path, tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    shutil.copytree(tiny_sweep, sweep, ignore=shutil.ignore_patterns("report"))
    shutil.rmtree(sweep / "method=ane/seed=0")  # a missing run: a warning, not an error
    result = ane("report", str(sweep), "--out", str(tmp_path / "rep"), "--resamples", "100")
    assert result.returncode == 0, result.stderr
    assert "| `method=ppo` | 2 (selection) |" in result.stdout
    assert "| `method=ane` | 1 (selection) |" in result.stdout
    assert "warning: method=ane/seed=0: missing" in result.stderr
    assert json.loads((tmp_path / "rep" / "report.json").read_text())["runs_used"] == 3
    helped = ane("--help")
    assert "sweep" in helped.stdout and "report" in helped.stdout
