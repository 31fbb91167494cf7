"""Reading runs needs no torch: the run-directory layer and ``ane report`` import neither torch
nor stable-baselines3, so a report is made on a machine (or in a process) without them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.experiments.conftest import fake_sweep

HEAVY = ("torch", "stable_baselines3")

IMPORT_ONLY = """
import sys
import curiosity.runs, curiosity.training.rundir
import curiosity.experiments.report, curiosity.experiments.reading
import curiosity.experiments.scoring, curiosity.experiments.rendering
import curiosity.experiments.plan, curiosity.experiments.results, curiosity.experiments.headline
import curiosity.commands.report
print("loaded:" + ",".join(m for m in {heavy!r} if m in sys.modules))
"""

REPORT = """
import sys
from curiosity.cli import main
status = main(["report", *{args!r}, "--resamples", "20"])
assert status == 0, status
print("loaded:" + ",".join(m for m in {heavy!r} if m in sys.modules))
"""


def _heavy_modules_loaded(code: str) -> list[str]:
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr
    (line,) = [line for line in result.stdout.splitlines() if line.startswith("loaded:")]
    return [m for m in line.removeprefix("loaded:").split(",") if m]


def test_the_run_directory_layer_and_the_report_import_without_torch() -> None:
    assert _heavy_modules_loaded(IMPORT_ONLY.format(heavy=HEAVY)) == []


def test_ane_report_runs_without_importing_torch(tmp_path: Path) -> None:
    groups = {"method=ppo": {"method": "ppo"}, "method=ane": {"method": "ane"}}
    curves = {"method=ppo": [[0, 0.5, 1], [0, 0, 1]], "method=ane": [[0, 0, 1], [0, 1, 1]]}
    sweep = fake_sweep(tmp_path / "sweep", groups, curves, grid={"method": ["ppo", "ane"]})
    assert _heavy_modules_loaded(REPORT.format(args=[str(sweep)], heavy=HEAVY)) == []
    assert (sweep / "report" / "summary.md").is_file()


def test_ane_report_of_several_directories_runs_without_importing_torch(tmp_path: Path) -> None:
    """Several studies in one report compare their runs' configs (to count a shared run once),
    which must not pull in the training code."""
    curves = {"method=ppo": [[0, 0.5, 1], [0, 0, 1]], "method=ane": [[0, 0, 1], [0, 1, 1]]}
    sweeps = [
        fake_sweep(
            tmp_path / name,
            {group: {"method": group.split("=")[1]}},
            curves,
            grid={"method": [group.split("=")[1]]},
            preset=name,
        )
        for name, group in (("first", "method=ppo"), ("second", "method=ane"))
    ]
    out = tmp_path / "both"
    args = [*(str(s) for s in sweeps), "--out", str(out)]
    assert _heavy_modules_loaded(REPORT.format(args=args, heavy=HEAVY)) == []
    assert (out / "summary.md").is_file()
