"""Rendering questions as text from the family patterns and surface forms.

A question's wording is chosen among those of its family's slot values
(:mod:`curiosity.lang.wording`): :func:`render_text` chooses with a generator (or
canonically), :func:`render_uniforms` with given uniform numbers (the dataset generator's
batched draws).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import lru_cache
from typing import cast

import numpy as np
from numpy.typing import NDArray

from curiosity.lang.question import Question
from curiosity.lang.templates import load_grammar
from curiosity.lang.wording import Piece, compose, family_for_params, pattern_forms, render_params

Params = Mapping[str, str] | Sequence[tuple[str, str]]

PATTERN_CACHE_SIZE = 200_000
"""Questions (programs) whose pattern forms :func:`render_uniforms` keeps, the oldest dropped
first."""


@lru_cache(maxsize=PATTERN_CACHE_SIZE)
def _all_pattern_forms(question: Question) -> tuple[tuple[Piece, ...], ...]:
    """:func:`pattern_forms` of every pattern of the question's family (cached per program)."""
    family = load_grammar().family(question.family)
    values = dict(question.params)
    return tuple(pattern_forms(family, k, values) for k in range(len(family.patterns)))


def render_uniforms(question: Question, uniforms: NDArray[np.float64] | Sequence[float]) -> str:
    """A wording of ``question`` chosen by uniform numbers in [0, 1).

    ``uniforms[0]`` picks the pattern (``int(u * patterns)``) and ``uniforms[1 + k]`` the form
    of the k-th slot of that pattern from the left (``int(u * forms)``): the same distribution
    as :func:`render_text` with a generator, from numbers drawn in one batch.

    Args:
        question: The question (its family and slot values are worded; the cache of resolved
            patterns is keyed by its program).
        uniforms: At least one number more than the question has slots, each in [0, 1).
    """
    patterns = _all_pattern_forms(question)
    pieces = patterns[int(uniforms[0] * len(patterns))]
    choices = []
    k = 1
    for forms in pieces:
        if not isinstance(forms, str):
            choices.append(int(uniforms[k] * len(forms)) if len(forms) > 1 else 0)
            k += 1
    return compose(pieces, choices)


def render_text(
    question_or_params: Question | Params,
    rng: np.random.Generator | None = None,
    *,
    synonyms: bool = True,
    family: str | None = None,
) -> str:
    """Render a question (or its slot values) as text.

    Args:
        question_or_params: A :class:`~curiosity.lang.question.Question`, or slot values as a
            mapping or ``(name, value)`` pairs (the family is inferred from the slot names
            unless ``family`` is given).
        rng: With a generator: random pattern and random synonyms (like the original's pickle
            wording). Without: the canonical text.
        synonyms: If False, use the canonical form of each slot value.
        family: Family name when passing slot values (optional).

    Raises:
        ValueError: For unknown slots, values or families.
    """
    params = cast(Params, getattr(question_or_params, "params", question_or_params))
    values = dict(params.items() if isinstance(params, Mapping) else params)
    grammar = load_grammar()
    fam_name = getattr(question_or_params, "family", family)
    fam = grammar.family(fam_name) if fam_name else family_for_params(set(values))
    if set(values) != set(fam.param_names):
        raise ValueError(
            f"family {fam.name!r} needs the slots {fam.param_names}, got {tuple(values)}"
        )
    return render_params(fam, values, rng, synonyms=synonyms)
