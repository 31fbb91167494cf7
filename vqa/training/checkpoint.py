"""VQA model checkpoints: plain types and tensors only, so ``torch.load(weights_only=True)``
reads them.

A checkpoint is a dict::

    format            "ask-and-explore/vqa-checkpoint"
    format_version    1
    model_kwargs      the CnnLstm constructor arguments (ints, floats, bools, str, lists): the
                      flat form of a vqa.model.ModelConfig (ModelConfig.from_kwargs; missing
                      arguments take their defaults)
    state_dict        the model weights (and BatchNorm statistics)
    vocab             clevr-iep vocab dict (question_token_to_idx, answer_token_to_idx)
    train_config      the TrainConfig as a dict
    dataset           the training file's identity (path, size, mtime, config JSON, seed,
                      git_commit, families, frames)
    metrics           best validation accuracy, its epoch and step, the evaluation history
    provenance        curiosity.provenance.provenance(): versions, commit, host, time, command

``last.pt`` (for ``--resume``) adds ``resume``: optimizer state, epoch, step, position in the
epoch, early-stopping counters and the torch RNG state.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from curiosity.errors import InputError
from vqa.training.rundir import BEST
from vqa.vocab import Vocabulary, VocabularyError

FORMAT = "ask-and-explore/vqa-checkpoint"
FORMAT_VERSION = 1


class CheckpointError(InputError):
    """A checkpoint path is missing, not a checkpoint of this project, or of another version (a
    user error of :mod:`curiosity.errors`, and a ``ValueError``)."""


def dataset_identity(path: str | Path) -> dict[str, Any]:
    """What identifies a dataset file: where it is, its size and mtime, and the attributes that
    determine its contents (generator config JSON, seed, generator commit)."""
    from vqa.dataset.format import open_dataset

    path = Path(path)
    stat = path.stat()
    with open_dataset(path) as f:
        return {
            "path": str(path.resolve()),
            "size": int(stat.st_size),
            "mtime": float(stat.st_mtime),
            "config": str(f.attrs["config"]),
            "seed": int(f.attrs["seed"]),
            "git_commit": str(f.attrs.get("git_commit", "unknown")),
            "families": json.loads(f.attrs["families"]),
            "frames": int(f["images"].shape[0]),
            "resolution": int(f["images"].shape[1]),
        }


def save_checkpoint(path: str | Path, payload: Mapping[str, Any]) -> None:
    """Write ``payload`` (with ``format`` and ``format_version`` added) atomically."""
    from curiosity.io.atomic import atomic_output

    data = {"format": FORMAT, "format_version": FORMAT_VERSION, **payload}
    with atomic_output(path) as tmp:
        torch.save(data, tmp)


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read and check a checkpoint (``weights_only=True``: no code runs while loading).

    Raises:
        CheckpointError: Missing path, a folder without ``best.pt``, a file that is not a
            checkpoint of this project, or another format version.
    """
    path = Path(path)
    if path.is_dir():
        if not (path / BEST).exists():
            raise CheckpointError(f"{path} is a folder without {BEST} (not a training run)")
        path = path / BEST
    if not path.exists():
        raise CheckpointError(f"no such checkpoint: {path}")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except (
        pickle.UnpicklingError,
        zipfile.BadZipFile,
        RuntimeError,
        EOFError,
        OSError,
        ValueError,
        TypeError,
        AttributeError,
    ) as error:
        reason = " ".join(str(error).split())[:200]
        if "weights_only" in str(error) or "Weights only" in str(error):
            reason = (
                "it holds objects other than tensors and plain values, which are not "
                "loaded because loading them could run code"
            )
        raise CheckpointError(f"{path} is not a readable VQA checkpoint ({reason})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(
            f"{path} is not an Ask & Explore VQA checkpoint (no format={FORMAT!r})"
        )
    version = data.get("format_version")
    if version != FORMAT_VERSION:
        raise CheckpointError(
            f"{path} has checkpoint format_version {version}; this version reads {FORMAT_VERSION}"
        )
    for key in ("model_kwargs", "state_dict", "vocab"):
        if key not in data:
            raise CheckpointError(f"{path} is corrupt: it has no {key!r}")
    return data


def model_from_checkpoint(data: Mapping[str, Any], device: str | torch.device = "cpu") -> Any:
    """The :class:`~vqa.model.CnnLstm` of a loaded checkpoint, in eval mode on ``device``."""
    from vqa.model import CnnLstm, ModelConfig

    try:
        model = CnnLstm(ModelConfig.from_kwargs(data["model_kwargs"]))
        model.load_state_dict(data["state_dict"])
    except (TypeError, RuntimeError, ValueError) as error:
        raise CheckpointError(f"the checkpoint's model does not load: {error}") from None
    return model.to(device).eval()


def token_map(source: Vocabulary, target: Vocabulary, texts: Iterable[str] = ()) -> np.ndarray:
    """An index array mapping ``source`` token ids to ``target`` token ids.

    Tokens ``target`` lacks map to -1; if any of them occurs in ``texts``, the words are named.

    Raises:
        VocabularyError: Some question of ``texts`` uses words ``target`` cannot encode.
    """
    mapping = np.full(len(source), -1, dtype=np.int64)
    for token, index in source.token_to_idx.items():
        mapping[index] = target.token_to_idx.get(token, -1)
    missing: dict[str, None] = {}
    for text in texts:
        for word in target.unknown_words(text):
            missing.setdefault(word)
    if missing:
        raise VocabularyError(
            "the model's vocabulary cannot encode "
            f"{', '.join(repr(w) for w in missing)} (used by questions of the dataset)"
        )
    return mapping
