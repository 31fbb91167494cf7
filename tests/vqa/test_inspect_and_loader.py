"""``ane inspect`` on good and broken files; the torch Dataset with DataLoader workers."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import DataLoader

from tests.vqa.conftest import SMALL
from vqa.dataset.torch_data import FrameQADataset, collate_frames


def _inspect(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "curiosity.cli", "inspect", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_inspect_good_file_and_preview(small_dataset: Path, tmp_path: Path) -> None:
    png = tmp_path / "preview.png"
    result = _inspect(str(small_dataset), "--json", "--preview", str(png))
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout[: result.stdout.rindex("}") + 1])
    assert summary["frames"] == SMALL.frames
    assert sum(s["frames"] for s in summary["splits"].values()) == SMALL.frames
    assert set(summary["families"]) == set(SMALL.families)
    for family in summary["families"].values():
        assert 0.4 < family["true_fraction"] < 0.6
    assert png.stat().st_size > 10_000
    text = _inspect(str(small_dataset))
    assert text.returncode == 0 and "true-fraction" in text.stdout


def test_inspect_broken_files(small_dataset: Path, tmp_path: Path) -> None:
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(small_dataset.read_bytes()[:5000])
    garbage = tmp_path / "garbage.h5"
    garbage.write_bytes(b"not an hdf5 file at all" * 100)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    incomplete = tmp_path / "incomplete.h5"
    shutil.copy(small_dataset, incomplete)
    with h5py.File(incomplete, "a") as f:
        f.attrs["complete"] = False
    for path, message in (
        (truncated, "not a readable HDF5"),
        (garbage, "not a readable HDF5"),
        (foreign, "not an Ask & Explore"),
        (incomplete, "incomplete"),
        (tmp_path / "missing.h5", "no such dataset"),
    ):
        result = _inspect(str(path))
        assert result.returncode == 2, (path, result.stdout)
        assert message in result.stderr and "Traceback" not in result.stderr


def test_dataset_items_and_workers(small_dataset: Path) -> None:
    data = FrameQADataset(small_dataset, split="train")
    assert data._file is None  # nothing opened in the parent
    item = data[0]
    assert item["image"].shape == (3, 64, 64) and item["image"].dtype == torch.uint8
    assert item["tokens"].shape[0] == item["answer"].shape[0] == SMALL.questions_per_frame
    with h5py.File(small_dataset) as f:
        frame = int(item["frame"])
        np.testing.assert_array_equal(item["image"].permute(1, 2, 0).numpy(), f["images"][frame])
        a, b = f["frame_rows"][frame], f["frame_rows"][frame + 1]
        np.testing.assert_array_equal(item["answer"].numpy(), f["qa/answer"][a:b])
    data.close()

    def collect(workers: int) -> dict[str, torch.Tensor]:
        loader = DataLoader(
            FrameQADataset(small_dataset, "train"),
            batch_size=16,
            num_workers=workers,
            collate_fn=collate_frames,
        )
        batches = list(loader)
        return {
            k: torch.cat([b[k] for b in batches]) for k in ("frame", "answer", "tokens", "image")
        }

    serial, parallel = collect(0), collect(2)
    for key in serial:
        assert torch.equal(serial[key], parallel[key])
    assert serial["frame"].numel() == len(data)


def test_dataset_filters(small_dataset: Path) -> None:
    all_rows = FrameQADataset(small_dataset, split="all")
    assert all_rows.num_rows == SMALL.frames * SMALL.questions_per_frame
    one_hop = FrameQADataset(small_dataset, split="all", families=["one_hop"])
    assert one_hop.num_rows == all_rows.num_rows // 3
    assert set(one_hop.question_family[one_hop.row_question]) == {0}
    held = FrameQADataset(small_dataset, split="test", heldout=True)
    assert 0 < held.num_rows
    train_held = FrameQADataset(small_dataset, split="train", heldout=True)
    assert len(train_held) == 0 and train_held.num_rows == 0
    batch = collate_frames([one_hop[0], one_hop[1]])
    assert batch["image"].shape[0] == 2
    assert batch["row_image"].tolist() == [0] * len(one_hop[0]["answer"]) + [1] * len(
        one_hop[1]["answer"]
    )


def test_preloaded_items_equal_items_read_from_the_file(small_dataset: Path) -> None:
    from vqa.dataset.torch_data import _read_frames

    for split in ("train", "val"):
        lazy = FrameQADataset(small_dataset, split=split)
        eager = FrameQADataset(small_dataset, split=split, preload=True)
        assert len(lazy) == len(eager) > 0
        for i in range(len(lazy)):
            a, b = lazy[i], eager[i]
            assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), (split, i)
    with h5py.File(small_dataset) as f:  # blocks smaller than the file, and an empty selection
        frames = np.array([0, 2, 3, 7, 8, len(f["images"]) - 1])
        assert np.array_equal(_read_frames(f["images"], frames, block=3), f["images"][()][frames])
        assert _read_frames(f["positions"], np.array([], dtype=np.int64)).shape == (0, 5, 3)
