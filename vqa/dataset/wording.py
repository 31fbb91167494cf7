"""Fast random wording of questions for dataset generation.

Draws the same distribution as ``curiosity.lang.render_text(question, rng)`` (a uniform text
pattern, then a uniform surface form per slot), from one batch of uniform numbers per frame
instead of one generator call per slot; the tests check that every text parses back to its
program.
"""

from __future__ import annotations

from functools import cache, lru_cache

import numpy as np
from numpy.typing import NDArray

from curiosity.lang import Question
from curiosity.lang.templates import SLOT_RE, load_grammar
from curiosity.lang.text import tidy

MAX_DRAWS = 32
"""Uniform numbers reserved per question (one for the pattern, one per slot)."""

Piece = str | tuple[str, ...]  # a literal, or the surface forms a slot may take


@cache
def _patterns(family: str) -> tuple[tuple[str | tuple[str, str, bool], ...], ...]:
    fam = load_grammar().family(family)
    out = []
    for pattern in fam.patterns:
        pieces: list[str | tuple[str, str, bool]] = []
        position = 0
        for match in SLOT_RE.finditer(pattern):
            if match.start() > position:
                pieces.append(pattern[position : match.start()])
            name = match.group(1)
            pieces.append((name, fam.param_type(name), match.group(2) is not None))
            position = match.end()
        if position < len(pattern):
            pieces.append(pattern[position:])
        out.append(tuple(pieces))
    return tuple(out)


@lru_cache(maxsize=200_000)
def _choices(question: Question) -> tuple[tuple[Piece, ...], ...]:
    """Per pattern, its pieces with each slot resolved to the forms of the question's value."""
    surface = load_grammar().surface
    values = dict(question.params)
    resolved = []
    for pieces in _patterns(question.family):
        row: list[Piece] = []
        for piece in pieces:
            if isinstance(piece, str):
                row.append(piece)
            else:
                name, kind, plural = piece
                row.append(tuple(surface[kind][values[name]].rendered(plural)))
        resolved.append(tuple(row))
    return tuple(resolved)


def random_wording(question: Question, uniforms: NDArray[np.float64]) -> str:
    """A random wording of ``question`` from ``uniforms`` (at least ``MAX_DRAWS`` in [0, 1))."""
    patterns = _choices(question)
    pieces = patterns[int(uniforms[0] * len(patterns))]
    words = []
    k = 1
    for piece in pieces:
        if isinstance(piece, str):
            words.append(piece)
        else:
            words.append(piece[int(uniforms[k] * len(piece))] if len(piece) > 1 else piece[0])
            k += 1
    return tidy("".join(words))
