"""Sampling balanced True/False questions about a scene (the original ``get_description`` role)."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from curiosity.lang.compiled import CompiledQuestions, compile_questions
from curiosity.lang.question import DEFAULT_MATERIALS, Question, enumerate_questions
from curiosity.lang.scene import validate_positions
from curiosity.lang.text import render_text

log = logging.getLogger(__name__)


POOL_CACHE_SIZE = 16
"""(family, materials) pairs whose questions :func:`family_pool` keeps compiled."""


@lru_cache(maxsize=POOL_CACHE_SIZE)
def family_pool(
    family: str, materials: tuple[str, ...] = DEFAULT_MATERIALS
) -> tuple[tuple[Question, ...], CompiledQuestions]:
    """Every question of a family and their compiled form (cached per process)."""
    questions = tuple(enumerate_questions(family, materials=materials))
    return questions, compile_questions(questions)


def _split(n: int, parts: int) -> list[int]:
    return [n // parts + (1 if k < n % parts else 0) for k in range(parts)]


def sample_balanced(
    positions: ArrayLike,
    rng: np.random.Generator,
    *,
    families: Sequence[str] = ("one_hop",),
    n: int,
    materials: Sequence[str] = DEFAULT_MATERIALS,
    synonyms: bool = True,
) -> list[tuple[Question, bool]]:
    """Sample ``n`` distinct questions about one scene, balanced between True and False.

    ``n`` is the total; it is split as evenly as possible over ``families`` (earlier families
    get the remainder). Within a family, half the questions are True and half False (with an
    odd count, a coin flip from ``rng`` decides which answer gets the extra one). If one
    answer has fewer candidates than its half, all of them are taken and the other answer
    fills the rest (logged at debug level). Candidates of each answer are sampled uniformly
    without replacement among the family's distinct programs, then shuffled together, and
    each is worded with a random pattern and random synonyms drawn from ``rng``. The result
    is a deterministic function of ``positions`` and the state of ``rng``.

    Args:
        positions: ``(N, 2|3)`` centres of the default-world objects.
        rng: The random generator (advanced in place).
        families: Families to draw from (distinct names).
        n: Total number of questions.
        materials: Material slot values used to enumerate the families.
        synonyms: Randomise synonyms (else canonical word forms, random pattern).

    Returns:
        ``(question, answer)`` pairs.

    Raises:
        ValueError: For a negative ``n``, repeated or unknown families, or a family share
            larger than the family's number of distinct programs.
    """
    if not isinstance(n, int | np.integer) or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    families = tuple(families)
    if not families or len(set(families)) != len(families):
        raise ValueError(f"families must be non-empty and distinct, got {families}")
    scene = validate_positions(positions, batched=False)
    result: list[tuple[Question, bool]] = []
    for family, share in zip(families, _split(int(n), len(families)), strict=True):
        questions, compiled = family_pool(family, tuple(materials))
        if share > len(questions):
            raise ValueError(
                f"cannot sample {share} distinct {family} questions: the family has only "
                f"{len(questions)} programs"
            )
        answers = compiled.answer(scene)
        chosen = _balanced_indices(answers, share, rng, family)
        for index in chosen:
            question = questions[int(index)]
            text = render_text(question, rng, synonyms=synonyms)
            result.append((question.with_text(text), bool(answers[index])))
    return result


def _balanced_indices(
    answers: NDArray[np.bool_], count: int, rng: np.random.Generator, family: str
) -> NDArray[np.intp]:
    """``count`` candidate indices, half True and half False where possible, shuffled."""
    true_idx = np.flatnonzero(answers)
    false_idx = np.flatnonzero(~answers)
    want_true = count // 2
    if count % 2 and rng.random() < 0.5:
        want_true += 1
    want_false = count - want_true
    if true_idx.size < want_true or false_idx.size < want_false:
        log.debug(
            "%s: %d True and %d False candidates for %d True / %d False; filling the rest "
            "with the other answer",
            family,
            true_idx.size,
            false_idx.size,
            want_true,
            want_false,
        )
        want_true = true_idx.size if true_idx.size < want_true else count - false_idx.size
        want_false = count - want_true
    picked = np.concatenate(
        [
            rng.choice(true_idx, size=want_true, replace=False) if want_true else true_idx[:0],
            rng.choice(false_idx, size=want_false, replace=False) if want_false else false_idx[:0],
        ]
    )
    rng.shuffle(picked)
    return picked
