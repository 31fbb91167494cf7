"""The spheres' arrangement as a few numbers: how spread out they are and how near the ordering.

These are the mechanism metrics of a training run (``metrics.csv``, ``curves.csv``): they show
whether a policy gathers the spheres into a cluster, spreads them, or lines them up in the
ordering task's order, whatever its reward says. All take ``(..., 5, 2|3)`` object centres and
average over the leading axes (for example the steps and environments of a rollout).

* ``x_span``: the largest minus the smallest ``x`` of the five centres (the ordering rule needs
  the spheres in a row along ``x``: four adjacent pairs within 0.7 give a span below 2.8);
* ``pair_distance``: the mean distance in the table's plane between the centres of the ten
  pairs;
* ``ordered_pairs``: how many of the ordering rule's four adjacent pairs (cyan, purple, green,
  blue, red from left to right) satisfy 'right of' under the given direction threshold (the
  run's rung) and the world's distance threshold, on the centres as given (as the ordering task
  evaluates them, :meth:`curiosity.env.tasks.OrderingTask.pairs_holding`); 4 is a solved rule.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from curiosity.lang.relations import RELATIONS, relation_tensor
from curiosity.world import OBJECT_COLORS, ORDERING, RELATION_MAX_DISTANCE, RELATION_MIN_COSINE

GEOMETRY_FIELDS: tuple[str, ...] = ("x_span", "pair_distance", "ordered_pairs")
"""The names of :func:`scene_geometry`'s numbers, in the order runs log them."""

_LEFT = np.array([OBJECT_COLORS.index(c) for c in ORDERING[:-1]])
_RIGHT = np.array([OBJECT_COLORS.index(c) for c in ORDERING[1:]])
_PAIRS = np.triu_indices(len(OBJECT_COLORS), k=1)


def scene_geometry(
    positions: ArrayLike, min_cosine: float = RELATION_MIN_COSINE
) -> dict[str, float]:
    """The mean ``x_span``, ``pair_distance`` and ``ordered_pairs`` of a batch of scenes.

    Args:
        positions: Object centres, ``(..., 5, 2|3)`` in the world's object order.
        min_cosine: The 'right of' direction threshold of ``ordered_pairs`` (the ordering
            rung's; the world's relation by default).

    Returns:
        The three means over every scene of the batch (NaN for an empty batch).

    Raises:
        ValueError: ``positions`` is not of shape ``(..., 5, 2|3)``.

    Example:
        >>> column = [[0.0, 0.3 * k] for k in range(5)]  # five spheres in a column
        >>> scene_geometry([column])["x_span"], scene_geometry([column])["ordered_pairs"]
        (0.0, 0.0)
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim < 2 or p.shape[-2] != len(OBJECT_COLORS) or p.shape[-1] not in (2, 3):
        raise ValueError(f"positions must have shape (..., 5, 2|3), got {p.shape}")
    flat = p.reshape(-1, len(OBJECT_COLORS), p.shape[-1])
    xy = flat[:, :, :2]
    if not xy.shape[0]:
        return dict.fromkeys(GEOMETRY_FIELDS, float("nan"))
    x = xy[:, :, 0]
    span = x.max(axis=1) - x.min(axis=1)
    gaps = xy[:, _PAIRS[1]] - xy[:, _PAIRS[0]]
    distance = np.sqrt((gaps * gaps).sum(axis=2)).mean(axis=1)
    right = relation_tensor(flat, min_cosine=min_cosine, max_distance=RELATION_MAX_DISTANCE)
    ordered = right[:, RELATIONS.index("right"), _LEFT, _RIGHT].sum(axis=1)
    return {
        "x_span": float(span.mean()),
        "pair_distance": float(distance.mean()),
        "ordered_pairs": float(ordered.mean()),
    }
