"""Streaming writer of one dataset (or shard) file in the layout of ``vqa.dataset.format``."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from curiosity.io import ensure_room
from vqa.dataset.config import SPLITS, GenerateConfig
from vqa.dataset.format import FORMAT_VERSION, KIND, TEXT_BYTES
from vqa.vocab import Vocabulary

FLUSH_FRAMES = 512
"""Frames buffered in memory between writes (one HDF5 write per array per flush)."""


@dataclass(frozen=True)
class QARow:
    """One question asked about one frame.

    Attributes:
        text: The wording.
        program: The canonical program JSON (the question's identity).
        family: Family index into the config's families.
        hops: Hop count.
        heldout: Whether the question uses a held-out triple.
        answer: The answer on this frame.
        answer_next: The answer on the next frame of the episode (-1 on the last frame).
    """

    text: str
    program: str
    family: int
    hops: int
    heldout: bool
    answer: bool
    answer_next: int


class DatasetWriter:
    """Writes frames and question/answer rows, episode by episode, to an HDF5 file.

    Sizes are known in advance, so frame and QA arrays are created at full size and filled in
    order from a small in-memory buffer; the question and program tables grow. Memory use is
    the buffer plus the text index of distinct questions (bounded by the language).

    Args:
        path: The file to create (normally a temporary name renamed into place later).
        config: The generator config.
        vocab: The question vocabulary.
        token_length: Width of the token array.
        frames: Frames this file will hold.
        heldout_triples: The plan's held-out triples (stored as an attribute).
    """

    def __init__(
        self,
        path: str | Path,
        config: GenerateConfig,
        vocab: Vocabulary,
        token_length: int,
        frames: int,
        heldout_triples: Sequence[tuple[str, str, str]],
    ) -> None:
        import h5py

        self.config = config
        self.vocab = vocab
        self.token_length = token_length
        self.frames = frames
        self.rows = frames * config.questions_per_frame
        self.heldout_triples = sorted(heldout_triples)
        self.file = h5py.File(path, "w")
        create_layout(
            self.file, frames, self.rows, config.resolution, token_length, config.compression_level
        )
        self.file["frame_rows"][0] = 0
        self._question_index: dict[str, int] = {}
        self._program_index: dict[str, int] = {}
        self._new_questions: list[QARow] = []
        self._new_programs: list[str] = []
        self._buffer: list[tuple[int, int, NDArray[np.uint8], NDArray[np.float64], Any]] = []
        self._buffered = 0
        self._frame = 0
        self._row = 0

    def write_episode(
        self,
        episode: int,
        split: int,
        images: NDArray[np.uint8],
        positions: NDArray[np.float64],
        rows: Sequence[Sequence[QARow]],
    ) -> None:
        """Append one episode: its frames and, per frame, its question/answer rows."""
        if self._frame + self._buffered + images.shape[0] > self.frames:
            raise ValueError("more frames than planned")
        self._buffer.append((episode, split, images, positions, rows))
        self._buffered += images.shape[0]
        if self._buffered >= FLUSH_FRAMES:
            self.flush()

    def flush(self) -> None:
        """Write the buffered episodes."""
        if not self._buffer:
            return
        f = self.file
        images = np.concatenate([b[2] for b in self._buffer])
        positions = np.concatenate([b[3] for b in self._buffer]).astype(np.float32)
        episode = np.concatenate([np.full(b[2].shape[0], b[0], np.int32) for b in self._buffer])
        split = np.concatenate([np.full(b[2].shape[0], b[1], np.uint8) for b in self._buffer])
        step = np.concatenate([np.arange(b[2].shape[0], dtype=np.int32) for b in self._buffer])
        frame_rows = [row for b in self._buffer for row in b[4]]
        flat = [row for rows in frame_rows for row in rows]
        counts = np.fromiter((len(r) for r in frame_rows), np.int64, len(frame_rows))
        a, b = self._frame, self._frame + images.shape[0]
        r0, r1 = self._row, self._row + len(flat)
        # An upper bound of what this flush writes: images uncompressed, QA rows, and at most
        # one new question-table row (text + tokens) per QA row.
        row_bytes = 16 + TEXT_BYTES + 4 * self.token_length
        ensure_room(f.filename, images.nbytes + positions.nbytes + row_bytes * len(flat))
        f["images"][a:b] = images
        f["positions"][a:b] = positions
        f["episode"][a:b] = episode
        f["step"][a:b] = step
        f["split"][a:b] = split
        f["frame_rows"][a + 1 : b + 1] = r0 + np.cumsum(counts)
        qa = f["qa"]
        qa["frame"][r0:r1] = np.repeat(np.arange(a, b, dtype=np.int32), counts)
        qa["question"][r0:r1] = np.fromiter(
            (self._question_id(r) for r in flat), np.int32, len(flat)
        )
        qa["answer"][r0:r1] = np.fromiter((r.answer for r in flat), np.uint8, len(flat))
        qa["answer_next"][r0:r1] = np.fromiter((r.answer_next for r in flat), np.int8, len(flat))
        self._flush_tables()
        self._frame, self._row = b, r1
        self._buffer, self._buffered = [], 0

    def _question_id(self, row: QARow) -> int:
        index = self._question_index.get(row.text)
        if index is None:
            index = self._question_index[row.text] = len(self._question_index)
            self._new_questions.append(row)
            if row.program not in self._program_index:
                self._program_index[row.program] = len(self._program_index)
                self._new_programs.append(row.program)
        return index

    def _flush_tables(self) -> None:
        """Append the questions and programs first used since the last flush."""
        new = self._new_questions
        if new:
            append_questions(
                self.file,
                texts=[row.text for row in new],
                tokens=self.vocab.encode_many([row.text for row in new], self.token_length),
                family=[row.family for row in new],
                hops=[row.hops for row in new],
                program=[self._program_index[row.program] for row in new],
                heldout=[row.heldout for row in new],
            )
            self._new_questions = []
        if self._new_programs:
            append_programs(self.file, self._new_programs)
            self._new_programs = []

    def finish(
        self,
        *,
        shard: tuple[int, int],
        provenance: dict[str, Any],
        git_commit: str,
        package_version: str,
    ) -> None:
        """Write what is buffered and the attributes, mark the file complete, close it."""
        self.flush()
        if self._frame != self.frames or self._row != self.rows:
            raise ValueError(
                f"wrote {self._frame} of {self.frames} frames and {self._row} of {self.rows} rows"
            )
        write_attrs(
            self.file,
            self.config,
            self.vocab,
            self.heldout_triples,
            shard=shard,
            provenance=provenance,
            git_commit=git_commit,
            package_version=package_version,
        )
        self.file.attrs["complete"] = True
        self.file.close()

    def abort(self) -> None:
        """Close without marking the file complete (errors while closing are ignored: the
        file is being thrown away)."""
        import contextlib

        with contextlib.suppress(Exception):
            self.file.close()


def create_layout(
    f: Any, frames: int, rows: int, resolution: int, token_length: int, level: int
) -> None:
    """Create every dataset of the layout: frame and QA arrays at full size, tables empty."""
    create_frame_arrays(f, frames, resolution, level)
    create_tables(f, rows, token_length)


def create_frame_arrays(f: Any, frames: int, resolution: int, level: int) -> None:
    """The per-frame arrays, at full size."""
    r = resolution
    # A part with no frames (a worker's empty share of a tiny dataset) has nothing to chunk.
    compressed = {"chunks": (1, r, r, 3), "compression": "gzip", "compression_opts": level}
    f.create_dataset("images", (frames, r, r, 3), np.uint8, **(compressed if frames else {}))
    f.create_dataset("positions", (frames, 5, 3), np.float32)
    f.create_dataset("episode", (frames,), np.int32)
    f.create_dataset("step", (frames,), np.int32)
    f.create_dataset("split", (frames,), np.uint8)
    f.create_dataset("frame_rows", (frames + 1,), np.int64)


def create_tables(f: Any, rows: int, token_length: int) -> None:
    """The question and program tables (empty, growing) and the QA columns (full size)."""
    import h5py

    grow = {"maxshape": (None,), "chunks": (4096,), "compression": "gzip", "compression_opts": 4}
    q = f.create_group("questions")
    q.create_dataset("text", (0,), f"S{TEXT_BYTES}", **grow)
    q.create_dataset(
        "tokens",
        (0, token_length),
        np.int32,
        maxshape=(None, token_length),
        chunks=(4096, token_length),
        compression="gzip",
        compression_opts=4,
    )
    q.create_dataset("family", (0,), np.uint8, **grow)
    q.create_dataset("hops", (0,), np.uint8, **grow)
    q.create_dataset("program", (0,), np.int32, **grow)
    q.create_dataset("heldout", (0,), np.bool_, **grow)
    f.create_dataset("programs", (0,), h5py.string_dtype(), maxshape=(None,), chunks=(1024,))
    qa = f.create_group("qa")
    packed = {"chunks": (min(rows, 65536),), "compression": "gzip", "compression_opts": 4}
    for name, dtype in (
        ("frame", np.int32),
        ("question", np.int32),
        ("answer", np.uint8),
        ("answer_next", np.int8),
    ):
        qa.create_dataset(name, (rows,), dtype, **(packed if rows else {}))


def _append(dataset: Any, values: Any) -> None:
    a = dataset.shape[0]
    dataset.resize(a + len(values), axis=0)
    dataset[a:] = values


def append_questions(
    f: Any,
    *,
    texts: Sequence[str],
    tokens: NDArray[np.int32],
    family: Sequence[int],
    hops: Sequence[int],
    program: Sequence[int],
    heldout: Sequence[bool],
) -> None:
    """Append rows to the question table."""
    encoded = [t.encode("utf-8") for t in texts]
    too_long = [t for t in encoded if len(t) > TEXT_BYTES]
    if too_long:
        raise ValueError(f"question longer than {TEXT_BYTES} bytes: {too_long[0][:60]!r}...")
    q = f["questions"]
    _append(q["text"], np.array(encoded, dtype=f"S{TEXT_BYTES}"))
    _append(q["tokens"], np.asarray(tokens, np.int32))
    _append(q["family"], np.asarray(family, np.uint8))
    _append(q["hops"], np.asarray(hops, np.uint8))
    _append(q["program"], np.asarray(program, np.int32))
    _append(q["heldout"], np.asarray(heldout, np.bool_))


def append_programs(f: Any, programs: Sequence[str]) -> None:
    """Append canonical program JSON strings to the program table."""
    _append(f["programs"], np.array(list(programs), dtype=object))


def write_attrs(
    handle: Any,
    config: GenerateConfig,
    vocab: Vocabulary,
    heldout_triples: Sequence[tuple[str, str, str]],
    *,
    shard: tuple[int, int],
    provenance: dict[str, Any],
    git_commit: str,
    package_version: str,
) -> None:
    """The root attributes of the layout (all but ``complete``)."""
    attrs = handle.attrs
    attrs["format_version"] = FORMAT_VERSION
    attrs["kind"] = KIND
    attrs["config"] = config.to_json()
    attrs["seed"] = config.seed
    attrs["vocab"] = vocab.to_json()
    attrs["families"] = json.dumps(list(config.families))
    attrs["split_names"] = json.dumps(list(SPLITS))
    attrs["heldout_triples"] = json.dumps([list(t) for t in sorted(heldout_triples)])
    attrs["package_version"] = package_version
    attrs["git_commit"] = git_commit
    attrs["provenance"] = json.dumps(provenance)
    attrs["shard"] = json.dumps(list(shard))
