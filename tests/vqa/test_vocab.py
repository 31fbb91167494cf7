"""Tokens and vocabularies in clevr-iep's conventions."""

from __future__ import annotations

import numpy as np
import pytest

from curiosity.lang import enumerate_questions, render_text
from vqa.vocab import (
    SPECIAL_TOKENS,
    Vocabulary,
    VocabularyError,
    build_vocabulary,
    language_vocabulary,
    max_question_tokens,
    tokenize,
)


def test_tokenize_like_clevr_iep() -> None:
    assert tokenize("There is a red ball, are there any cyan matte balls behind it?") == [
        "there",
        "is",
        "a",
        "red",
        "ball",
        ",",
        "are",
        "there",
        "any",
        "cyan",
        "matte",
        "balls",
        "behind",
        "it",
    ]


def test_specials_first_then_alphabetical() -> None:
    vocab = build_vocabulary(["b a", "c"])
    assert list(vocab.token_to_idx) == [*SPECIAL_TOKENS, "a", "b", "c"]
    assert vocab.answer_token_to_idx["no"] == 4 and vocab.answer_token_to_idx["yes"] == 5
    with pytest.raises(ValueError, match="<NULL>"):
        Vocabulary({"a": 0})


def test_encode_decode_and_padding() -> None:
    vocab = build_vocabulary(["there is a red ball"])
    ids = vocab.encode("There is a red ball?", length=10)
    assert ids.dtype == np.int32 and ids[0] == 1 and list(ids[6:]) == [2, 0, 0, 0]
    assert vocab.decode(ids) == "there is a red ball"
    with pytest.raises(VocabularyError, match="'green'"):
        vocab.encode("there is a green ball")
    with pytest.raises(VocabularyError, match="tokens"):
        vocab.encode("there is a red ball", length=4)
    assert Vocabulary.from_json(vocab.to_json()) == vocab


def test_language_vocabulary_encodes_every_question() -> None:
    vocab = language_vocabulary()
    longest = max_question_tokens()
    rng = np.random.default_rng(0)
    for family in ("zero_hop", "one_hop", "two_hop", "three_hop"):
        questions = enumerate_questions(family)
        for i in rng.choice(len(questions), size=min(300, len(questions)), replace=False):
            text = render_text(questions[int(i)], rng)
            assert len(vocab.encode(text)) <= longest
    assert vocab.unknown_words("There is a red sphere; are there any blue balls left it?") == []
