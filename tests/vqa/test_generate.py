"""Generation: determinism across workers and shards, safety of partial and failed runs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from vqa.dataset.config import GenerateConfig
from vqa.dataset.format import DatasetError, open_dataset
from vqa.dataset.generate import generate
from vqa.dataset.merge import merge_files

TINY = GenerateConfig(
    frames=60,
    questions_per_frame=4,
    families=("one_hop", "two_hop"),
    seed=5,
    min_pushes=2,
    max_pushes=6,
)


def _walk(group: h5py.Group, prefix: str = ""):
    for key, value in group.items():
        if isinstance(value, h5py.Group):
            yield from _walk(value, f"{prefix}{key}/")
        else:
            yield f"{prefix}{key}"


def assert_same_contents(a: Path, b: Path) -> None:
    with h5py.File(a) as fa, h5py.File(b) as fb:
        names = sorted(_walk(fa))
        assert names == sorted(_walk(fb))
        for name in names:
            x, y = fa[name][()], fb[name][()]
            assert x.dtype == y.dtype, name
            np.testing.assert_array_equal(x, y, err_msg=name)
        for key in set(fa.attrs) | set(fb.attrs):
            if key != "provenance":
                assert fa.attrs[key] == fb.attrs[key], key
        if "images" in fa:  # compressed chunks are byte-identical too
            for i in (0, fa["images"].shape[0] - 1):
                assert fa["images"].id.read_direct_chunk((i, 0, 0, 0)) == fb[
                    "images"
                ].id.read_direct_chunk((i, 0, 0, 0))


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("gen") / "one.h5"
    generate(TINY, path, workers=1, show_progress=False)
    return path


def test_same_contents_whatever_the_workers(one_worker: Path, tmp_path: Path) -> None:
    two = tmp_path / "two.h5"
    generate(TINY, two, workers=2, show_progress=False)
    assert_same_contents(one_worker, two)
    assert not [p for p in tmp_path.iterdir() if p.name != "two.h5"]  # no leftovers


@pytest.mark.slow
def test_shards_merge_into_the_same_file(one_worker: Path, tmp_path: Path) -> None:
    shards = [tmp_path / f"s{i}.h5" for i in range(3)]
    for i, path in enumerate(shards):
        generate(TINY, path, shard=(i, 3), show_progress=False)
    with pytest.raises(DatasetError, match="shard 1 of 3"):
        open_dataset(shards[1])
    merged = tmp_path / "merged.h5"
    merge_files(list(reversed(shards)), merged)
    assert_same_contents(one_worker, merged)
    with pytest.raises(DatasetError, match="missing shard"):
        merge_files(shards[:2], tmp_path / "bad.h5")
    with pytest.raises(DatasetError, match="twice"):
        merge_files([shards[0], shards[0], shards[2]], tmp_path / "bad.h5")


def test_different_seed_differs(one_worker: Path, tmp_path: Path) -> None:
    other = tmp_path / "other.h5"
    generate(GenerateConfig(**{**TINY.__dict__, "seed": 6}), other, show_progress=False)
    with h5py.File(one_worker) as a, h5py.File(other) as b:
        assert not np.array_equal(a["positions"][()], b["positions"][()])


def test_existing_output_refused_without_overwrite(one_worker: Path, tmp_path: Path) -> None:
    out = tmp_path / "x.h5"
    out.write_bytes(b"keep me")
    with pytest.raises(FileExistsError, match="overwrite"):
        generate(TINY, out, show_progress=False)
    assert out.read_bytes() == b"keep me"
    generate(TINY, out, overwrite=True, show_progress=False)
    assert_same_contents(one_worker, out)


def _ane(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "curiosity.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def _generate_args(out: Path, frames: int = 3000, workers: int = 1) -> list[str]:
    return [
        "generate",
        "--out",
        str(out),
        "--frames",
        str(frames),
        "--workers",
        str(workers),
        "--no-progress",
    ]


def _wait_for_partial(folder: Path, timeout: float = 60, settle: float = 1.0) -> None:
    end = time.time() + timeout
    while time.time() < end:
        if any(".partial-" in p.name for p in folder.iterdir()):
            time.sleep(settle)  # the workers start after the output file (see the closing note)
            return
        time.sleep(0.1)
    raise AssertionError("the generator never started writing")


def _wait_until_gone(pids: list[int], timeout: float = 60) -> None:
    end = time.time() + timeout
    while time.time() < end and any(Path(f"/proc/{pid}").exists() for pid in pids):
        time.sleep(0.05)
    assert not any(Path(f"/proc/{pid}").exists() for pid in pids), "a worker outlived its parent"


@pytest.mark.slow
def test_interrupted_run_leaves_nothing(tmp_path: Path) -> None:
    out = tmp_path / "big.h5"
    proc = _ane(*_generate_args(out))
    _wait_for_partial(tmp_path)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("settle", [0.2, 1.0], ids=["while-the-worker-starts", "while-it-writes"])
def test_killed_run_leaves_no_file_that_looks_complete(tmp_path: Path, settle: float) -> None:
    # Killed 0.2 s after the output file appears, the parent dies while its spawned worker is
    # still importing: that worker once took its new parent (the reaper) for a live one and
    # finished the partial file, marked complete.
    out = tmp_path / "big.h5"
    proc = _ane(*_generate_args(out))
    _wait_for_partial(tmp_path, settle=settle)
    workers = _children(proc.pid)
    proc.kill()
    proc.communicate(timeout=60)
    _wait_until_gone(workers)  # the orphaned workers notice and stop
    assert not out.exists()
    for leftover in tmp_path.iterdir():  # only obviously partial, unreadable files (and the
        if leftover.name == ".big.h5.lock":  # lock file, which no live process holds)
            continue
        assert leftover.name.startswith(".big.h5.partial-")
        with pytest.raises(DatasetError):
            open_dataset(leftover)
    # The next generate of the same output is not blocked and cleans what the kill left.
    generate(TINY, out, workers=2, show_progress=False)
    assert [p.name for p in tmp_path.iterdir()] == ["big.h5"]


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        found.extend(int(c) for c in text)
    return found


@pytest.mark.slow
def test_killed_worker_is_a_clear_error(tmp_path: Path) -> None:
    out = tmp_path / "big.h5"
    proc = _ane(*_generate_args(out, frames=6000, workers=2))
    _wait_for_partial(tmp_path)
    end = time.time() + 60
    workers: list[int] = []
    while time.time() < end and len(workers) < 2:
        workers = [
            c
            for c in _children(proc.pid)
            if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text(errors="replace")
        ]
        time.sleep(0.2)
    assert workers, "no worker processes found"
    os.kill(workers[-1], signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err
    assert "was killed (signal 9)" in err and "Traceback" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_full_disk_is_a_clear_error(tmp_path: Path) -> None:
    import resource

    def limit_file_size() -> None:  # writes past 2 MB fail with EFBIG, as on a full disk
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (2_000_000, 2_000_000))

    out = tmp_path / "big.h5"
    proc = _ane(*_generate_args(out, frames=2000), preexec_fn=limit_file_size)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args, message",
    [
        (["--frames", "0"], "positive"),
        (["--families", "7"], "family"),
        (["--split", "0.5,0.5"], "three numbers"),
        (["--shard", "3/2"], "shard"),
        (["--policy", "greedy"], "policy"),
    ],
)
def test_bad_arguments(tmp_path: Path, args: list[str], message: str) -> None:
    proc = _ane("generate", "--out", str(tmp_path / "x.h5"), *args)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and message in err
    assert list(tmp_path.iterdir()) == []


def test_missing_output_directories_are_created(tmp_path: Path) -> None:
    out = tmp_path / "data" / "datasets" / "tiny.h5"  # the documented layout, in a fresh clone
    proc = _ane(*_generate_args(out, frames=20))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    with open_dataset(out) as handle:
        assert handle["images"].shape[0] == 20


def test_a_file_in_the_way_of_the_output_directory_is_a_clear_error(tmp_path: Path) -> None:
    (tmp_path / "blocker").write_text("not a directory")
    proc = _ane(*_generate_args(tmp_path / "blocker" / "x.h5", frames=20))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "a file is in the way" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("frames", [1, 3, 10])
def test_tiny_datasets_with_more_workers_than_work(frames: int, tmp_path: Path) -> None:
    """A worker whose share is empty writes an empty part; the file equals the one-worker one."""
    config = GenerateConfig(**{**TINY.__dict__, "frames": frames})
    generate(config, tmp_path / "one.h5", workers=1, show_progress=False)
    generate(config, tmp_path / "two.h5", workers=2, show_progress=False)
    assert_same_contents(tmp_path / "one.h5", tmp_path / "two.h5")
    with h5py.File(tmp_path / "two.h5") as f:
        assert f["images"].shape[0] == frames
