"""The HDF5 layout of a VQA dataset (``format_version`` 1), and opening a file safely.

Layout (N frames, Q distinct question texts, M question/answer rows, L tokens)::

    /images              uint8   (N, H, W, 3)  RGB, chunked one frame per chunk, gzip
    /positions           float32 (N, 5, 3)     object centres (red, blue, green, purple, cyan)
    /episode             int32   (N,)          episode id
    /step                int32   (N,)          step in the episode (0 = the start state)
    /split               uint8   (N,)          0 train, 1 val, 2 test (assigned per episode)
    /frame_rows          int64   (N + 1,)      QA rows of frame i are frame_rows[i]:frame_rows[i+1]
    /questions/text      S256    (Q,)          the wording (UTF-8, NUL-padded)
    /questions/tokens    int32   (Q, L)        <START> ... <END>, padded with <NULL> = 0
    /questions/family    uint8   (Q,)          index into the ``families`` attribute
    /questions/hops      uint8   (Q,)
    /questions/program   int32   (Q,)          index into /programs: the question's identity
    /questions/heldout   bool    (Q,)          uses a held-out (colour, relation, colour) triple
    /programs            str     (P,)          canonical program JSON (distinct meanings asked)
    /qa/frame            int32   (M,)
    /qa/question         int32   (M,)
    /qa/answer           uint8   (M,)          1 yes, 0 no (the question engine on /positions)
    /qa/answer_next      int8    (M,)          answer on the episode's next frame; -1 for the last

Root attributes: ``format_version``, ``kind``, ``config`` (generator config JSON), ``seed``,
``vocab`` (clevr-iep vocab JSON), ``families`` (JSON list), ``split_names`` (JSON list),
``heldout_triples`` (JSON), ``package_version``, ``git_commit``, ``provenance`` (JSON: how
this file was made: workers, host, time; not part of its contents), ``shard`` (JSON
``[index, count]``), and ``complete`` (written last).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from curiosity.errors import InputError

FORMAT_VERSION = 1
TEXT_BYTES = 256
KIND = "ask-and-explore/vqa-dataset"
SPLIT_CODES = {"train": 0, "val": 1, "test": 2}
FRAME_DATASETS = ("images", "positions", "episode", "step", "split")
QUESTION_DATASETS = ("text", "tokens", "family", "hops", "program", "heldout")
QA_DATASETS = ("frame", "question", "answer", "answer_next")
CONTENT_ATTRS = (
    "format_version",
    "kind",
    "config",
    "seed",
    "vocab",
    "families",
    "split_names",
    "heldout_triples",
    "package_version",
    "git_commit",
)


class DatasetError(InputError):
    """A file is missing, not a dataset of this project, incomplete or corrupt (a user error of
    :mod:`curiosity.errors`, and a ``ValueError``)."""


def open_dataset(path: str | Path, *, check_shard: bool = True) -> Any:
    """Open a dataset file read-only and check that it is one of ours and complete.

    Args:
        path: The HDF5 file.
        check_shard: Refuse a partial shard (``--shard i/n`` output) that needs ``ane merge``.

    Returns:
        The open ``h5py.File`` (close it, or use it as a context manager).

    Raises:
        DatasetError: With a one-line reason.
    """
    import h5py

    path = Path(path)
    if not path.exists():
        raise DatasetError(f"no such dataset file: {path}")
    try:
        handle = h5py.File(path, "r")
    except OSError as error:
        raise DatasetError(f"{path} is not a readable HDF5 file ({error})") from None
    try:
        _check(handle, path, check_shard)
    except DatasetError:
        handle.close()
        raise
    except Exception as error:  # noqa: BLE001 - any structural failure is a corrupt file
        handle.close()
        raise DatasetError(f"{path} is corrupt: {error}") from None
    return handle


def _check(handle: Any, path: Path, check_shard: bool) -> None:
    if handle.attrs.get("kind") != KIND:
        raise DatasetError(f"{path} is not an Ask & Explore VQA dataset (no kind={KIND!r})")
    version = int(handle.attrs.get("format_version", -1))
    if version != FORMAT_VERSION:
        raise DatasetError(
            f"{path} has format_version {version}; this version reads {FORMAT_VERSION}"
        )
    if not bool(handle.attrs.get("complete", False)):
        raise DatasetError(f"{path} is incomplete (its writer did not finish)")
    missing = [n for n in FRAME_DATASETS + ("frame_rows", "programs") if n not in handle]
    missing += [f"questions/{n}" for n in QUESTION_DATASETS if f"questions/{n}" not in handle]
    missing += [f"qa/{n}" for n in QA_DATASETS if f"qa/{n}" not in handle]
    if missing:
        raise DatasetError(f"{path} is corrupt: missing {', '.join(missing)}")
    n = handle["images"].shape[0]
    for name in FRAME_DATASETS:
        if handle[name].shape[0] != n:
            raise DatasetError(
                f"{path} is corrupt: {name} has {handle[name].shape[0]} rows, not {n}"
            )
    if handle["frame_rows"].shape[0] != n + 1:
        raise DatasetError(f"{path} is corrupt: frame_rows has the wrong length")
    m = handle["qa/frame"].shape[0]
    if any(handle[f"qa/{k}"].shape[0] != m for k in QA_DATASETS):
        raise DatasetError(f"{path} is corrupt: the qa columns differ in length")
    shard = json.loads(handle.attrs.get("shard", "[0, 1]"))
    if check_shard and shard[1] != 1:
        raise DatasetError(
            f"{path} is shard {shard[0]} of {shard[1]}; combine the shards with `ane merge`"
        )


def read_json_attr(handle: Any, name: str) -> Any:
    """A JSON-valued root attribute."""
    return json.loads(handle.attrs[name])
