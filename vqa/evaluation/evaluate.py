"""Evaluating a VQA checkpoint on a dataset split (``ane eval-vqa``): the report.

Metrics (defined in ``docs/vqa_model.md``): accuracy overall and per family, hops, relation set
and (anchor, target) colour pair, against the majority-answer baseline (each family's majority
answer on the file's train split); the yes/no confusion table; flip detection on the file's
consecutive-frame transitions (every row with ``answer_next >= 0`` is answered on frame t and,
for the same question, on frame t+1 = the episode's next frame: a flip is predicted when the
two predictions differ and true when the two ground-truth answers differ); and the distance of
each question's object pairs to the relation thresholds, to see what limits the errors
(:mod:`vqa.evaluation.boundary`). This module reads the checkpoint and the file and assembles
the report: the predictions come from :mod:`vqa.evaluation.predict` (whose names this module
re-exports), the metric families from the pure functions of :mod:`vqa.evaluation.scores`, the
counts from :mod:`vqa.evaluation.metrics`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from curiosity.errors import InputError
from vqa.dataset.torch_data import FrameQADataset
from vqa.evaluation.boundary import row_boundary, triple_table
from vqa.evaluation.config import EXECUTORS
from vqa.evaluation.predict import (
    position_errors,
    predict_pairs,
    predict_pairs_from_positions,
    predict_rows,
)
from vqa.evaluation.scores import (
    Rows,
    accuracy_scores,
    boundary_scores,
    confusion_scores,
    flip_scores,
    majority_answers,
)

__all__ = [
    "EXECUTORS",
    "evaluate",
    "predict_pairs",
    "position_errors",
    "predict_pairs_from_positions",
    "predict_rows",
    "write_report",
]


def _read_file(path: str | Path) -> dict[str, Any]:
    from vqa.dataset.format import open_dataset, read_json_attr

    with open_dataset(path) as f:
        return {
            "positions": f["positions"][()],
            "episode": f["episode"][()],
            "step": f["step"][()],
            "split": f["split"][()],
            "frame_rows": f["frame_rows"][()],
            "row_question": f["qa/question"][()],
            "row_answer": f["qa/answer"][()],
            "texts": [t.decode("utf-8").rstrip("\0") for t in f["questions/text"][()]],
            "q_family": f["questions/family"][()],
            "q_hops": f["questions/hops"][()],
            "q_program": f["questions/program"][()],
            "q_heldout": f["questions/heldout"][()],
            "programs": [p.decode() if isinstance(p, bytes) else str(p) for p in f["programs"][()]],
            "families": read_json_attr(f, "families"),
        }


def _transitions(
    ds: FrameQADataset, info: dict[str, Any], data: str | Path
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row its frame; which rows have a next-frame answer; the next frame of those.

    Raises:
        ValueError: A row's next frame is not its episode's next step.
    """
    row_frame = np.repeat(ds.frames, np.diff(ds.row_offsets))
    has_next = ds.row_answer_next >= 0
    nxt = row_frame[has_next] + 1
    ok = (info["episode"][nxt] == info["episode"][row_frame[has_next]]) & (
        info["step"][nxt] == info["step"][row_frame[has_next]] + 1
    )
    if not ok.all():
        raise InputError(f"{data}: a row's next frame is not its episode's next step")
    return row_frame, has_next, nxt


def _load_model(checkpoint: str | Path, executor: str, device: str) -> tuple[dict[str, Any], Any]:
    """The checkpoint and its model, checked to answer with ``executor``."""
    from vqa.training.checkpoint import load_checkpoint, model_from_checkpoint

    ckpt = load_checkpoint(checkpoint)
    model = model_from_checkpoint(ckpt, device)
    if executor == "positions" and model.position_head is None:
        raise InputError(
            f"{checkpoint} has no position head (trained without --aux-positions), "
            "so it cannot answer with --executor positions"
        )
    return ckpt, model


def _load_split(
    data: str | Path, split: str, families: Sequence[str] | None, model: Any
) -> tuple[FrameQADataset, dict[str, Any]]:
    """The split's rows and the file's arrays, checked against the model."""
    ds = FrameQADataset(data, split=split, families=families)
    if ds.resolution != model.image_size:
        raise InputError(
            f"{data} has {ds.resolution}x{ds.resolution} frames; the model was "
            f"trained on {model.image_size}x{model.image_size}"
        )
    if not ds.num_rows:
        raise InputError(f"{data} has no {split} rows of {list(families or ds.families)}")
    return ds, _read_file(data)


