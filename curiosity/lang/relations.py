"""The spatial relation rule: "j is R of i".

``j`` is ``R`` of ``i`` iff ``i != j`` and, with ``d = c_j - c_i`` (3-D), ``n = |d|``:
``(d . e_R) / n > min_cosine`` and ``n < max_distance`` (both strict; ``n == 0`` gives False).
The unit vectors are e_left = (-1, 0, 0), e_right = (+1, 0, 0), e_front = (0, +1, 0) and
e_behind = (0, -1, 0). Two-dimensional centres mean z = 0.

:func:`relation_holds` is the scalar pure-Python reference; :func:`relation_tensor` is the
vectorised version. Both perform the same floating-point operations in the same order, so they
agree bit for bit, thresholds included.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from curiosity.world import RELATION_MAX_DISTANCE, RELATION_MIN_COSINE

RELATIONS: tuple[str, ...] = ("left", "right", "front", "behind")
"""Relation names, in relation-index order (axis 0 of :func:`relation_tensor`'s output)."""

RELATION_VECTORS: dict[str, tuple[float, float, float]] = {
    "left": (-1.0, 0.0, 0.0),
    "right": (1.0, 0.0, 0.0),
    "front": (0.0, 1.0, 0.0),
    "behind": (0.0, -1.0, 0.0),
}
"""The world direction of each relation."""


def relation_index(relation: str) -> int:
    """The index of ``relation`` in :data:`RELATIONS`.

    Raises:
        ValueError: For an unknown relation name.
    """
    try:
        return RELATIONS.index(relation)
    except ValueError:
        raise ValueError(f"unknown relation {relation!r}; expected one of {RELATIONS}") from None


def relation_holds(
    ci: Sequence[float],
    cj: Sequence[float],
    relation: str,
    *,
    min_cosine: float = RELATION_MIN_COSINE,
    max_distance: float = RELATION_MAX_DISTANCE,
) -> bool:
    """Whether the object at ``cj`` is ``relation`` of the object at ``ci`` (scalar reference).

    Args:
        ci: Centre of the reference object (2 or 3 coordinates).
        cj: Centre of the other object (same length as ``ci``).
        relation: One of :data:`RELATIONS`.
        min_cosine: Direction threshold (strict).
        max_distance: Distance threshold (strict).

    Raises:
        ValueError: For an unknown relation or mismatched/unsupported coordinate lengths.
    """
    if relation not in RELATION_VECTORS:
        raise ValueError(f"unknown relation {relation!r}; expected one of {RELATIONS}")
    if len(ci) != len(cj) or len(ci) not in (2, 3):
        raise ValueError(f"centres must both have 2 or 3 coordinates, got {len(ci)} and {len(cj)}")
    axis = RELATION_VECTORS[relation]
    squared = 0.0
    dot = 0.0
    for k in range(len(ci)):
        delta = float(cj[k]) - float(ci[k])
        squared += delta * delta
        dot += delta * axis[k]
    norm = math.sqrt(squared)
    if norm == 0.0:
        return False
    return dot / norm > min_cosine and norm < max_distance


def relation_tensor(
    positions: ArrayLike,
    *,
    min_cosine: float = RELATION_MIN_COSINE,
    max_distance: float = RELATION_MAX_DISTANCE,
) -> NDArray[np.bool_]:
    """All relations between all ordered pairs, vectorised over any leading axes.

    Args:
        positions: ``(..., N, 2|3)`` centres.
        min_cosine: Direction threshold (strict).
        max_distance: Distance threshold (strict).

    Returns:
        ``T`` of shape ``(..., 4, N, N)`` with ``T[..., r, i, j]`` = "j is RELATIONS[r] of i".
        The diagonal is False.

    Raises:
        ValueError: If the last axis is not of length 2 or 3.
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim < 2 or p.shape[-1] not in (2, 3):
        raise ValueError(f"positions must have shape (..., N, 2|3), got {p.shape}")
    lead, n, dim = p.shape[:-2], p.shape[-2], p.shape[-1]
    pt = p.reshape(-1, n, dim).transpose(0, 2, 1)  # (B, D, N)
    d = pt[:, :, None, :] - pt[:, :, :, None]  # (B, D, N, N): [b, k, i, j] = c_j[k] - c_i[k]
    sq = d * d
    squared = sq[:, 0] + sq[:, 1]  # same order as the reference: (x2 + y2) + z2
    if dim == 3:
        squared += sq[:, 2]
    norm = np.sqrt(squared)
    # n == 0 on the diagonal (or for coincident centres): use inf instead, which gives a cosine
    # of 0 and fails the distance test whatever the thresholds, like the reference's explicit
    # n == 0 check. For n > 0, safe == norm.
    safe = np.where(norm == 0.0, np.inf, norm)
    # u[:, 0] = dx / n, u[:, 1] = dy / n. (-dx) / n == -(dx / n) exactly, so "left"
    # (-dx / n > c) is dx / n < -c and "behind" is dy / n < -c, bit for bit the reference.
    u = d[:, :2] / safe[:, None]
    out = np.empty((pt.shape[0], 4, n, n), dtype=np.bool_)
    np.greater(u, min_cosine, out=out[:, 1:3])  # right (+x), front (+y)
    np.less(u, -min_cosine, out=out[:, ::3])  # left (-x), behind (-y)
    out &= (safe < max_distance)[:, None]
    return out.reshape(lead + (4, n, n))
