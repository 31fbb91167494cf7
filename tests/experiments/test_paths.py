"""Committed results hold nothing of the machine that wrote them: the path rules, the tracked
files under docs/, and a fresh ``ane report --export``."""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import pytest

from curiosity.experiments.paths import portable_config, portable_path, shown_path
from curiosity.experiments.report import ReportOptions, make_report
from tests.experiments.conftest import fake_sweep

ROOT = Path(__file__).resolve().parents[2]

KNOWN = {
    "docs/vqa/grounded/idle-default/best.pt": (
        "the checkpoint's pickle records its training run's dataset path and command line; "
        "re-saving it changes the SHA-256 that docs/results/vqa/runs.csv records for the runs "
        "that used it (left to the lead, issue 39)"
    ),
}
"""Tracked files known to hold a machine path, and why they are not rewritten."""


def machine_paths() -> list[str]:
    """The absolute folders of this machine a committed file must not name: the checkout's
    parent folder, the temporary directory and the home directory (each with a trailing
    separator; a folder that is the file-system root names nothing)."""
    found = [ROOT.parent, Path(tempfile.gettempdir()), Path.home()]
    found += [p.resolve() for p in found]
    needles = {f"{p.as_posix().rstrip('/')}/" for p in found}
    return sorted(n for n in needles if n != "/")


def offending(path: Path, needles: list[str]) -> list[str]:
    """The machine paths a file holds."""
    data = path.read_bytes()
    return [n for n in needles if n.encode() in data]


def tracked_docs() -> list[str]:
    """The files git tracks under docs/ (every file there when git cannot say)."""
    try:
        command = ["git", "ls-files", "-z", "docs"]
        out = subprocess.run(command, cwd=ROOT, check=True, capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return [p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").rglob("*") if p.is_file()]
    return [name for name in out.decode().split("\0") if name]


def test_machine_paths_are_found() -> None:
    needles = machine_paths()
    assert f"{Path(tempfile.gettempdir()).as_posix().rstrip('/')}/" in needles
    assert all(n.startswith("/") and n.endswith("/") and n != "/" for n in needles)


def test_no_tracked_file_under_docs_names_this_machine() -> None:
    needles = machine_paths()
    files = tracked_docs()
    assert "docs/results/sparsity-long/study.json" in files and len(files) > 100
    bad = {name: offending(ROOT / name, needles) for name in files if name not in KNOWN}
    bad = {name: hits for name, hits in bad.items() if hits}
    assert not bad, f"machine paths in committed files: {bad}"
    assert all(name in files for name in KNOWN)  # a known exception that is gone: drop it


def test_portable_paths(tmp_path: Path) -> None:
    cwd = tmp_path / "checkout"
    results = cwd / "docs" / "results" / "vqa"
    assert portable_path(cwd / "docs" / "vqa" / "best.pt", results, cwd=cwd) == (
        "../../vqa/best.pt"
    )
    assert portable_path(tmp_path / "studies" / "vqa", results, cwd=cwd) == "vqa"  # outside
    assert portable_path("data/sweeps/x", results, cwd=cwd) == "data/sweeps/x"  # as given
    assert shown_path(cwd / "docs" / "results" / "x", cwd=cwd) == "docs/results/x"
    assert shown_path(tmp_path / "elsewhere" / "sweep", cwd=cwd) == "sweep"
    assert shown_path("docs/results") == "docs/results"
    config = {"vqa_checkpoint": str(tmp_path / "m" / "best.pt"), "seed": 3, "answers": "vqa"}
    assert portable_config(config, results) == {**config, "vqa_checkpoint": "best.pt"}
    assert portable_config({"vqa_checkpoint": None}, results) == {"vqa_checkpoint": None}


@pytest.mark.parametrize("inside", [False, True], ids=["sweep-elsewhere", "sweep-in-checkout"])
def test_a_fresh_export_names_no_machine_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, inside: bool
) -> None:
    checkpoint = tmp_path / "checkout" / "models" / "best.pt"
    checkpoint.parent.mkdir(parents=True)
    checkpoint.write_bytes(b"not a real checkpoint")
    learned = {"method": "ane", "answers": "vqa", "vqa_checkpoint": str(checkpoint)}
    groups = {"answers=oracle": {"method": "ane"}, "answers=vqa": learned}
    curves = {g: [[0, 0.5], [0, 1]] for g in groups}
    grid = {"answers": ["oracle", "vqa"]}
    sweep = fake_sweep(tmp_path / "studies" / "s", groups, curves, grid=grid)
    monkeypatch.chdir(tmp_path if inside else tmp_path / "checkout")
    export = tmp_path / "checkout" / "docs" / "results" / "s"
    result = make_report(
        sweep, tmp_path / "checkout" / "report", options=ReportOptions(resamples=50, export=export)
    )
    written = sorted(export.iterdir())
    assert {p.name for p in written} == {"runs.csv", "curves.csv", "study.json"}
    needles = [*machine_paths(), f"{tmp_path.as_posix()}/"]
    assert {p.name: offending(p, needles) for p in written} == {p.name: [] for p in written}
    study = (export / "study.json").read_text()
    runs = (export / "runs.csv").read_text()
    if inside:  # both in the working directory: relative to the results directory
        assert '"sweep": "../../../../studies/s"' in study
        assert "../../../models/best.pt" in runs
    else:  # the sweep outside it: by name; the checkpoint inside: relative
        assert '"sweep": "s"' in study
        assert "../../../models/best.pt" in runs
    report = [Path(f) for f in result["files"]]
    assert all(not f.is_absolute() for f in report)
    assert "vqa_checkpoint" in runs and str(checkpoint) not in runs
