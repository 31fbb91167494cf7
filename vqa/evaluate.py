"""Evaluating a VQA checkpoint on a dataset split (``ane eval-vqa``).

Metrics (defined in ``docs/vqa_model.md``): accuracy overall and per family, hops, relation set
and (anchor, target) colour pair, against the majority-answer baseline (each family's majority
answer on the file's train split); the yes/no confusion table; flip detection on the file's
consecutive-frame transitions (every row with ``answer_next >= 0`` is answered on frame t and,
for the same question, on frame t+1 = the episode's next frame: a flip is predicted when the
two predictions differ and true when the two ground-truth answers differ); and the distance of
each question's object pairs to the relation thresholds, to see what limits the errors.

In this world every colour names exactly one object, so each (anchor colour, relation, target
colour) triple of a program is one pair relation, and an answer is the AND of its program's
triples (one for one-hop, two for two- and three-hop). A row's *margin* is the smallest, over
its triples, 2-D distance (metres) from the target's centre to the boundary of the region where
the relation holds (a disk sector around the anchor: radius 0.7, half-angle acos 0.6 = 53.13
degrees); the *near* flags use the rule's own 3-D distance and cosine.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader

from curiosity.world import RELATION_MAX_DISTANCE, RELATION_MIN_COSINE
from vqa.dataset.torch_data import FrameQADataset, collate_frames
from vqa.eval_metrics import (
    MARGIN_BINS,
    NEAR_COSINE,
    NEAR_DISTANCE,
    accuracy,
    confusion,
    grouped,
    pair_geometry,
    precision_recall_f1,
)


def predict_rows(
    model: Any, dataset: Any, *, batch_frames: int = 256, device: torch.device | str = "cpu"
) -> dict[str, Any]:
    """Predict every row of a :class:`FrameQADataset` (or a Subset of one), in fp32.

    Returns:
        ``pred`` and ``answer`` (int arrays, row order), ``prob`` (P(yes)), mean CE ``loss``.
    """
    device = torch.device(device)
    model.eval()
    preds, probs, answers, loss_sum = [], [], [], 0.0
    loader = DataLoader(dataset, batch_size=batch_frames, shuffle=False, num_workers=0,
                        collate_fn=collate_frames)  # fmt: skip
    with torch.inference_mode():
        for batch in loader:
            answer = batch["answer"].to(device)
            logits = model(batch["image"].to(device), batch["tokens"].to(device),
                           batch["row_image"].to(device)).float()  # fmt: skip
            loss_sum += float(F.cross_entropy(logits, answer, reduction="sum"))
            preds.append(logits.argmax(1).cpu().numpy())
            probs.append(logits.softmax(1)[:, 1].cpu().numpy())
            answers.append(answer.cpu().numpy())
    n = sum(len(a) for a in answers)
    if not n:
        empty = np.zeros(0, dtype=np.int64)
        return {"pred": empty, "prob": empty.astype(float), "answer": empty, "loss": 0.0}
    return {"pred": np.concatenate(preds), "prob": np.concatenate(probs),
            "answer": np.concatenate(answers), "loss": loss_sum / n}  # fmt: skip


def _encoded_frames(
    model: Any,
    images: Any,
    needed: np.ndarray,
    batch_frames: int,
    device: torch.device,
    progress: bool,
) -> Iterator[tuple[int, torch.Tensor]]:
    """``(start, model.encode_images(frames needed[start : start + batch_frames]))`` per chunk
    of the sorted frame ids ``needed``, read from ``images`` (call under inference mode)."""
    from tqdm import tqdm

    chunks = range(0, len(needed), batch_frames)
    for start in tqdm(chunks, disable=not progress, unit="chunk", leave=False):
        block = np.asarray(images[needed[start : start + batch_frames]])
        yield start, model.encode_images(torch.from_numpy(block).permute(0, 3, 1, 2).to(device))


def predict_pairs(
    model: Any,
    images: Any,
    frames: np.ndarray,
    questions: np.ndarray,
    tokens: torch.Tensor,
    *,
    batch_frames: int = 256,
    device: torch.device | str = "cpu",
    progress: bool = False,
) -> np.ndarray:
    """Logits ``(n, answers)`` of question ``questions[i]`` on frame ``frames[i]``.

    Each distinct question is encoded once, each distinct frame once (in chunks of
    ``batch_frames`` frames read from ``images``, an ``(N, H, W, 3)`` array or h5py dataset).
    """
    device = torch.device(device)
    model.eval()
    out = np.zeros((len(frames), model.kwargs["num_answers"]), dtype=np.float32)
    if not len(frames):
        return out
    q_ids, q_index = np.unique(questions, return_inverse=True)
    needed, pos = np.unique(frames, return_inverse=True)
    order = np.argsort(pos, kind="stable")
    bounds = np.searchsorted(pos[order], np.arange(0, len(needed) + batch_frames, batch_frames))
    with torch.inference_mode():
        q_tokens = tokens[torch.from_numpy(q_ids)].to(device)
        q_feat = torch.cat([model.encode_questions(q_tokens[i : i + 4096])
                            for i in range(0, len(q_ids), 4096)])  # fmt: skip
        chunks = _encoded_frames(model, images, needed, batch_frames, device, progress)
        for k, (start, feat) in enumerate(chunks):
            sel = order[bounds[k] : bounds[k + 1]]
            logits = model.classify(feat, q_feat[torch.from_numpy(q_index[sel]).to(device)],
                                    torch.from_numpy(pos[sel] - start).to(device))  # fmt: skip
            out[sel] = logits.float().cpu().numpy()
    return out


EXECUTORS: tuple[str, ...] = ("model", "positions")
"""How ``evaluate`` answers: ``model`` (the network's answer head) or ``positions`` (the exact
question executor on the positions its position head predicts, as
:class:`vqa.answerer.PositionAnswerer`)."""


def predict_pairs_from_positions(
    model: Any,
    images: Any,
    frames: np.ndarray,
    questions: np.ndarray,
    texts: Sequence[str],
    *,
    batch_frames: int = 256,
    device: torch.device | str = "cpu",
    progress: bool = False,
) -> np.ndarray:
    """Answers ``(n,)`` (1 = yes) of question ``questions[i]`` (an index into ``texts``) on
    frame ``frames[i]``, by the exact executor on the positions the model predicts.

    Raises:
        ValueError: The model has no position head (from ``predict_positions``).
    """
    from curiosity.lang.compiled import compile_questions
    from curiosity.lang.parser import parse_question

    device = torch.device(device)
    model.eval()
    out = np.zeros(len(frames), dtype=np.int64)
    if not len(frames):
        return out
    needed, pos = np.unique(frames, return_inverse=True)
    with torch.inference_mode():
        chunks = _encoded_frames(model, images, needed, batch_frames, device, progress)
        predicted = np.concatenate([model.predict_positions(features).double().cpu().numpy()
                                    for _, features in chunks])  # fmt: skip
    predicted = predicted.reshape(len(needed), -1, 2)
    q_ids, q_index = np.unique(questions, return_inverse=True)
    order = np.argsort(q_index, kind="stable")
    step = 2048
    bounds = np.searchsorted(q_index[order], np.arange(0, len(q_ids) + step, step))
    for k, start in enumerate(range(0, len(q_ids), step)):
        compiled = compile_questions(
            [parse_question(texts[q]) for q in q_ids[start : start + step]]
        )
        sel = order[bounds[k] : bounds[k + 1]]
        used, inverse = np.unique(pos[sel], return_inverse=True)
        answers = compiled.answer(predicted[used])  # (frames used, questions of the chunk)
        out[sel] = answers[inverse, q_index[sel] - start]
    return out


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


def _triple_arrays(programs: Sequence[str]) -> tuple[np.ndarray, list[str], list[str]]:
    """Per program: ``(P, 2, 3)`` object/relation indices of up to two triples (-1: none), the
    relation-set key and the colour pair of its first triple."""
    from curiosity.lang.program import Program
    from curiosity.lang.relations import RELATIONS
    from curiosity.lang.scene import COLORS

    table = np.full((len(programs), 2, 3), -1, dtype=np.int64)
    relsets, pairs = [], []
    for p, text in enumerate(programs):
        triples = Program.from_json(text).relation_triples()
        for j, (a, r, t) in enumerate(triples[:2]):
            table[p, j] = (COLORS.index(a), RELATIONS.index(r), COLORS.index(t))
        relsets.append("+".join(sorted({r for _, r, _ in triples})) or "none")
        pairs.append(f"{triples[0][0]}/{triples[0][2]}" if triples else "none")
    return table, relsets, pairs


def _boundary(info: dict[str, Any], frames: np.ndarray, table: np.ndarray) -> dict[str, np.ndarray]:
    """Per row: min margin and near flags over the row's triples (``table``: ``(n, 2, 3)``)."""
    n = len(frames)
    margin = np.full(n, np.inf)
    near_d = np.zeros(n, dtype=bool)
    near_c = np.zeros(n, dtype=bool)
    for j in range(table.shape[1]):
        ok = (table[:, j, 0] >= 0) & (table[:, j, 0] != table[:, j, 2])
        g = pair_geometry(info["positions"], frames[ok], table[ok, j, 0], table[ok, j, 1],
                          table[ok, j, 2])  # fmt: skip
        margin[ok] = np.minimum(margin[ok], g["margin"])
        near_d[ok] |= np.abs(g["dist"] - RELATION_MAX_DISTANCE) < NEAR_DISTANCE
        near_c[ok] |= np.abs(g["cos"] - RELATION_MIN_COSINE) < NEAR_COSINE
    return {"margin": margin, "near_distance": near_d, "near_angle": near_c,
            "near": near_d | near_c}  # fmt: skip


