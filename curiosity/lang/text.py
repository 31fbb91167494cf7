"""Rendering questions as text from the family patterns and surface forms."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, cast

import numpy as np

from curiosity.lang.templates import SLOT_RE, Family, load_grammar

if TYPE_CHECKING:
    from curiosity.lang.question import Question

Params = Mapping[str, str] | Sequence[tuple[str, str]]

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
            this order: pattern, then slots left to right). Without: the canonical text (first
            pattern, first form of each value).
        synonyms: If False, always use the first (canonical) form of each value, even with
            ``rng`` (the pattern is still random).
    """
    surface = load_grammar().surface
    index = 0 if rng is None else int(rng.integers(len(family.patterns)))
    words: list[str] = []
    for piece in _pieces(family.name, index):
        if isinstance(piece, str):
            words.append(piece)
            continue
        try:
            forms = surface[piece.type][values[piece.name]].rendered(piece.plural)
        except KeyError:
            raise ValueError(
                f"no surface form for slot {piece.name}={values.get(piece.name)!r} "
                f"of family {family.name!r}"
            ) from None
        choice = 0 if rng is None or not synonyms or len(forms) == 1 else rng.integers(len(forms))
        words.append(forms[int(choice)])
    return tidy("".join(words))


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
