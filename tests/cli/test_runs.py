"""The run-directory layer shared by ane train and ane train-vqa (curiosity.runs)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

from curiosity.runs import CsvLog, compact, prepare, read_json, replace_folder, write_json


def _no_resume(run_dir: Path) -> None:
    raise FileNotFoundError(f"cannot resume {run_dir}")


def test_metrics_log_appends_and_a_resumed_run_cuts_it_back(tmp_path: Path) -> None:
    path = tmp_path / "metrics.csv"
    log = CsvLog(path, ("step", "loss", "note"), step="step", format=compact)
    for step in (1, 2, 3):
        log.append({"step": step, "loss": 1 / 3 / step})
    log.append({"step": 4, "loss": float("nan"), "note": "x"})
    lines = ["step,loss,note", "1,0.333333,", "2,0.166667,", "3,0.111111,", "4,,x"]
    assert path.read_text().splitlines() == lines
    resumed = CsvLog(path, ("step", "loss", "note"), step="step", truncate_after=2)
    assert path.read_text().splitlines() == ["step,loss,note", "1,0.333333,", "2,0.166667,"]
    resumed.append({"step": 3, "loss": 0.5})
    assert path.read_text().splitlines()[-1] == "3,0.5,"
    with pytest.raises(ValueError, match="no column extra"):
        resumed.append({"step": 4, "extra": 1})
    CsvLog(tmp_path / "none.csv", ("step",), step="step", truncate_after=0)  # nothing to cut


def test_a_run_directory_is_never_overwritten_without_force(tmp_path: Path) -> None:
    run = tmp_path / "run"
    prepare(run, resume=False, force=False, check_resumable=_no_resume)
    (run / "anything").write_text("x")
    with pytest.raises(FileExistsError, match="--force to overwrite it or --resume"):
        prepare(run, resume=False, force=False, check_resumable=_no_resume)
    prepare(run, resume=False, force=True, check_resumable=_no_resume)
    assert run.is_dir() and not any(run.iterdir())
    with pytest.raises(FileNotFoundError, match="cannot resume"):
        prepare(run, resume=True, force=False, check_resumable=_no_resume)


def test_a_run_of_named_files_replaces_only_them(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "notes.txt").write_text("mine")
    (run / "tb").mkdir()
    layout: dict[str, Any] = {
        "check_resumable": _no_resume,
        "files": ("last.pt", "metrics.csv"),
        "folders": ("tb",),
    }
    prepare(run, resume=False, force=False, **layout)  # other files are no run
    assert not (run / "tb").exists()
    (run / "last.pt").write_text("x")
    (run / "tb").mkdir()
    with pytest.raises(FileExistsError, match=r"already holds a training run \(last.pt\)"):
        prepare(run, resume=False, force=False, **layout)
    prepare(run, resume=False, force=True, **layout)
    assert sorted(p.name for p in run.iterdir()) == ["notes.txt"]


def test_a_checkpoint_folder_is_replaced_only_when_complete(tmp_path: Path) -> None:
    target = tmp_path / "checkpoint"
    with replace_folder(target) as tmp:
        (tmp / "state.json").write_text("1")
    assert (target / "state.json").read_text() == "1"
    with pytest.raises(RuntimeError), replace_folder(target) as tmp:
        (tmp / "state.json").write_text("2")
        raise RuntimeError("killed while writing")
    assert (target / "state.json").read_text() == "1"
    with replace_folder(target) as tmp:
        assert not any(tmp.iterdir())  # the failed attempt's files are gone
        (tmp / "state.json").write_text("3")
    assert (target / "state.json").read_text() == "3"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint"]


def test_json_files_keep_or_sort_their_keys(tmp_path: Path) -> None:
    write_json(tmp_path / "a.json", {"b": 1, "a": Path("x")})
    assert (tmp_path / "a.json").read_text() == '{\n  "a": "x",\n  "b": 1\n}\n'
    write_json(tmp_path / "b.json", {"b": 1, "a": 2}, sort_keys=False)
    assert list(read_json(tmp_path / "b.json")) == ["b", "a"]
    (tmp_path / "c.json").write_text("{")
    with pytest.raises(ValueError, match="not valid JSON"):
        read_json(tmp_path / "c.json")
    with pytest.raises(FileNotFoundError, match="missing"):
        read_json(tmp_path / "d.json")


def test_artefacts_record_the_commit_of_the_code_as_loaded(monkeypatch: pytest.MonkeyPatch) -> None:
    """A sweep's runs fork from a server that loaded the code at the sweep's start: provenance
    records the commit read then, not the checkout's commit when the run writes its files."""
    from curiosity import provenance
    from curiosity.experiments.local import PRELOAD

    # loaded before the training code (after forkserver_init, which only handles SIGTERM)
    assert PRELOAD.index("curiosity.provenance") < PRELOAD.index("curiosity.training.run")
    assert provenance.LOADED_COMMIT == provenance.git_commit()  # nothing moved in this test
    monkeypatch.setattr(provenance, "git_commit", lambda *_: "moved-on")
    assert provenance.provenance(seed=3)["git_commit"] == provenance.LOADED_COMMIT != "moved-on"


