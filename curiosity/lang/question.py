"""Questions: a program with its family, slot values and wording; enumeration of families."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache

from curiosity.lang.program import Program
from curiosity.lang.templates import Family, build_program, load_grammar
from curiosity.lang.wording import render_params

FAMILIES: tuple[str, ...] = ("zero_hop", "one_hop", "two_hop", "three_hop")
"""Family names, indexed by hop count."""

DEFAULT_MATERIALS: tuple[str, ...] = ("", "rubber")
"""Material slot values used when enumerating: unset, or "rubber"."""


@dataclass(frozen=True, eq=False)
class Question:
    """A question: its wording, program, family and canonical slot values.

    Equality and hash go by ``program.key`` (what is asked, not how it is worded).

    Attributes:
        text: The wording.
        program: The functional program.
        family: Family name.
        hops: Number of relation hops of the family.
        params: Canonical slot values in family order, e.g. ``(("C1", "red"), ("M1", ""), ...)``.
    """

    text: str
    program: Program
    family: str
    hops: int
    params: tuple[tuple[str, str], ...]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Question):
            return NotImplemented
        return self.program.key == other.program.key

    def __hash__(self) -> int:
        return hash(self.program.key)

    @property
    def semantic_key(self) -> tuple[str, ...]:
        """``(family, colour and relation slot values in slot order)``.

        Material and shape are ignored, so the 320 one-hop programs fall into 80 classes and
        the 7680 two-hop programs into 960.
        """
        family = load_grammar().family(self.family)
        kept = [v for k, v in self.params if family.param_type(k) in ("Color", "Relation")]
        return (self.family, *kept)

    def param(self, name: str) -> str:
        """The canonical value of slot ``name``."""
        for key, value in self.params:
            if key == name:
                return value
        raise KeyError(f"question has no slot {name!r}")

    def with_text(self, text: str) -> Question:
        """The same question with another wording."""
        return replace(self, text=text)


def family_for_hops(hops: int) -> str:
    """The family name for a hop count (0..3).

    Raises:
        ValueError: For another hop count.
    """
    if not isinstance(hops, int) or not 0 <= hops < len(FAMILIES):
        raise ValueError(f"no question family with {hops!r} hops; expected 0..{len(FAMILIES) - 1}")
    return FAMILIES[hops]


def make_question(
    family: str | Family,
    params: Mapping[str, str] | Sequence[tuple[str, str]],
    *,
    text: str | None = None,
) -> Question:
    """Build a question from canonical slot values.

    Args:
        family: Family name or object.
        params: The value of every slot.
        text: Wording; the canonical text when None.

    Raises:
        ValueError: For missing/extra slots, unknown values or a broken constraint.
    """
    grammar = load_grammar()
    fam = grammar.family(family) if isinstance(family, str) else family
    values = dict(params.items() if isinstance(params, Mapping) else params)
    if set(values) != set(fam.param_names):
        raise ValueError(
            f"family {fam.name!r} needs the slots {fam.param_names}, got {tuple(values)}"
        )
    for p in fam.params:
        grammar.check_value(p.type, values[p.name])
    violation = fam.violation(values)
    if violation is not None:
        raise ValueError(f"invalid {fam.name} question: {violation}")
    return _question(fam, values, text)


def _question(fam: Family, values: Mapping[str, str], text: str | None) -> Question:
    program = build_program(fam, values)
    ordered = tuple((name, values[name]) for name in fam.param_names)
    wording = render_params(fam, values) if text is None else text
    return Question(wording, program, fam.name, fam.hops, ordered)


@lru_cache(maxsize=32)
def _enumerate(family: str, materials: tuple[str, ...]) -> tuple[Question, ...]:
    grammar = load_grammar()
    fam = grammar.family(family)
    for m in materials:
        grammar.check_value("Material", m)
    domains = [materials if p.type == "Material" else grammar.domains[p.type] for p in fam.params]
    seen: dict[str, Question] = {}
    for combo in itertools.product(*domains):
        if not fam.accepts(combo):
            continue
        question = _question(fam, dict(zip(fam.param_names, combo, strict=True)), None)
        seen.setdefault(question.program.key, question)
    return tuple(seen.values())


def enumerate_questions(
    family: str, *, materials: Sequence[str] = DEFAULT_MATERIALS
) -> list[Question]:
    """All distinct programs of a family, in a deterministic order, with canonical texts.

    Slots range over the enumeration domains of ``families.json`` (colours: the five
    colours; shapes: "sphere"; relations: all four), materials over ``materials``; value
    combinations that break a constraint are skipped. The order is the Cartesian product in
    slot order (last slot fastest).

    Raises:
        ValueError: For an unknown family or material.
    """
    return list(_enumerate(family, tuple(materials)))