def _tokens(ds: FrameQADataset, info: dict[str, Any], vocab_json: Any) -> torch.Tensor:
    """The split's question tokens in the model's vocabulary (``vocab_json``), which may differ
    from the file's (unknown words are named, see :func:`~vqa.training.checkpoint.token_map`)."""
    from vqa.training.checkpoint import token_map
    from vqa.vocab import UNK, Vocabulary

    vocab = Vocabulary.from_json(vocab_json)
    data_vocab = Vocabulary.from_json(ds.vocab_json)
    if dict(data_vocab.token_to_idx) == dict(vocab.token_to_idx):
        return ds.tokens
    used = np.unique(ds.row_question)
    mapping = token_map(data_vocab, vocab, [info["texts"][q] for q in used])
    return torch.from_numpy(np.where(mapping[ds.tokens] < 0, UNK, mapping[ds.tokens]))


def _predict(
    model: Any,
    images: Any,
    jobs: tuple[np.ndarray, np.ndarray],
    answer_with: Any,
    *,
    executor: str,
    batch_frames: int,
    device: str,
    progress: bool,
) -> np.ndarray:
    """Answers (1 = yes) of ``jobs`` (frames, questions): by the model with ``answer_with`` the
    tokens, or by the executor on the predicted positions with ``answer_with`` the texts."""
    frames, questions = jobs
    if executor == "positions":
        return predict_pairs_from_positions(
            model,
            images,
            frames,
            questions,
            answer_with,
            batch_frames=batch_frames,
            device=device,
            progress=progress,
        )
    logits = predict_pairs(
        model,
        images,
        frames,
        questions,
        answer_with,
        batch_frames=batch_frames,
        device=device,
        progress=progress,
    )
    return logits.argmax(1)


def _located(
    model: Any,
    images: Any,
    row_frame: np.ndarray,
    positions: np.ndarray,
    batch_frames: int,
    device: str,
) -> dict[str, Any] | None:
    """The position head's errors on the rows' frames (None: the model has no head)."""
    if model.position_head is None:
        return None
    frames = np.unique(row_frame)
    return position_errors(
        model, images, frames, positions, batch_frames=batch_frames, device=device
    )


def _majority(info: dict[str, Any]) -> dict[int, int]:
    """Each family's majority answer on the file's train split."""
    return majority_answers(
        info["split"],
        info["frame_rows"],
        info["row_question"],
        info["row_answer"],
        info["q_family"],
        len(info["families"]),
    )


