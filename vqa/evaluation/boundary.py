"""Where ``ane eval-vqa``'s rows sit against the relation thresholds.

In this world every colour names exactly one object, so each (anchor colour, relation, target
colour) triple of a program (:meth:`curiosity.lang.program.Program.relation_triples`) is one
pair relation, and an answer is the AND of its program's triples (one for one-hop, two for two-
and three-hop). A row's *margin* is the smallest, over its triples, 2-D distance (metres) from
the target's centre to the boundary of the region where the relation holds (a disk sector
around the anchor: radius :data:`~curiosity.world.RELATION_MAX_DISTANCE`, half-angle acos
:data:`~curiosity.world.RELATION_MIN_COSINE`); the *near* flags use the rule's own 3-D distance
and cosine.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from curiosity.lang.margin import sector_margin
from curiosity.lang.program import relation_triples
from curiosity.lang.relations import RELATION_VECTORS, RELATIONS
from curiosity.lang.scene import COLORS
from curiosity.world import RELATION_MAX_DISTANCE, RELATION_MIN_COSINE
from vqa.evaluation.metrics import accuracy

NEAR_DISTANCE = 0.02
"""A pair is *near the distance threshold* when
``|distance - RELATION_MAX_DISTANCE| < NEAR_DISTANCE``."""
NEAR_COSINE = 0.03
"""A pair is *near the angle threshold* when ``|cos - RELATION_MIN_COSINE| < NEAR_COSINE``."""
MARGIN_BINS = (0.0, 0.005, 0.01, 0.02, 0.05, 0.1, math.inf)
"""Bins (metres) of the accuracy-versus-margin table."""


def pair_geometry(
    positions: np.ndarray,
    frames: np.ndarray,
    anchor: np.ndarray,
    relation: np.ndarray,
    target: np.ndarray,
) -> dict[str, np.ndarray]:
    """For each (frame, anchor object, relation index, target object): the 3-D centre distance
    and cosine exactly as the relation rule computes them, and the 2-D :func:`sector_margin`."""
    axes = np.array([RELATION_VECTORS[r] for r in RELATIONS])[relation]
    d = positions[frames, target].astype(np.float64) - positions[frames, anchor]
    dist = np.linalg.norm(d, axis=1)
    cos = np.einsum("ij,ij->i", d, axes) / np.maximum(dist, 1e-12)
    return {"dist": dist, "cos": cos, "margin": sector_margin(d[:, :2], axes[:, :2])}


def triple_table(programs: Sequence[str]) -> tuple[np.ndarray, list[str], list[str]]:
    """Per program (JSON): ``(P, 2, 3)`` object/relation indices of up to two triples (-1:
    none), the relation-set key and the colour pair of its first triple."""
    table = np.full((len(programs), 2, 3), -1, dtype=np.int64)
    relsets, pairs = [], []
    for p, text in enumerate(programs):
        triples = relation_triples(text)
        for j, (a, r, t) in enumerate(triples[:2]):
            table[p, j] = (COLORS.index(a), RELATIONS.index(r), COLORS.index(t))
        relsets.append("+".join(sorted({r for _, r, _ in triples})) or "none")
        pairs.append(f"{triples[0][0]}/{triples[0][2]}" if triples else "none")
    return table, relsets, pairs


def row_boundary(
    positions: np.ndarray, frames: np.ndarray, table: np.ndarray
) -> dict[str, np.ndarray]:
    """Per row: min margin and near flags over the row's triples.

    Args:
        positions: ``(N, 5, 3)`` object centres of the file's frames.
        frames: The row's frame, ``(n,)``.
        table: The row's triples, ``(n, 2, 3)`` (rows of :func:`triple_table`).
    """
    n = len(frames)
    margin = np.full(n, np.inf)
    near_d = np.zeros(n, dtype=bool)
    near_c = np.zeros(n, dtype=bool)
    for j in range(table.shape[1]):
        ok = (table[:, j, 0] >= 0) & (table[:, j, 0] != table[:, j, 2])
        g = pair_geometry(positions, frames[ok], table[ok, j, 0], table[ok, j, 1], table[ok, j, 2])
        margin[ok] = np.minimum(margin[ok], g["margin"])
        near_d[ok] |= np.abs(g["dist"] - RELATION_MAX_DISTANCE) < NEAR_DISTANCE
        near_c[ok] |= np.abs(g["cos"] - RELATION_MIN_COSINE) < NEAR_COSINE
    return {
        "margin": margin,
        "near_distance": near_d,
        "near_angle": near_c,
        "near": near_d | near_c,
    }


def boundary_report(correct: np.ndarray, geo: dict[str, np.ndarray]) -> dict[str, Any]:
    """How the errors of rows (``correct``) spread over the margins and near flags ``geo``
    (:func:`row_boundary`), with the accuracy per :data:`MARGIN_BINS` bin."""
    wrong = ~correct

    def frac(m: np.ndarray) -> float | None:
        return round(float(m.mean()), 5) if m.size else None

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
