"""Wording a family's slot values: a pattern and one surface form per slot.

A wording is a choice of one of the family's text patterns and, for each slot of it from left
to right, one of the surface forms its value may take. :func:`pattern_forms` lists those
choices, :func:`compose` writes the text of one, :func:`render_params` chooses with a generator
(or canonically). Questions are worded by :mod:`curiosity.lang.text`, which builds on this
module (as :mod:`curiosity.lang.question` does).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

from curiosity.lang.templates import SLOT_RE, Family, load_grammar

Piece = str | tuple[str, ...]
"""A piece of a pattern with its slots resolved: a literal, or the forms a slot may take."""

_SPACE_BEFORE_PUNCT = re.compile(r"\s+([,;?])")


@dataclass(frozen=True)
class _Slot:
    name: str
    type: str
    plural: bool


@cache
def _pieces(family_name: str, pattern_index: int) -> tuple[str | _Slot, ...]:
    """A pattern split into literal strings and slots."""
    family = load_grammar().family(family_name)
    pattern = family.patterns[pattern_index]
    pieces: list[str | _Slot] = []
    position = 0
    for match in SLOT_RE.finditer(pattern):
        pieces.append(pattern[position : match.start()])
        name = match.group(1)
        pieces.append(_Slot(name, family.param_type(name), match.group(2) is not None))
        position = match.end()
    pieces.append(pattern[position:])
    return tuple(p for p in pieces if p != "")


def tidy(text: str) -> str:
    """Collapse whitespace and remove spaces before punctuation."""
    return _SPACE_BEFORE_PUNCT.sub(r"\1", " ".join(text.split()))


def family_for_params(names: set[str]) -> Family:
    """The family whose slot names are exactly ``names``.

    Raises:
        ValueError: If no family has exactly these slots.
    """
    for family in load_grammar().families:
        if set(family.param_names) == names:
            return family
    raise ValueError(f"no question family has exactly the slots {sorted(names)}")


def pattern_forms(family: Family, pattern: int, values: Mapping[str, str]) -> tuple[Piece, ...]:
    """Pattern number ``pattern`` of ``family`` with each slot resolved to the forms of its value.

    Args:
        family: The family.
        pattern: Index into ``family.patterns`` (0 is canonical).
        values: Canonical value of every slot.

    Returns:
        The literals of the pattern (strings) and, for each slot in it, the surface forms its
        value may take (a tuple, the first canonical; plural forms for a plural slot).

    Raises:
        ValueError: If a slot's value has no surface form.
    """
    surface = load_grammar().surface
    pieces: list[Piece] = []
    for piece in _pieces(family.name, pattern):
        if isinstance(piece, str):
            pieces.append(piece)
            continue
        try:
            pieces.append(tuple(surface[piece.type][values[piece.name]].rendered(piece.plural)))
        except KeyError:
            raise ValueError(
                f"no surface form for slot {piece.name}={values.get(piece.name)!r} "
                f"of family {family.name!r}"
            ) from None
    return tuple(pieces)


def compose(pieces: Sequence[Piece], choices: Sequence[int]) -> str:
    """The text of ``pieces`` (from :func:`pattern_forms`) with form ``choices[k]`` for the
    k-th slot from the left, tidied (:func:`tidy`).

    Example:
        >>> compose(("Are there any ", ("red", "crimson"), " balls?"), [1])
        'Are there any crimson balls?'
    """
    words: list[str] = []
    k = 0
    for piece in pieces:
        if isinstance(piece, str):
            words.append(piece)
        else:
            words.append(piece[choices[k]])
            k += 1
    return tidy("".join(words))


def render_params(
    family: Family,
    values: Mapping[str, str],
    rng: np.random.Generator | None = None,
    *,
    synonyms: bool = True,
) -> str:
    """Render slot ``values`` of ``family``.

    Args:
        family: The family.
        values: Canonical value of every slot.
        rng: With a generator: a random pattern and a random surface form per slot (draws in
            this order: pattern, then slots left to right, none for a slot with one form).
            Without: the canonical text (first pattern, first form of each value).
        synonyms: If False, always use the first (canonical) form of each value, even with
            ``rng`` (the pattern is still random).

    Raises:
        ValueError: If a slot's value has no surface form.
    """
    index = 0 if rng is None else int(rng.integers(len(family.patterns)))
    pieces = pattern_forms(family, index, values)
    choices = [
        0 if rng is None or not synonyms or len(forms) == 1 else int(rng.integers(len(forms)))
        for forms in pieces
        if not isinstance(forms, str)
    ]
    return compose(pieces, choices)