def test_artefacts_record_the_processor(tmp_path: Path) -> None:
    """Runs are bitwise reproducible only on like processors, so provenance names the processor:
    read from a cpuinfo text (the first processor's block), or ``unknown`` without one."""
    from curiosity import provenance

    info = tmp_path / "cpuinfo"
    info.write_text(
        "processor\t: 0\nvendor_id\t: GenuineIntel\ncpu family\t: 6\nmodel\t\t: 143\n"
        "model name\t: Intel(R) Xeon(R) Platinum 8480+\nstepping\t: 8\n"
        "flags\t\t: fpu sse2 avx avx2 avx512f avx512bw\n\n"
        "processor\t: 1\nmodel name\t: another\nflags\t\t: fpu\n"
    )
    assert provenance.cpu(info) == {
        "model": "Intel(R) Xeon(R) Platinum 8480+",
        "id": "GenuineIntel 6/143/8",
        "vector": "avx512",
        "cores": os.cpu_count(),
    }
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nflags\t\t: fpu sse2 avx avx2\n")
    assert provenance.cpu(info)["vector"] == "avx2" and provenance.cpu(info)["id"] == "AuthenticAMD"
    info.write_text("processor\t: 0\nflags\t\t: fp asimd\n")
    assert provenance.cpu(info)["vector"] == "other"
    missing = provenance.cpu(tmp_path / "absent")
    assert missing["vector"] == missing["id"] == "unknown"
    assert provenance.provenance()["cpu"] == provenance.cpu()


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no CPU affinity on this platform")
def test_the_usable_cpus_follow_the_affinity_mask() -> None:
    """A process pinned to fewer cores than the machine has (taskset, a batch scheduler) counts
    only those: the world pool starts one worker per usable core besides this process, and a
    benchmark records what it could use."""
    from curiosity.bench import machine
    from curiosity.env.pool import default_workers
    from curiosity.provenance import usable_cpus

    mask = os.sched_getaffinity(0)
    assert usable_cpus() == len(mask)
    assert default_workers(64) == len(mask) - 1 and default_workers(1) == 0
    try:
        os.sched_setaffinity(0, {min(mask)})  # this thread only; restored below
        assert usable_cpus() == 1 and machine()["cpus"] == 1
        assert default_workers(64) == 0
    finally:
        os.sched_setaffinity(0, mask)
    assert usable_cpus() == len(mask)


def test_ane_generate_starts_no_more_workers_than_it_may_run_on(tmp_path: Path) -> None:
    """``ane generate``'s default worker count is the usable CPUs' (at most 2), counted when it
    runs: pinned to one core it generates in this one process, as its provenance records."""
    import json
    import subprocess
    import sys

    import h5py

    path = tmp_path / "pinned.h5"
    one = min(os.sched_getaffinity(0))
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "curiosity.cli",
            "generate",
            "--out",
            str(path),
            "--frames",
            "6",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=lambda: os.sched_setaffinity(0, {one}),
    )
    assert result.returncode == 0, result.stderr
    with h5py.File(path) as f:
        assert json.loads(f.attrs["provenance"])["workers"] == 1
