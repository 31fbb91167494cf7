"""Counting metrics of ``ane eval-vqa``: accuracies (overall and grouped), confusion counts
and precision/recall/F1. The distances to the relation thresholds are in
:mod:`vqa.evaluation.boundary`."""

from __future__ import annotations

from typing import Any

import numpy as np


def accuracy(correct: np.ndarray) -> dict[str, Any]:
    """``{"acc", "n"}`` of a boolean array (acc None when empty)."""
    return {
        "acc": round(float(correct.mean()), 5) if correct.size else None,
        "n": int(correct.size),
    }


def confusion(pred: np.ndarray, true: np.ndarray) -> dict[str, int]:
    """TP/FP/FN/TN of boolean predictions (positive = True)."""
    pred, true = pred.astype(bool), true.astype(bool)
    return {
        "tp": int((pred & true).sum()),
        "fp": int((pred & ~true).sum()),
        "fn": int((~pred & true).sum()),
        "tn": int((~pred & ~true).sum()),
    }


def precision_recall_f1(pred: np.ndarray, true: np.ndarray) -> dict[str, Any]:
    """Precision, recall and F1 of boolean ``pred`` against ``true``, with the counts."""
    c = confusion(pred, true)
    precision = c["tp"] / (c["tp"] + c["fp"]) if c["tp"] + c["fp"] else None
    recall = c["tp"] / (c["tp"] + c["fn"]) if c["tp"] + c["fn"] else None
    f1 = None
    if precision is not None and recall is not None:
        f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    r5 = lambda x: None if x is None else round(x, 5)  # noqa: E731
    return {
        "precision": r5(precision),
        "recall": r5(recall),
        "f1": r5(f1),
        **c,
        "true_rate": r5(float(true.mean())) if true.size else None,
        "pred_rate": r5(float(pred.mean())) if pred.size else None,
    }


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
