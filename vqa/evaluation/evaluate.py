"""Evaluating a VQA checkpoint on a dataset split (``ane eval-vqa``): the report.

Metrics (defined in ``docs/vqa_model.md``): accuracy overall and per family, hops, relation set
and (anchor, target) colour pair, against the majority-answer baseline (each family's majority
answer on the file's train split); the yes/no confusion table; flip detection on the file's
consecutive-frame transitions (every row with ``answer_next >= 0`` is answered on frame t and,
for the same question, on frame t+1 = the episode's next frame: a flip is predicted when the
two predictions differ and true when the two ground-truth answers differ); and the distance of
each question's object pairs to the relation thresholds, to see what limits the errors
(:mod:`vqa.evaluation.boundary`). The predictions come from :mod:`vqa.evaluation.predict`
(whose names this module re-exports), the counts from :mod:`vqa.evaluation.metrics`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from vqa.dataset.torch_data import FrameQADataset
from vqa.evaluation.boundary import (
    NEAR_COSINE,
    NEAR_DISTANCE,
    boundary_report,
    row_boundary,
    triple_table,
)
from vqa.evaluation.metrics import accuracy, confusion, grouped, precision_recall_f1
from vqa.evaluation.predict import (
    EXECUTORS,
    position_errors,
    predict_pairs,
    predict_pairs_from_positions,
    predict_rows,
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
            "positions": f["positions"][()], "episode": f["episode"][()], "step": f["step"][()],
            "split": f["split"][()], "frame_rows": f["frame_rows"][()],
            "row_question": f["qa/question"][()], "row_answer": f["qa/answer"][()],
            "texts": [t.decode("utf-8").rstrip("\0") for t in f["questions/text"][()]],
            "q_family": f["questions/family"][()], "q_hops": f["questions/hops"][()],
            "q_program": f["questions/program"][()], "q_heldout": f["questions/heldout"][()],
            "programs": [p.decode() if isinstance(p, bytes) else str(p) for p in f["programs"][()]],
            "families": read_json_attr(f, "families"),
        }  # fmt: skip


def _majority(info: dict[str, Any]) -> dict[int, int]:
    """Each family's majority answer on the train split (1 = yes; yes when it has no rows)."""
    row_frame = np.repeat(np.arange(info["split"].size), np.diff(info["frame_rows"]))
    train = info["split"][row_frame] == 0
    fam = info["q_family"][info["row_question"]]
    out = {}
    for k in range(len(info["families"])):
        answers = info["row_answer"][train & (fam == k)]
        out[k] = int(answers.mean() >= 0.5) if answers.size else 1
    return out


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
        raise ValueError(f"{data}: a row's next frame is not its episode's next step")
    return row_frame, has_next, nxt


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
        ValueError: No rows of the split/families, frames of another size than the model's,
            an unknown executor, or ``executor="positions"`` with a model without a position
            head.
    """
    from vqa.training.checkpoint import load_checkpoint, model_from_checkpoint, token_map
    from vqa.vocab import UNK, Vocabulary

    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; expected one of {EXECUTORS}")
    if threads is not None:
        torch.set_num_threads(threads)
    start = time.perf_counter()
    ckpt = load_checkpoint(checkpoint)
    model = model_from_checkpoint(ckpt, device)
    if executor == "positions" and model.position_head is None:
        raise ValueError(
            f"{checkpoint} has no position head (trained without --aux-positions), "
            "so it cannot answer with --executor positions"
        )
    vocab = Vocabulary.from_json(ckpt["vocab"])
    ds = FrameQADataset(data, split=split, families=families)
    if ds.resolution != model.image_size:
        raise ValueError(f"{data} has {ds.resolution}x{ds.resolution} frames; the model was "
                         f"trained on {model.image_size}x{model.image_size}")  # fmt: skip
    if not ds.num_rows:
        raise ValueError(f"{data} has no {split} rows of {list(families or ds.families)}")
    info = _read_file(data)
    tokens = ds.tokens
    data_vocab = Vocabulary.from_json(ds.vocab_json)
    if executor == "model" and dict(data_vocab.token_to_idx) != dict(vocab.token_to_idx):
        used = np.unique(ds.row_question)
        mapping = token_map(data_vocab, vocab, [info["texts"][q] for q in used])
        tokens = torch.from_numpy(np.where(mapping[tokens] < 0, UNK, mapping[tokens]))

    row_frame, has_next, nxt = _transitions(ds, info, data)
    jobs_frame = np.concatenate([row_frame, nxt])
    jobs_q = np.concatenate([ds.row_question, ds.row_question[has_next]])
    import h5py

    with h5py.File(data, "r") as f:
        if executor == "positions":
            pred_all = predict_pairs_from_positions(
                model,
                f["images"],
                jobs_frame,
                jobs_q,
                info["texts"],
                batch_frames=batch_frames,
                device=device,
                progress=show_progress,
            )
        else:
            logits = predict_pairs(
                model,
                f["images"],
                jobs_frame,
                jobs_q,
                tokens,
                batch_frames=batch_frames,
                device=device,
                progress=show_progress,
            )
            pred_all = logits.argmax(1)
        located = None
        if model.position_head is not None:
            located = position_errors(model, f["images"], np.unique(row_frame), info["positions"],
                                      batch_frames=batch_frames, device=device)  # fmt: skip
    m = ds.num_rows
    pred, pred_next = pred_all[:m], pred_all[m:]
    answer = ds.row_answer
    correct = pred == answer
    q = ds.row_question
    fam_idx = info["q_family"][q]
    fam_names = np.array(info["families"])[fam_idx]
    hops = info["q_hops"][q]
    majority = _majority(info)
    base_correct = answer == np.array([majority[int(k)] for k in fam_idx])
    table, relsets, pairs = triple_table(info["programs"])
    prog = info["q_program"][q]
    relset = np.array(relsets)[prog]
    pair = np.array(pairs)[prog]
    geo = row_boundary(info["positions"], row_frame, table[prog])
    report: dict[str, Any] = {
        "checkpoint": str(checkpoint), "data": str(data), "split": split, "executor": executor,
        "families": sorted(set(fam_names.tolist()), key=info["families"].index),
        "frames": len(ds), "rows": int(m), "transitions": int(has_next.sum()),
        "model_kwargs": ckpt["model_kwargs"],
        "train_metrics": {k: v for k, v in ckpt.get("metrics", {}).items() if k != "history"},
        "majority_answer": {info["families"][k]: ("yes" if v else "no")
                            for k, v in majority.items()},
    }  # fmt: skip
    per_relation, per_pair, per_conf, per_flip, per_boundary = {}, {}, {}, {}, {}
    flip_true = answer[has_next] != ds.row_answer_next[has_next]
    flip_pred = pred[has_next] != pred_next
    next_geo = row_boundary(info["positions"], nxt, table[prog[has_next]])
    for name in report["families"]:
        mask = fam_names == name
        per_relation[name] = grouped(relset[mask], correct[mask])
        if name == "one_hop":
            per_pair[name] = grouped(pair[mask], correct[mask])
        per_conf[name] = confusion(pred[mask], answer[mask])
        fm = mask[has_next]
        per_flip[name] = precision_recall_f1(flip_pred[fm], flip_true[fm])
        per_boundary[name] = boundary_report(correct[mask], {k: v[mask] for k, v in geo.items()})
    flip_wrong = flip_pred != flip_true
    near_either = geo["near"][has_next] | next_geo["near"]
    report["accuracy"] = {
        "overall": accuracy(correct), "majority_baseline": accuracy(base_correct)["acc"],
        "per_family": grouped(fam_names, correct, base_correct),
        "per_hops": grouped(hops, correct, base_correct),
        "per_relation": per_relation, "per_colour_pair": per_pair,
    }  # fmt: skip
    heldout = info["q_heldout"][q]
    if heldout.any():
        report["accuracy"]["heldout"] = grouped(np.where(heldout, "heldout", "seen"), correct)
    report["confusion"] = {"overall": confusion(pred, answer), "per_family": per_conf}
    report["flip"] = {
        "overall": precision_recall_f1(flip_pred, flip_true), "per_family": per_flip,
        "false_flips_per_transition": round(float((flip_pred & ~flip_true).mean()), 5)
        if flip_pred.size else None,
        "errors_near_any": round(float(near_either[flip_wrong].mean()), 5)
        if flip_wrong.any() else None,
        "transitions_near_any": round(float(near_either.mean()), 5) if near_either.size else None,
    }  # fmt: skip
    report["boundary"] = {"near_distance": NEAR_DISTANCE, "near_cosine": NEAR_COSINE,
                          "per_family": per_boundary}  # fmt: skip
    if located is not None:
        report["positions"] = located
    elapsed = time.perf_counter() - start
    report["timing"] = {"seconds": round(elapsed, 2), "questions_answered": int(len(jobs_q)),
                        "answers_per_s": round(len(jobs_q) / elapsed, 1),
                        "threads": torch.get_num_threads()}  # fmt: skip
    return report


def write_report(report: dict[str, Any], prefix: str | Path) -> list[Path]:
    """``PREFIX.json``, ``PREFIX.txt`` (the table) and ``PREFIX.png``, written atomically."""
    from curiosity.io.atomic import atomic_output
    from vqa.evaluation.report import format_report, plot_report

    prefix = Path(prefix)
    prefix.parent.mkdir(parents=True, exist_ok=True)
    paths = [prefix.with_name(prefix.name + ext) for ext in (".json", ".txt", ".png")]
    with atomic_output(paths[0]) as tmp:
        tmp.write_text(json.dumps(report, indent=2) + "\n")
    with atomic_output(paths[1]) as tmp:
        tmp.write_text(format_report(report))
    with atomic_output(paths[2]) as tmp:
        plot_report(report, tmp)
    return paths