def _rows(
    ds: FrameQADataset,
    info: dict[str, Any],
    majority: dict[int, int],
    answers: np.ndarray,
    transitions: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> Rows:
    """The evaluated rows (:class:`~vqa.evaluation.scores.Rows`) of the predictions ``answers``
    (the rows' on their frames, then the transitions' on the next frames; ``transitions``:
    :func:`_transitions`)."""
    row_frame, has_next, nxt = transitions
    q = ds.row_question
    family_index = info["q_family"][q]
    family = np.array(info["families"])[family_index]
    table, relation_sets, pairs = triple_table(info["programs"])
    program = info["q_program"][q]
    return Rows(
        families=sorted(set(family.tolist()), key=info["families"].index),
        family=family,
        hops=info["q_hops"][q],
        relation_set=np.array(relation_sets)[program],
        colour_pair=np.array(pairs)[program],
        heldout=info["q_heldout"][q],
        answer=ds.row_answer,
        pred=answers[: ds.num_rows],
        majority=np.array([majority[int(k)] for k in family_index]),
        has_next=has_next,
        answer_next=ds.row_answer_next[has_next],
        pred_next=answers[ds.num_rows :],
        geometry=row_boundary(info["positions"], row_frame, table[program]),
        near_next=row_boundary(info["positions"], nxt, table[program[has_next]])["near"],
    )


def evaluate(
    checkpoint: str | Path,
    data: str | Path,
    *,
    split: str = "test",
    families: Sequence[str] | None = None,
    batch_frames: int = 256,
    device: str = "cpu",
    threads: int | None = None,
    show_progress: bool = False,
    executor: str = "model",
) -> dict[str, Any]:
    """Evaluate a checkpoint on one split of a dataset file; returns the JSON-ready report.

    ``executor`` is one of :data:`EXECUTORS`.

    Raises:
        CheckpointError: Bad checkpoint path or file.
        VocabularyError: The model's vocabulary cannot encode the file's questions (names the
            words).
        InputError: No rows of the split/families, frames of another size than the model's,
            an unknown executor or device, threads below 1, or ``executor="positions"`` with a
            model without a position head.
    """
    import h5py

    _check_options(executor, device, threads)
    if threads is not None:
        torch.set_num_threads(threads)
    start = time.perf_counter()
    ckpt, model = _load_model(checkpoint, executor, device)
    ds, info = _load_split(data, split, families, model)
    answer_with = _tokens(ds, info, ckpt["vocab"]) if executor == "model" else info["texts"]
    transitions = _transitions(ds, info, data)
    row_frame, has_next, nxt = transitions
    # every row on its frame, then every transition's question on the next frame
    jobs = (
        np.concatenate([row_frame, nxt]),
        np.concatenate([ds.row_question, ds.row_question[has_next]]),
    )
    with h5py.File(data, "r") as f:
        answers = _predict(
            model,
            f["images"],
            jobs,
            answer_with,
            executor=executor,
            batch_frames=batch_frames,
            device=device,
            progress=show_progress,
        )
        located = _located(model, f["images"], row_frame, info["positions"], batch_frames, device)
    majority = _majority(info)
    rows = _rows(ds, info, majority, answers, transitions)
    report = _header(checkpoint, data, split, executor, ds, info, ckpt, rows, majority)
    report.update(_scores(rows, located), timing=_timing(start, len(jobs[1])))
    return report


def _check_options(executor: str, device: str, threads: int | None) -> None:
    """Refuse an unknown executor or device, or fewer than one thread (before any work)."""
    from vqa.training.config import check_device_name

    if executor not in EXECUTORS:
        raise InputError(f"unknown executor {executor!r}; expected one of {EXECUTORS}")
    check_device_name(device)
    if threads is not None and threads < 1:
        raise InputError(f"threads must be at least 1, got {threads}")


def _scores(rows: Rows, located: dict[str, Any] | None) -> dict[str, Any]:
    """The report's metric families (and the position head's errors, if it has one)."""
    out = {
        "accuracy": accuracy_scores(rows),
        "confusion": confusion_scores(rows),
        "flip": flip_scores(rows),
        "boundary": boundary_scores(rows),
    }
    if located is not None:
        out["positions"] = located
    return out


def _timing(start: float, answered: int) -> dict[str, Any]:
    """How long the evaluation took since ``perf_counter()`` was ``start``."""
    elapsed = time.perf_counter() - start
    return {
        "seconds": round(elapsed, 2),
        "questions_answered": int(answered),
        "answers_per_s": round(answered / elapsed, 1),
        "threads": torch.get_num_threads(),
    }


def _header(
    checkpoint: str | Path,
    data: str | Path,
    split: str,
    executor: str,
    ds: FrameQADataset,
    info: dict[str, Any],
    ckpt: dict[str, Any],
    rows: Rows,
    majority: dict[int, int],
) -> dict[str, Any]:
    """What the report evaluated: the checkpoint, the split and its sizes, the baseline."""
    return {
        "checkpoint": str(checkpoint),
        "data": str(data),
        "split": split,
        "executor": executor,
        "families": rows.families,
        "frames": len(ds),
        "rows": int(ds.num_rows),
        "transitions": int(rows.has_next.sum()),
        "model_kwargs": ckpt["model_kwargs"],
        "train_metrics": {k: v for k, v in ckpt.get("metrics", {}).items() if k != "history"},
        "majority_answer": {
            info["families"][k]: ("yes" if v else "no") for k, v in majority.items()
        },
    }


def write_report(report: dict[str, Any], prefix: str | Path) -> list[Path]:
    """``PREFIX.json``, ``PREFIX.txt`` (the table) and ``PREFIX.png``, written atomically."""
    from curiosity.io.atomic import atomic_output, make_parent
    from vqa.evaluation.report import format_report, plot_report

    prefix = Path(prefix)
    make_parent(prefix)
    paths = [prefix.with_name(prefix.name + ext) for ext in (".json", ".txt", ".png")]
    with atomic_output(paths[0]) as tmp:
        tmp.write_text(json.dumps(report, indent=2) + "\n")
    with atomic_output(paths[1]) as tmp:
        tmp.write_text(format_report(report))
    with atomic_output(paths[2]) as tmp:
        plot_report(report, tmp)
    return paths
