"""The ``ane`` console script, run as a user would: in a subprocess."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

POSITIONS = [[-0.35, -0.05], [0.35, -0.05], [0.0, 0.2], [-0.35, 0.47], [0.35, 0.47]]


def ane(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "curiosity.cli", *args],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_help_is_fast_and_lists_commands() -> None:
    start = time.perf_counter()
    result = ane("--help")
    elapsed = time.perf_counter() - start
    assert result.returncode == 0
    for command in ("answer", "bench", "demo", "generate", "train", "train-vqa", "evaluate"):
        assert command in result.stdout
    assert elapsed < 5  # a loose bound: the real check is that torch/mujoco are not imported


def test_help_imports_neither_torch_nor_mujoco() -> None:
    code = (
        "import sys, contextlib, io\n"
        "from curiosity.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try: main(['--help'])\n"
        "    except SystemExit: pass\n"
        "print(sorted(m for m in ('torch', 'mujoco', 'h5py', 'cv2') if m in sys.modules))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.stdout.strip() == "[]", result.stdout + result.stderr


def test_answer_good_and_bad_lines(tmp_path: Path) -> None:
    lines = [
        {
            "positions": POSITIONS,
            "question": "There is a blue sphere; are there any red spheres left of it?",
        },
        {
            "id": 7,
            "positions": [p + [-0.19] for p in POSITIONS],
            "questions": [
                "There is a red sphere; are there any green balls to the right of it?",
                "There is a red sphere, are there any cyan matte balls behind it?",
            ],
        },
        "not json {",
        {
            "positions": POSITIONS[:4],
            "question": "There is a red sphere; are there any green balls to the right of it?",
        },
        {
            "positions": POSITIONS,
            "question": "There is a gren sphere; are there any red balls left of it?",
        },
        {"positions": POSITIONS, "question": "Is the sky blue?"},
    ]
    text = "\n".join(x if isinstance(x, str) else json.dumps(x) for x in lines) + "\n"
    result = ane("answer", stdin=text)
    assert result.returncode == 1
    out = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(out) == len(lines)
    assert out[0] == {"answer": False}  # exactly 0.7 apart: not 'left'
    assert out[1] == {"id": 7, "answers": [True, False]}
    assert out[2]["error"].startswith("line 3: malformed JSON")
    assert out[3]["error"].startswith("line 4:") and "5 objects" in out[3]["error"]
    assert "line 5" in out[4]["error"] and "gren" in out[4]["error"]
    assert out[5]["error"].startswith("line 6:")


def test_answer_files_and_all_good_exit_zero(tmp_path: Path) -> None:
    src = tmp_path / "in.jsonl"
    src.write_text(
        json.dumps(
            {
                "positions": POSITIONS,
                "question": "There is a red sphere; are there any green balls to the right of it?",
            }
        )
        + "\n"
    )
    dst = tmp_path / "out.jsonl"
    result = ane("answer", "--input", str(src), "--output", str(dst))
    assert result.returncode == 0, result.stderr
    assert json.loads(dst.read_text()) == {"answer": True}
    assert not [p for p in tmp_path.iterdir() if "partial" in p.name]


def test_missing_input_file_is_one_line_error(tmp_path: Path) -> None:
    result = ane("answer", "--input", str(tmp_path / "missing.jsonl"))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert "missing.jsonl" in result.stderr


def test_bad_argument_exits_nonzero() -> None:
    result = ane("bench", "--steps", "-3")
    assert result.returncode == 2
    assert "positive" in result.stderr


@pytest.mark.slow
def test_bench_quick_prints_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    result = ane("bench", "--quick", "--out", str(out))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report == json.loads(out.read_text())
    figures = report["figures"]
    for key in (
        "pixel_floor_ms",
        "state_floor_ms",
        "pixels_step_ms",
        "state_step_ms",
        "state_reset_ms",
        "answer_one_scene_us_per_question",
        "answer_batch_ms",
    ):
        assert figures[key] > 0
    assert set(report["targets_met"]) >= {"pixel_step_within_1.3x_floor", "answer_batch_50x"}
    # The processor is recorded as in a run's metadata.json, so sessions can be told apart.
    assert set(report["machine"]) == {"model", "id", "vector", "cores", "cpus"}
    assert report["machine"]["cpus"] >= 1 and report["machine"]["model"]


@pytest.mark.slow
def test_bench_a_registered_suite_at_a_tiny_size() -> None:
    """A registered suite reports its machine too, and a size too small for a steady rate
    (every frame written before the first progress poll) is measured, not a ZeroDivisionError."""
    result = ane("bench", "--suite", "dataset", "--quick", "--frames", "8")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["frames"] == 8 and report["machine"]["cpus"] >= 1
    for workers in (1, 2):
        run = report[f"workers_{workers}"]
        assert run["frames_per_s"] > 0 and run["steady_frames_per_s"] > 0


@pytest.mark.slow
def test_demo_quick_runs_every_stage(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    result = ane("demo", "--quick", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert f"report: {out / 'report.md'}" in result.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["agents"]) == {"ane-oracle", "ane-vqa", "ppo"}
    assert summary["dataset"]["frames"] == 240
    assert 0.0 <= summary["vqa"]["accuracy"]["overall"]["acc"] <= 1.0
    for name in ("ane-oracle", "ane-vqa", "ppo"):
        assert (out / "runs" / name / "policy.zip").is_file()
    assert (out / "curves.png").stat().st_size > 5000 and (out / "vqa_eval.png").is_file()
    assert "| ane-vqa |" in (out / "report.md").read_text()
