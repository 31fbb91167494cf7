"""How far a question's answer is from changing: the distance of its pairs to the relation edge.

A relation "j is R of i" holds where the target's centre lies in a disk sector around the
anchor: radius :data:`~curiosity.world.RELATION_MAX_DISTANCE`, half-angle acos
:data:`~curiosity.world.RELATION_MIN_COSINE` about the relation's direction. A pair's *margin*
is the 2-D distance (metres, in the table's plane) from the target's centre to that sector's
boundary: how far the target would have to move for the relation to change. In this world
every colour names one object, so a question's program relates a fixed set of (anchor,
relation, target) triples (:func:`curiosity.lang.program.relation_triples`); its margin in a
scene is the smallest margin of its triples.

Used by the evaluation of learned answers (``ane eval-vqa``'s accuracy by margin) and by the
threshold-band answer noise of training (:mod:`curiosity.rewards.noise`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from curiosity.lang.program import relation_triples
from curiosity.lang.question import Question
from curiosity.lang.relations import RELATION_VECTORS, RELATIONS
from curiosity.lang.scene import COLORS
from curiosity.world import RELATION_MAX_DISTANCE, RELATION_MIN_COSINE


def sector_margin(d: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Distance (2-D) from points ``d`` (``(n, 2)``, target minus anchor) to the boundary of
    the sector ``{|d| <= RELATION_MAX_DISTANCE, cos(d, axis) >= RELATION_MIN_COSINE}`` around
    the origin; ``axis`` is ``(n, 2)``."""
    R, C = RELATION_MAX_DISTANCE, RELATION_MIN_COSINE
    sin = math.sqrt(1 - C * C)
    r = np.linalg.norm(d, axis=1)
    cos = np.einsum("ij,ij->i", d, axis) / np.maximum(r, 1e-12)
    best = np.full(len(d), np.inf)
    for sign in (1.0, -1.0):
        edge = (
            np.stack(
                [
                    axis[:, 0] * C - sign * axis[:, 1] * sin,
                    sign * axis[:, 0] * sin + axis[:, 1] * C,
                ],
                axis=1,
            )
            * R
        )
        t = np.clip(np.einsum("ij,ij->i", d, edge) / (R * R), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(d - t[:, None] * edge, axis=1))
    return np.where(cos >= C, np.minimum(best, np.abs(r - R)), best)


def question_triples(questions: Sequence[Question]) -> list[NDArray[np.int64]]:
    """Per question, its ``(k, 3)`` (anchor object, relation index, target object) triples."""
    out = []
    for question in questions:
        triples = [
            (COLORS.index(a), RELATIONS.index(r), COLORS.index(t))
            for a, r, t in relation_triples(question.program)
        ]
        out.append(np.array(triples, dtype=np.int64).reshape(-1, 3))
    return out


def question_margins(
    questions: Sequence[Question], positions: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The margin of each question in each scene: the smallest :func:`sector_margin` of its
    triples (``inf`` for a question that relates no pair).

    Args:
        questions: ``Q`` questions.
        positions: ``(B, 5, 2|3)`` object centres.

    Returns:
        ``(B, Q)`` margins in metres.

    Example:
        >>> from curiosity.lang import parse_question
        >>> q = parse_question("There is a red sphere; are there any blue balls left of it?")
        >>> centres = np.zeros((1, 5, 2))
        >>> centres[0, COLORS.index("blue")] = [-0.5, 0.0]  # 0.5 left of red: 0.2 from the rim
        >>> question_margins([q], centres).round(6).tolist()
        [[0.2]]
    """
    p = np.asarray(positions, dtype=np.float64)[..., :2]
    out = np.full((p.shape[0], len(questions)), math.inf)
    axes = np.array([RELATION_VECTORS[r][:2] for r in RELATIONS], dtype=np.float64)
    for q, triples in enumerate(question_triples(questions)):
        for anchor, relation, target in triples:
            d = p[:, target] - p[:, anchor]
            axis = np.broadcast_to(axes[relation], d.shape)
            out[:, q] = np.minimum(out[:, q], sector_margin(d, axis))
    return out
