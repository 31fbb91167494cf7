"""Question tokens and vocabularies, in clevr-iep's conventions.

Tokenisation follows clevr-iep (``iep/preprocess.py``): a space is inserted before ``;`` and
``,`` (kept as tokens), ``?`` and ``.`` are dropped, the text is split on white space and
wrapped in ``<START>`` ... ``<END>``. One deviation: text is lower-cased (the question parser
is case-insensitive too, and the original's own ``vocab.txt`` is lower-case).

The special tokens are fixed: ``<NULL>`` = 0 (padding), ``<START>`` = 1, ``<END>`` = 2,
``<UNK>`` = 3; the other tokens follow in alphabetical order. The question vocabulary is built
from the question language itself (every word any family pattern or surface form can produce,
parse-only forms included), not from a dataset, so every question the language can express is
encodable and the vocabulary is the same for every dataset.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from curiosity.errors import InputError

SPECIAL_TOKENS: tuple[str, ...] = ("<NULL>", "<START>", "<END>", "<UNK>")
NULL, START, END, UNK = 0, 1, 2, 3
ANSWER_TOKENS: tuple[str, ...] = SPECIAL_TOKENS + ("no", "yes")
"""clevr-iep's answer vocabulary for yes/no data: ``no`` = 4, ``yes`` = 5."""


class VocabularyError(InputError):
    """A question contains words the vocabulary cannot encode, or a vocabulary is malformed (a
    user error of :mod:`curiosity.errors`, and a ``ValueError``)."""


def tokenize(text: str) -> list[str]:
    """Split a question into tokens (without ``<START>``/``<END>``).

    >>> tokenize("There is a red sphere; are there any blue balls?")
    ['there', 'is', 'a', 'red', 'sphere', ';', 'are', 'there', 'any', 'blue', 'balls']
    """
    text = text.lower().replace(";", " ;").replace(",", " ,")
    text = re.sub(r"[?.]", "", text)
    return text.split()


@dataclass(frozen=True)
class Vocabulary:
    """A token-to-index map with the four specials first.

    Attributes:
        token_to_idx: The question vocabulary.
        answer_token_to_idx: The answer vocabulary (specials, ``no``, ``yes``).
    """

    token_to_idx: Mapping[str, int]
    answer_token_to_idx: Mapping[str, int] = field(
        default_factory=lambda: {t: i for i, t in enumerate(ANSWER_TOKENS)}
    )

    def __post_init__(self) -> None:
        for i, token in enumerate(SPECIAL_TOKENS):
            if self.token_to_idx.get(token) != i:
                raise VocabularyError(f"vocabulary must map {token} to {i}")
        if sorted(self.token_to_idx.values()) != list(range(len(self.token_to_idx))):
            raise VocabularyError("vocabulary indices must be 0..V-1 without gaps")

    def __len__(self) -> int:
        return len(self.token_to_idx)

    def unknown_words(self, text: str) -> list[str]:
        """Words of ``text`` that this vocabulary cannot encode."""
        return [t for t in tokenize(text) if t not in self.token_to_idx]

    def encode(self, text: str, length: int | None = None) -> NDArray[np.int32]:
        """Token indices ``<START> ... <END>``, right-padded with ``<NULL>`` to ``length``.

        Raises:
            VocabularyError: A word is not in the vocabulary, or the question is too long.
        """
        unknown = self.unknown_words(text)
        if unknown:
            raise VocabularyError(
                "the vocabulary cannot encode "
                f"{', '.join(repr(w) for w in dict.fromkeys(unknown))} "
                f"in question {text!r}"
            )
        ids = [START] + [self.token_to_idx[t] for t in tokenize(text)] + [END]
        if length is None:
            return np.asarray(ids, dtype=np.int32)
        if len(ids) > length:
            raise VocabularyError(f"question has {len(ids)} tokens, more than {length}: {text!r}")
        out = np.zeros(length, dtype=np.int32)
        out[: len(ids)] = ids
        return out

    def encode_many(self, texts: Sequence[str], length: int | None = None) -> NDArray[np.int32]:
        """(len(texts), length) padded token array; ``length`` defaults to the longest."""
        encoded = [self.encode(t) for t in texts]
        width = length if length is not None else max((len(e) for e in encoded), default=2)
        out = np.zeros((len(texts), width), dtype=np.int32)
        for row, ids in enumerate(encoded):
            if len(ids) > width:
                raise VocabularyError(f"question has {len(ids)} tokens, more than {width}")
            out[row, : len(ids)] = ids
        return out

    def decode(self, ids: Iterable[int]) -> str:
        """Tokens of ``ids`` without specials, joined by spaces."""
        idx_to_token = {i: t for t, i in self.token_to_idx.items()}
        return " ".join(idx_to_token[int(i)] for i in ids if int(i) >= len(SPECIAL_TOKENS))

    def to_json(self) -> str:
        """clevr-iep's vocab JSON (``question_token_to_idx``, ``answer_token_to_idx``)."""
        return json.dumps(
            {
                "question_token_to_idx": dict(self.token_to_idx),
                "answer_token_to_idx": dict(self.answer_token_to_idx),
            },
            sort_keys=True,
        )

    @classmethod
    def from_json(cls, text: str | Mapping[str, Any]) -> Vocabulary:
        """Inverse of :meth:`to_json` (checks the specials' invariants)."""
        data = json.loads(text) if isinstance(text, str) else text
        try:
            return cls(
                token_to_idx={str(k): int(v) for k, v in data["question_token_to_idx"].items()},
                answer_token_to_idx={
                    str(k): int(v) for k, v in data["answer_token_to_idx"].items()
                },
            )
        except (KeyError, AttributeError, TypeError) as error:
            raise VocabularyError(f"not a vocabulary: {error}") from None


def build_vocabulary(words: Iterable[str]) -> Vocabulary:
    """Specials first, then the distinct tokens of ``words`` in alphabetical order."""
    tokens = sorted({t for w in words for t in tokenize(w)} - set(SPECIAL_TOKENS))
    return Vocabulary({t: i for i, t in enumerate(SPECIAL_TOKENS + tuple(tokens))})


def language_vocabulary() -> Vocabulary:
    """The vocabulary of the whole question language (all families, all surface forms)."""
    from curiosity.lang.templates import SLOT_RE, load_grammar

    grammar = load_grammar()
    words: list[str] = []
    for family in grammar.families:
        words.extend(SLOT_RE.sub(" ", pattern) for pattern in family.patterns)
    for forms in grammar.surface.values():
        for surface in forms.values():
            words.extend(surface.parsed(False) + surface.parsed(True))
    return build_vocabulary(words)


def max_question_tokens() -> int:
    """The most tokens (with ``<START>``/``<END>``) any question of the language can have."""
    from curiosity.lang.templates import SLOT_RE, load_grammar

    grammar = load_grammar()
    longest = {
        kind: max(
            len(tokenize(f)) for s in forms.values() for f in s.parsed(False) + s.parsed(True)
        )
        for kind, forms in grammar.surface.items()
    }
    best = 0
    for family in grammar.families:
        types = {p.name: p.type for p in family.params}
        for pattern in family.patterns:
            slots = SLOT_RE.findall(pattern)
            fixed = len(tokenize(SLOT_RE.sub(" ", pattern)))
            best = max(best, fixed + sum(longest[types[name]] for name, _ in slots))
    return best + 2
