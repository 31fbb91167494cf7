"""Merging shard files (``ane generate --shard i/n``) into one dataset.

Image chunks (one frame each) are copied compressed, byte for byte; the question table is
rebuilt in order of first use, so the merged file equals the one a single process would write.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vqa.dataset.format import DatasetError, open_dataset


def merge_files(
    shards: Sequence[str | Path], out: str | Path, *, provenance: dict[str, Any] | None = None
) -> None:
    """Merge all shards of one dataset into ``out`` (which must not be open elsewhere).

    Raises:
        DatasetError: A shard is unreadable, from another dataset, repeated or missing.
    """
    import h5py

    from curiosity.io import ensure_room
    from vqa.dataset.config import GenerateConfig
    from vqa.dataset.writer import write_attrs
    from vqa.vocab import Vocabulary

    handles = [open_dataset(p, check_shard=False) for p in shards]
    try:
        ensure_room(out, sum(Path(p).stat().st_size for p in shards))
        order = _check_shards(handles, [Path(p) for p in shards])
        handles = [handles[i] for i in order]
        first = handles[0]
        config = GenerateConfig.from_json(first.attrs["config"])
        vocab = Vocabulary.from_json(first.attrs["vocab"])
        with h5py.File(out, "w") as f:
            _copy_frames(handles, f, config.compression_level)
            _copy_questions_and_rows(handles, f)
            write_attrs(
                f,
                config,
                vocab,
                [tuple(t) for t in json.loads(first.attrs["heldout_triples"])],
                shard=(0, 1),
                provenance=provenance or json.loads(first.attrs["provenance"]),
                git_commit=str(first.attrs["git_commit"]),
                package_version=str(first.attrs["package_version"]),
            )
            f.attrs["complete"] = True
    finally:
        for h in handles:
            h.close()


def _check_shards(handles: list[Any], paths: list[Path]) -> list[int]:
    configs = {h.attrs["config"] for h in handles}
    if len(configs) != 1:
        raise DatasetError("the shards come from different generator configs")
    shards = [tuple(json.loads(h.attrs["shard"])) for h in handles]
    counts = {s[1] for s in shards}
    if len(counts) != 1:
        raise DatasetError(f"the shards disagree on the shard count: {sorted(counts)}")
    count = counts.pop()
    indices = [s[0] for s in shards]
    if len(set(indices)) != len(indices):
        raise DatasetError(f"a shard is given twice: indices {sorted(indices)}")
    missing = sorted(set(range(count)) - set(indices))
    if missing:
        raise DatasetError(f"missing shard(s) {missing} of {count}")
    return sorted(range(len(handles)), key=lambda i: indices[i])


def _copy_frames(handles: list[Any], f: Any, level: int) -> None:
    n = sum(h["images"].shape[0] for h in handles)
    shape = handles[0]["images"].shape[1:]
    images = f.create_dataset(
        "images",
        (n, *shape),
        np.uint8,
        chunks=(1, *shape),
        compression="gzip",
        compression_opts=level,
    )
    offset = 0
    for h in handles:
        src = h["images"]
        for i in range(src.shape[0]):
            mask, chunk = src.id.read_direct_chunk((i, 0, 0, 0))
            images.id.write_direct_chunk((offset + i, 0, 0, 0), chunk, mask)
        offset += src.shape[0]
    for name in ("positions", "episode", "step", "split"):
        f.create_dataset(name, data=np.concatenate([h[name][()] for h in handles]))
    rows = [np.zeros(1, np.int64)]
    base = 0
    for h in handles:
        fr = h["frame_rows"][()]
        rows.append(fr[1:] + base)
        base += int(fr[-1])
    f.create_dataset("frame_rows", data=np.concatenate(rows))


def _copy_questions_and_rows(handles: list[Any], f: Any) -> None:
    from vqa.dataset.writer import append_programs, append_questions, create_tables

    rows = sum(h["qa/frame"].shape[0] for h in handles)
    create_tables(f, rows, handles[0]["questions/tokens"].shape[1])
    text_index: dict[bytes, int] = {}
    program_index: dict[str, int] = {}
    r0, frame_base = 0, 0
    for h in handles:
        texts = h["questions/text"][()]
        local = {k: h[f"questions/{k}"][()] for k in ("tokens", "family", "hops", "heldout")}
        local_programs = h["programs"].asstr()[()]
        program_remap = np.empty(len(local_programs), dtype=np.int32)
        new_programs = []
        for i, program in enumerate(local_programs):
            j = program_index.get(program)
            if j is None:
                j = program_index[program] = len(program_index)
                new_programs.append(program)
            program_remap[i] = j
        local_program = program_remap[h["questions/program"][()]]
        remap = np.empty(len(texts), dtype=np.int32)
        new = []
        for i, text in enumerate(texts):
            j = text_index.get(text)
            if j is None:
                j = text_index[text] = len(text_index)
                new.append(i)
            remap[i] = j
        if new:
            idx = np.asarray(new)
            append_questions(
                f,
                texts=[texts[i].decode("utf-8") for i in new],
                tokens=local["tokens"][idx],
                family=local["family"][idx],
                hops=local["hops"][idx],
                program=local_program[idx],
                heldout=local["heldout"][idx],
            )
        if new_programs:
            append_programs(f, new_programs)
        m = h["qa/frame"].shape[0]
        f["qa/frame"][r0 : r0 + m] = h["qa/frame"][()] + frame_base
        f["qa/question"][r0 : r0 + m] = remap[h["qa/question"][()]]
        f["qa/answer"][r0 : r0 + m] = h["qa/answer"][()]
        f["qa/answer_next"][r0 : r0 + m] = h["qa/answer_next"][()]
        r0 += m
        frame_base += h["images"].shape[0]
