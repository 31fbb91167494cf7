"""Predictions of a VQA model on dataset frames, for ``ane eval-vqa`` and training's
validation: per dataset row (:func:`predict_rows`), or per (frame, question) pair with each
frame and question encoded once (:func:`predict_pairs`), or by the exact question executor on
the positions the model predicts (:func:`predict_pairs_from_positions`). All run in fp32 under
inference mode.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader

from vqa.dataset.torch_data import collate_frames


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
    loader = DataLoader(
        dataset, batch_size=batch_frames, shuffle=False, num_workers=0, collate_fn=collate_frames
    )
    with torch.inference_mode():
        for batch in loader:
            answer = batch["answer"].to(device)
            logits = model(
                batch["image"].to(device), batch["tokens"].to(device), batch["row_image"].to(device)
            ).float()
            loss_sum += float(F.cross_entropy(logits, answer, reduction="sum"))
            preds.append(logits.argmax(1).cpu().numpy())
            probs.append(logits.softmax(1)[:, 1].cpu().numpy())
            answers.append(answer.cpu().numpy())
    n = sum(len(a) for a in answers)
    if not n:
        empty = np.zeros(0, dtype=np.int64)
        return {"pred": empty, "prob": empty.astype(float), "answer": empty, "loss": 0.0}
    return {
        "pred": np.concatenate(preds),
        "prob": np.concatenate(probs),
        "answer": np.concatenate(answers),
        "loss": loss_sum / n,
    }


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
        q_feat = torch.cat(
            [model.encode_questions(q_tokens[i : i + 4096]) for i in range(0, len(q_ids), 4096)]
        )
        chunks = _encoded_frames(model, images, needed, batch_frames, device, progress)
        for k, (start, feat) in enumerate(chunks):
            sel = order[bounds[k] : bounds[k + 1]]
            logits = model.classify(
                feat,
                q_feat[torch.from_numpy(q_index[sel]).to(device)],
                torch.from_numpy(pos[sel] - start).to(device),
            )
            out[sel] = logits.float().cpu().numpy()
    return out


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
        predicted = np.concatenate(
            [model.classifier_positions(features).double().cpu().numpy() for _, features in chunks]
        )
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


def position_errors(
    model: Any,
    images: Any,
    frames: np.ndarray,
    truth: np.ndarray,
    *,
    batch_frames: int = 256,
    device: torch.device | str = "cpu",
    progress: bool = False,
) -> dict[str, Any]:
    """How far the model's predicted positions are from the true ones on ``frames`` (sorted
    frame ids), in centimetres over every object of every frame: of the positions the
    classifier reads (refined, with a glimpse refiner) and, with a refiner, of the coarse head.

    Args:
        truth: ``(frames in the file, objects, >= 2)`` true positions (the file's
            ``positions``; metres).
    """
    device = torch.device(device)
    model.eval()
    read, coarse = [], []
    with torch.inference_mode():
        for _, features in _encoded_frames(model, images, frames, batch_frames, device, progress):
            read.append(model.classifier_positions(features).double().cpu().numpy())
            coarse.append(model.predict_positions(features).double().cpu().numpy())
    true_xy = np.asarray(truth)[frames][..., :2]

    def summary(predicted: list[np.ndarray]) -> dict[str, float]:
        xy = np.concatenate(predicted).reshape(true_xy.shape)
        cm = 100.0 * np.linalg.norm(xy - true_xy, axis=-1).ravel()
        return {
            "mean_cm": round(float(cm.mean()), 4),
            "median_cm": round(float(np.median(cm)), 4),
            "p99_cm": round(float(np.percentile(cm, 99)), 4),
        }

    out: dict[str, Any] = {"frames": int(len(frames)), **summary(read)}
    if getattr(model, "refiner", None) is not None:
        out["coarse"] = summary(coarse)
    return out