def _boundary_report(correct: np.ndarray, geo: dict[str, np.ndarray]) -> dict[str, Any]:
    wrong = ~correct
    frac = lambda m: round(float(m.mean()), 5) if m.size else None  # noqa: E731
    bins = []
    for lo, hi in zip(MARGIN_BINS, MARGIN_BINS[1:], strict=False):
        m = (geo["margin"] >= lo) & (geo["margin"] < hi)
        bins.append({"lo": lo, "hi": None if hi == float("inf") else hi, **accuracy(correct[m])})
    return {
        "errors": int(wrong.sum()),
        "errors_near_distance": frac(geo["near_distance"][wrong]),
        "errors_near_angle": frac(geo["near_angle"][wrong]),
        "errors_near_any": frac(geo["near"][wrong]),
        "rows_near_any": frac(geo["near"]),
        "acc_near": accuracy(correct[geo["near"]])["acc"],
        "acc_far": accuracy(correct[~geo["near"]])["acc"],
        "errors_margin_below_0.02": frac(geo["margin"][wrong] < 0.02),
        "rows_margin_below_0.02": frac(geo["margin"] < 0.02),
        "margin_bins": bins,
    }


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
    from vqa.checkpoint import load_checkpoint, model_from_checkpoint, token_map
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

    row_frame = np.repeat(ds.frames, np.diff(ds.row_offsets))
    has_next = ds.row_answer_next >= 0
    nxt = row_frame[has_next] + 1
    ok = (info["episode"][nxt] == info["episode"][row_frame[has_next]]) & (
        info["step"][nxt] == info["step"][row_frame[has_next]] + 1
    )
    if not ok.all():
        raise ValueError(f"{data}: a row's next frame is not its episode's next step")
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
            pred_all = predict_pairs(model, f["images"], jobs_frame, jobs_q, tokens,
                                     batch_frames=batch_frames, device=device,
                                     progress=show_progress).argmax(1)  # fmt: skip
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
    table, relsets, pairs = _triple_arrays(info["programs"])
    prog = info["q_program"][q]
    relset = np.array(relsets)[prog]
    pair = np.array(pairs)[prog]
    geo = _boundary(info, row_frame, table[prog])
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
    next_geo = _boundary(info, nxt, table[prog[has_next]])
    for name in report["families"]:
        mask = fam_names == name
        per_relation[name] = grouped(relset[mask], correct[mask])
        if name == "one_hop":
            per_pair[name] = grouped(pair[mask], correct[mask])
        per_conf[name] = confusion(pred[mask], answer[mask])
        fm = mask[has_next]
        per_flip[name] = precision_recall_f1(flip_pred[fm], flip_true[fm])
        per_boundary[name] = _boundary_report(correct[mask], {k: v[mask] for k, v in geo.items()})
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
    elapsed = time.perf_counter() - start
    report["timing"] = {"seconds": round(elapsed, 2), "questions_answered": int(len(jobs_q)),
                        "answers_per_s": round(len(jobs_q) / elapsed, 1),
                        "threads": torch.get_num_threads()}  # fmt: skip
    return report


def write_report(report: dict[str, Any], prefix: str | Path) -> list[Path]:
    """``PREFIX.json``, ``PREFIX.txt`` (the table) and ``PREFIX.png``, written atomically."""
    from curiosity.io.atomic import atomic_output
    from vqa.eval_report import format_report, plot_report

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
