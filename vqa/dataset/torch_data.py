"""PyTorch access to a dataset file: one item per frame, with all its question/answer rows.

The HDF5 file is opened lazily, in the process that reads (each DataLoader worker opens its
own handle; the parent never holds one), so ``num_workers > 0`` works. Only index arrays stay
in memory: the split's frame ids, the QA rows' question ids and answers, and the token table of
the distinct questions (bounded by the question language). Images are read per item.

One item per frame (not per row) lets a model encode each image once for all the questions
asked about it; :func:`collate_frames` concatenates the rows of a batch and says which image
each belongs to.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from curiosity.errors import InputError
from vqa.dataset.format import SPLIT_CODES, open_dataset, read_json_attr


class FrameQADataset(Dataset):
    """Frames of one split of a dataset file, each with its question/answer rows.

    Args:
        path: The dataset file.
        split: ``"train"``, ``"val"``, ``"test"`` or ``"all"``.
        families: Keep only rows of these families (default: all).
        heldout: None for all rows, True for rows with a held-out triple only, False for the
            others only.
        preload: Read the split's images (and positions) into memory now, so that items cost
            no file reads (``H * W * 3`` bytes per frame; then DataLoader workers are not
            needed).
    """

    def __init__(
        self,
        path: str | Path,
        split: str = "train",
        families: Sequence[str] | None = None,
        heldout: bool | None = None,
        preload: bool = False,
    ) -> None:
        if split != "all" and split not in SPLIT_CODES:
            raise InputError(f"unknown split {split!r}; expected one of {(*SPLIT_CODES, 'all')}")
        self.path = str(path)
        with open_dataset(path) as f:
            self.families = tuple(read_json_attr(f, "families"))
            self.vocab_json = str(f.attrs["vocab"])
            self.resolution = int(f["images"].shape[1])
            frame_split = f["split"][()]
            self.objects = int(f["positions"].shape[1])
            frame_rows = f["frame_rows"][()]
            row_question = f["qa/question"][()]
            row_answer = f["qa/answer"][()]
            row_next = f["qa/answer_next"][()]
            self.tokens = torch.from_numpy(f["questions/tokens"][()].astype(np.int64))
            self.question_family = f["questions/family"][()]
            question_heldout = f["questions/heldout"][()]
        keep = np.ones(row_question.size, dtype=bool)
        if families is not None:
            unknown = set(families) - set(self.families)
            if unknown:
                raise InputError(
                    f"the file has no rows of {sorted(unknown)}; it has {self.families}"
                )
            wanted = [self.families.index(x) for x in families]
            keep &= np.isin(self.question_family[row_question], wanted)
        if heldout is not None:
            keep &= question_heldout[row_question] == heldout
        row_frame = np.repeat(np.arange(frame_split.size), np.diff(frame_rows))
        if split != "all":
            keep &= frame_split[row_frame] == SPLIT_CODES[split]
        row_ids = np.flatnonzero(keep)  # sorted by frame, since rows are stored frame by frame
        self.frames = np.unique(row_frame[row_ids]).astype(np.int64)
        self.row_offsets = np.searchsorted(
            row_frame[row_ids], np.append(self.frames, frame_split.size)
        ).astype(np.int64)
        self.row_question = row_question[row_ids].astype(np.int64)
        self.row_answer = row_answer[row_ids].astype(np.int64)
        self.row_answer_next = row_next[row_ids].astype(np.int64)
        self._file: Any = None
        self._preloaded: tuple[np.ndarray, np.ndarray] | None = None
        if preload and self.frames.size:
            with open_dataset(path) as f:
                self._preloaded = (
                    _read_frames(f["images"], self.frames),
                    _read_frames(f["positions"], self.frames)[:, :, :2].copy(),
                )

    def __len__(self) -> int:
        return int(self.frames.size)

    def question_programs(self) -> list[str]:
        """The program JSON of every question of the file (indexed like ``tokens``)."""
        with open_dataset(self.path) as f:
            programs = [p.decode() if isinstance(p, bytes) else str(p) for p in f["programs"][()]]
            return [programs[i] for i in f["questions/program"][()]]

    @property
    def num_rows(self) -> int:
        """Question/answer rows over all frames."""
        return int(self.row_question.size)

    def _images(self) -> Any:
        if self._file is None:
            import h5py

            self._file = h5py.File(self.path, "r")
        return self._file["images"]

    def _positions(self, frame: int) -> torch.Tensor:
        self._images()  # opens the file
        return torch.from_numpy(np.ascontiguousarray(self._file["positions"][frame, :, :2]))

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        frame = int(self.frames[index])
        a, b = int(self.row_offsets[index]), int(self.row_offsets[index + 1])
        questions = self.row_question[a:b]
        if self._preloaded is not None:
            image = torch.from_numpy(self._preloaded[0][index])
            positions = torch.from_numpy(self._preloaded[1][index])
        else:
            image = torch.from_numpy(np.ascontiguousarray(self._images()[frame]))
            positions = self._positions(frame)
        return {
            "image": image.permute(2, 0, 1).contiguous(),  # (3, H, W) uint8
            "frame": torch.tensor(frame),
            "question": torch.from_numpy(questions),
            "tokens": self.tokens[questions],
            "family": torch.from_numpy(self.question_family[questions].astype(np.int64)),
            "answer": torch.from_numpy(self.row_answer[a:b]),
            "answer_next": torch.from_numpy(self.row_answer_next[a:b]),
            "positions": positions,  # (objects, 2) table x, y
        }

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_file"] = None  # each worker opens its own handle
        return state

    def close(self) -> None:
        """Close this process's file handle, if open."""
        if self._file is not None:
            self._file.close()
            self._file = None


def _read_frames(dataset: Any, frames: np.ndarray, block: int = 4096) -> np.ndarray:
    """``dataset[frames]`` for sorted ``frames``, read block by block (fast, bounded memory)."""
    out = np.empty((frames.size, *dataset.shape[1:]), dtype=dataset.dtype)
    for start in range(0, int(dataset.shape[0]), block):
        a, b = np.searchsorted(frames, [start, start + block])
        if b > a:
            out[a:b] = dataset[start : start + block][frames[a:b] - start]
    return out


def collate_frames(items: Sequence[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Stack images; concatenate rows; ``row_image[r]`` is the batch index of row r's image."""
    counts = torch.tensor([len(item["answer"]) for item in items])
    return {
        "image": torch.stack([item["image"] for item in items]),
        "frame": torch.stack([item["frame"] for item in items]),
        "row_image": torch.repeat_interleave(torch.arange(len(items)), counts),
        "question": torch.cat([item["question"] for item in items]),
        "tokens": torch.cat([item["tokens"] for item in items]),
        "family": torch.cat([item["family"] for item in items]),
        "answer": torch.cat([item["answer"] for item in items]),
        "answer_next": torch.cat([item["answer_next"] for item in items]),
        "positions": torch.stack([item["positions"] for item in items]),
    }
