"""Metric helpers of ``ane eval-vqa``: the distance of a question's object pairs to the
relation thresholds, grouped accuracies, confusion counts and precision/recall/F1.

The object pairs a question is about are its program's relation triples
(:meth:`curiosity.lang.program.Program.relation_triples`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

NEAR_DISTANCE = 0.02
"""A pair is *near the distance threshold* when ``|distance - 0.7| < NEAR_DISTANCE``."""
NEAR_COSINE = 0.03
"""A pair is *near the angle threshold* when ``|cos - 0.6| < NEAR_COSINE``."""
MARGIN_BINS = (0.0, 0.005, 0.01, 0.02, 0.05, 0.1, math.inf)
"""Bins (metres) of the accuracy-versus-margin table."""


def sector_margin(d: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Distance (2-D) from points ``d`` (``(n, 2)``, target minus anchor) to the boundary of
    the sector ``{|d| <= 0.7, cos(d, axis) >= 0.6}`` around the origin; ``axis`` is ``(n, 2)``."""
    from curiosity.lang.relations import RELATION_MAX_DISTANCE as R
    from curiosity.lang.relations import RELATION_MIN_COSINE as C

    sin = math.sqrt(1 - C * C)
    r = np.linalg.norm(d, axis=1)
    cos = np.einsum("ij,ij->i", d, axis) / np.maximum(r, 1e-12)
    best = np.full(len(d), np.inf)
    for sign in (1.0, -1.0):
        edge = np.stack([axis[:, 0] * C - sign * axis[:, 1] * sin,
                         sign * axis[:, 0] * sin + axis[:, 1] * C], axis=1) * R  # fmt: skip
        t = np.clip(np.einsum("ij,ij->i", d, edge) / (R * R), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(d - t[:, None] * edge, axis=1))
    return np.where(cos >= C, np.minimum(best, np.abs(r - R)), best)


def pair_geometry(
    positions: np.ndarray,
    frames: np.ndarray,
    anchor: np.ndarray,
    relation: np.ndarray,
    target: np.ndarray,
) -> dict[str, np.ndarray]:
    """For each (frame, anchor object, relation index, target object): the 3-D centre distance
    and cosine exactly as the relation rule computes them, and the 2-D :func:`sector_margin`."""
    from curiosity.lang.relations import RELATION_VECTORS, RELATIONS

    axes = np.array([RELATION_VECTORS[r] for r in RELATIONS])[relation]
    d = positions[frames, target].astype(np.float64) - positions[frames, anchor]
    dist = np.linalg.norm(d, axis=1)
    cos = np.einsum("ij,ij->i", d, axes) / np.maximum(dist, 1e-12)
    return {"dist": dist, "cos": cos, "margin": sector_margin(d[:, :2], axes[:, :2])}


def accuracy(correct: np.ndarray) -> dict[str, Any]:
    """``{"acc", "n"}`` of a boolean array (acc None when empty)."""
    return {
        "acc": round(float(correct.mean()), 5) if correct.size else None,
        "n": int(correct.size),
    }


def confusion(pred: np.ndarray, true: np.ndarray) -> dict[str, int]:
    """TP/FP/FN/TN of boolean predictions (positive = True)."""
    pred, true = pred.astype(bool), true.astype(bool)
    return {"tp": int((pred & true).sum()), "fp": int((pred & ~true).sum()),
            "fn": int((~pred & true).sum()), "tn": int((~pred & ~true).sum())}  # fmt: skip


def precision_recall_f1(pred: np.ndarray, true: np.ndarray) -> dict[str, Any]:
    """Precision, recall and F1 of boolean ``pred`` against ``true``, with the counts."""
    c = confusion(pred, true)
    precision = c["tp"] / (c["tp"] + c["fp"]) if c["tp"] + c["fp"] else None
    recall = c["tp"] / (c["tp"] + c["fn"]) if c["tp"] + c["fn"] else None
    f1 = None
    if precision is not None and recall is not None:
        f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    r5 = lambda x: None if x is None else round(x, 5)  # noqa: E731
    return {"precision": r5(precision), "recall": r5(recall), "f1": r5(f1), **c,
            "true_rate": r5(float(true.mean())) if true.size else None,
            "pred_rate": r5(float(pred.mean())) if pred.size else None}  # fmt: skip


def grouped(
    keys: np.ndarray, correct: np.ndarray, extra: np.ndarray | None = None
) -> dict[str, Any]:
    """Accuracy per distinct key (sorted); ``extra``: the majority baseline's correctness."""
    out = {}
    for key in sorted(set(keys.tolist())):
        mask = keys == key
        out[str(key)] = accuracy(correct[mask])
        if extra is not None:
            out[str(key)]["majority_acc"] = accuracy(extra[mask])["acc"]
    return out
