"""The metric families of an ``ane eval-vqa`` report, as pure functions of the evaluated rows
(:class:`Rows`: arrays, no model, no file), in the style of :mod:`curiosity.experiments.stats`.

* :func:`majority_answers`: each family's majority answer on the train split (the baseline);
* :func:`accuracy_scores`: accuracy overall and per family, hops, relation set, (anchor,
  target) colour pair and held-out triples, against that baseline;
* :func:`confusion_scores`: the yes/no confusion counts;
* :func:`flip_scores`: flip detection on consecutive frames (precision, recall, F1, false flips,
  how many errors sit near a relation threshold);
* :func:`boundary_scores`: accuracy against the distance to the relation thresholds
  (:mod:`vqa.evaluation.boundary`).

The counts themselves are :mod:`vqa.evaluation.metrics`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from vqa.evaluation.boundary import NEAR_COSINE, NEAR_DISTANCE, boundary_report
from vqa.evaluation.metrics import accuracy, confusion, grouped, precision_recall_f1


@dataclass(frozen=True)
class Rows:
    """The evaluated rows of one split: one entry per row, or per transition (a row whose
    question was also answered on the episode's next frame) for the ``*_next`` arrays."""

    families: list[str]
    """The families present, in the file's order (the report's order)."""
    family: np.ndarray
    """Each row's family name."""
    hops: np.ndarray
    """Each row's hop count."""
    relation_set: np.ndarray
    """Each row's program's relations (a string)."""
    colour_pair: np.ndarray
    """Each row's program's (anchor, target) colours (a string)."""
    heldout: np.ndarray
    """Whether each row's question uses a held-out triple."""
    answer: np.ndarray
    """The true answers (1 = yes)."""
    pred: np.ndarray
    """The predicted answers."""
    majority: np.ndarray
    """Each row's family's majority answer (:func:`majority_answers`)."""
    has_next: np.ndarray
    """Which rows are transitions."""
    answer_next: np.ndarray
    """Per transition: the true answer on the next frame."""
    pred_next: np.ndarray
    """Per transition: the predicted answer on the next frame."""
    geometry: dict[str, np.ndarray]
    """Per row: its pairs against the thresholds (:func:`~vqa.evaluation.boundary.row_boundary`)."""
    near_next: np.ndarray
    """Per transition: whether a pair is near a threshold on the next frame."""

    @property
    def correct(self) -> np.ndarray:
        """Which predictions are right."""
        return np.asarray(self.pred == self.answer)

    @property
    def flip_true(self) -> np.ndarray:
        """Per transition: whether the true answer changes."""
        return np.asarray(self.answer[self.has_next] != self.answer_next)

    @property
    def flip_pred(self) -> np.ndarray:
        """Per transition: whether the predicted answer changes."""
        return np.asarray(self.pred[self.has_next] != self.pred_next)


def majority_answers(
    split: np.ndarray,
    frame_rows: np.ndarray,
    row_question: np.ndarray,
    row_answer: np.ndarray,
    question_family: np.ndarray,
    families: int,
) -> dict[int, int]:
    """Each family's majority answer on the train split (1 = yes; yes when it has no rows).

    Args:
        split: Each frame's split (0 = train).
        frame_rows: The frames' row offsets (``frames + 1`` of them).
        row_question: Each row's question index.
        row_answer: Each row's answer.
        question_family: Each question's family index.
        families: How many families there are.

    Example:
        >>> majority_answers(np.array([0, 1]), np.array([0, 2, 3]), np.array([0, 0, 0]),
        ...                  np.array([0, 0, 1]), np.array([0]), 2)
        {0: 0, 1: 1}
    """
    row_frame = np.repeat(np.arange(split.size), np.diff(frame_rows))
    train = split[row_frame] == 0
    family = question_family[row_question]
    out = {}
    for k in range(families):
        answers = row_answer[train & (family == k)]
        out[k] = int(answers.mean() >= 0.5) if answers.size else 1
    return out


def accuracy_scores(rows: Rows) -> dict[str, Any]:
    """Accuracy overall, against the majority baseline, per family, hops, relation set,
    one-hop colour pair and (when the split has any) held-out triples."""
    correct = rows.correct
    base_correct = rows.answer == rows.majority
    per_relation, per_pair = {}, {}
    for name in rows.families:
        mask = rows.family == name
        per_relation[name] = grouped(rows.relation_set[mask], correct[mask])
        if name == "one_hop":
            per_pair[name] = grouped(rows.colour_pair[mask], correct[mask])
    out = {
        "overall": accuracy(correct),
        "majority_baseline": accuracy(base_correct)["acc"],
        "per_family": grouped(rows.family, correct, base_correct),
        "per_hops": grouped(rows.hops, correct, base_correct),
        "per_relation": per_relation,
        "per_colour_pair": per_pair,
    }
    if rows.heldout.any():
        out["heldout"] = grouped(np.where(rows.heldout, "heldout", "seen"), correct)
    return out


def confusion_scores(rows: Rows) -> dict[str, Any]:
    """The yes/no confusion counts, overall and per family."""
    per_family = {}
    for name in rows.families:
        mask = rows.family == name
        per_family[name] = confusion(rows.pred[mask], rows.answer[mask])
    return {"overall": confusion(rows.pred, rows.answer), "per_family": per_family}


def _rate(values: np.ndarray) -> float | None:
    return round(float(values.mean()), 5) if values.size else None


def flip_scores(rows: Rows) -> dict[str, Any]:
    """Flip detection: a flip is predicted when the two predictions of a transition differ and
    true when its two true answers do; precision, recall and F1 overall and per family, false
    flips per transition, and the share of flip errors (and of all transitions) with a pair near
    a threshold on either frame."""
    flip_true, flip_pred = rows.flip_true, rows.flip_pred
    per_family = {}
    for name in rows.families:
        mask = (rows.family == name)[rows.has_next]
        per_family[name] = precision_recall_f1(flip_pred[mask], flip_true[mask])
    wrong = flip_pred != flip_true
    near_either = rows.geometry["near"][rows.has_next] | rows.near_next
    return {
        "overall": precision_recall_f1(flip_pred, flip_true),
        "per_family": per_family,
        "false_flips_per_transition": _rate(flip_pred & ~flip_true),
        "errors_near_any": _rate(near_either[wrong]),
        "transitions_near_any": _rate(near_either),
    }


def boundary_scores(rows: Rows) -> dict[str, Any]:
    """Accuracy against the distance of each row's pairs to the relation thresholds, per
    family (:func:`~vqa.evaluation.boundary.boundary_report`)."""
    correct = rows.correct
    per_family = {}
    for name in rows.families:
        mask = rows.family == name
        geometry = {k: v[mask] for k, v in rows.geometry.items()}
        per_family[name] = boundary_report(correct[mask], geometry)
    return {"near_distance": NEAR_DISTANCE, "near_cosine": NEAR_COSINE, "per_family": per_family}
