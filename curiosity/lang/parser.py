"""Parsing question text back into a :class:`~curiosity.lang.question.Question`.

The grammar is compiled from the data: every text pattern of every family becomes one regular
expression whose slots accept every surface form (rendered and parse-only) of every value of
the slot's type. Input is matched case-insensitively after collapsing whitespace; the trailing
"?" is optional.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from functools import lru_cache

from curiosity.lang.question import Question, make_question
from curiosity.lang.templates import SLOT_RE, Grammar, load_grammar
from curiosity.lang.wording import tidy

log = logging.getLogger(__name__)

_TOKEN_RE = re.compile(r"[a-z]+|[^\sa-z]")
_PUNCTUATION = frozenset(",;?")
_SEPARATOR_RE = re.compile(r"\s*([,;])\s*")


class QuestionParseError(ValueError):
    """The text is not a question of any family (unknown words or wrong sentence shape)."""


@dataclass(frozen=True)
class _SlotGroup:
    group: str
    name: str
    type: str
    plural: bool


@dataclass(frozen=True)
class _CompiledPattern:
    family: str
    regex: re.Pattern[str]
    slots: tuple[_SlotGroup, ...]


@dataclass(frozen=True)
class _CompiledGrammar:
    patterns: tuple[_CompiledPattern, ...]
    vocabulary: frozenset[str]
    lookup: dict[tuple[str, bool, str], str]  # (type, plural, surface) -> canonical value


@lru_cache(maxsize=1)
def _material_colour_re() -> re.Pattern[str]:
    """A material word directly before a colour word ("rubber cyan balls", the paper's goal
    wording): parse-only, normalised to the templates' colour-material order."""
    surface = load_grammar().surface
    materials = sorted({f for s in surface["Material"].values() for f in s.forms if f}, key=len)
    colours = sorted({f for s in surface["Color"].values() for f in s.forms}, key=len)
    alt = lambda words: "|".join(re.escape(w) for w in reversed(words))  # noqa: E731
    return re.compile(rf"\b({alt(materials)}) ({alt(colours)})\b")


def _normalise(text: str) -> str:
    """Lower-case, collapse whitespace (one space after "," and ";", none before), put a
    material word after the colour it precedes, drop the trailing "?"."""
    out = tidy(_SEPARATOR_RE.sub(r"\1 ", text.strip().lower()))
    out = _material_colour_re().sub(r"\2 \1", out)
    while out.endswith("?"):
        out = out[:-1].rstrip()
    return out


def _alternatives(grammar: Grammar, param_type: str, plural: bool) -> list[str]:
    forms = {
        form
        for entry in grammar.surface[param_type].values()
        for form in entry.parsed(plural)
        if form
    }
    return sorted(forms, key=lambda f: (-len(f), f))


def _optional(grammar: Grammar, param_type: str) -> bool:
    return "" in grammar.surface[param_type]


def _compile_pattern(grammar: Grammar, family: str, pattern: str) -> _CompiledPattern:
    """One regex per pattern; an optional slot (e.g. an unset material) takes its space along."""
    fam = grammar.family(family)
    slots: list[_SlotGroup] = []
    regex = ""
    need_space = False
    stripped = tidy(pattern.strip()).rstrip("?").rstrip()
    for token in stripped.split(" "):
        pieces: list[str] = []
        position = 0
        whole_optional = False
        for match in SLOT_RE.finditer(token):
            pieces.append(re.escape(token[position : match.start()].lower()))
            name, plural = match.group(1), match.group(2) is not None
            param_type = fam.param_type(name)
            slot = _SlotGroup(f"g{len(slots)}", name, param_type, plural)
            slots.append(slot)
            words = "|".join(re.escape(a) for a in _alternatives(grammar, param_type, plural))
            pieces.append(f"(?P<{slot.group}>{words})")
            position = match.end()
            whole_optional = match.group(0) == token and _optional(grammar, param_type)
        pieces.append(re.escape(token[position:].lower()))
        body = "".join(pieces)
        if whole_optional:
            regex += f"(?: {body})?" if need_space else f"(?:{body} )?"
        else:
            regex += (" " if need_space else "") + body
            need_space = True
    return _CompiledPattern(family, re.compile(regex), tuple(slots))


@lru_cache(maxsize=1)
def _compiled() -> _CompiledGrammar:
    grammar = load_grammar()
    patterns = tuple(
        _compile_pattern(grammar, fam.name, pattern)
        for fam in grammar.families
        for pattern in fam.patterns
    )
    vocabulary: set[str] = set(_PUNCTUATION)
    for fam in grammar.families:
        for pattern in fam.patterns:
            vocabulary.update(_TOKEN_RE.findall(SLOT_RE.sub(" ", pattern.lower())))
    lookup: dict[tuple[str, bool, str], str] = {}
    for param_type, values in grammar.surface.items():
        for value, entry in values.items():
            for plural in (False, True):
                for form in entry.parsed(plural):
                    vocabulary.update(_TOKEN_RE.findall(form))
                    lookup.setdefault((param_type, plural, form), value)
    return _CompiledGrammar(patterns, frozenset(vocabulary), lookup)


def parse_question(text: str) -> Question:
    """Parse a question of any family.

    Accepts every text :func:`~curiosity.lang.text.render_text` can produce (all patterns,
    all synonyms) and the parse-only forms (bare "left", "right", "front", "behind"; a
    material before its colour, as in the paper's "are there any rubber cyan balls"), in any
    case, with any extra whitespace and with or without the trailing "?".

    Returns:
        The question, with ``text`` set to the input (stripped).

    Raises:
        QuestionParseError: For unknown words (the message names them), for a sentence that
            matches no family, or for slot values that break a family constraint.
    """
    if not isinstance(text, str):
        raise QuestionParseError(f"a question must be a string, got {type(text).__name__}")
    grammar = _compiled()
    normal = _normalise(text)
    unknown = list(
        dict.fromkeys(t for t in _TOKEN_RE.findall(normal) if t not in grammar.vocabulary)
    )
    if unknown:
        listed = ", ".join(repr(w) for w in unknown)
        noun = "word" if len(unknown) == 1 else "words"
        raise QuestionParseError(f"unknown {noun} {listed} in question {text.strip()!r}")
    for pattern in grammar.patterns:
        match = pattern.regex.fullmatch(normal)
        if match is None:
            continue
        values = {
            slot.name: grammar.lookup[(slot.type, slot.plural, match.group(slot.group) or "")]
            for slot in pattern.slots
        }
        try:
            return make_question(pattern.family, values, text=text.strip())
        except ValueError as error:
            raise QuestionParseError(
                f"question {text.strip()!r} has the shape of family {pattern.family!r} but "
                f"is not valid: {error}"
            ) from None
    raise QuestionParseError(
        f"question {text.strip()!r} does not match any question family "
        f"({', '.join(f.name for f in load_grammar().families)})"
    )
