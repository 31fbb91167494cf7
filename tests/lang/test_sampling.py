"""Balanced sampling of questions about a scene."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from curiosity.lang import Scene, execute, parse_question, sample_balanced
from curiosity.lang.sampling import family_pool


def _scene(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack([rng.uniform(-0.47, 0.47, 5), rng.uniform(-0.17, 0.57, 5)], axis=-1)


def test_exact_balance_and_correct_answers() -> None:
    checked = 0
    for seed in range(30):
        positions = _scene(seed)
        answers = family_pool("one_hop")[1].answer(positions)
        if answers.sum() < 10:
            continue
        checked += 1
        pairs = sample_balanced(positions, np.random.default_rng(seed), n=20)
        assert len(pairs) == 20
        assert sum(a for _, a in pairs) == 10
        assert len({q.program.key for q, _ in pairs}) == 20
        scene = Scene(positions)
        for question, result in pairs:
            assert execute(question.program, scene) is result
            assert parse_question(question.text).program == question.program
    assert checked >= 10


def test_odd_counts_and_several_families() -> None:
    positions = np.array([[0.0, 0.0], [-0.3, 0.05], [0.3, -0.05], [0.05, 0.3], [-0.3, 0.35]])
    pairs = sample_balanced(
        positions, np.random.default_rng(0), families=("one_hop", "two_hop", "three_hop"), n=31
    )
    families = [q.family for q, _ in pairs]
    assert families.count("one_hop") == 11 and families.count("two_hop") == 10
    assert families.count("three_hop") == 10
    for family in ("one_hop", "two_hop", "three_hop"):
        trues = sum(a for q, a in pairs if q.family == family)
        count = families.count(family)
        assert trues in (count // 2, count - count // 2)
    scene = Scene(positions)
    assert all(execute(q.program, scene) is a for q, a in pairs)


def test_deterministic_given_the_generator() -> None:
    positions = _scene(3)
    a = sample_balanced(positions, np.random.default_rng(42), n=16, families=("one_hop", "two_hop"))
    b = sample_balanced(positions, np.random.default_rng(42), n=16, families=("one_hop", "two_hop"))
    assert [(q.text, q.program.key, r) for q, r in a] == [(q.text, q.program.key, r) for q, r in b]
    c = sample_balanced(positions, np.random.default_rng(43), n=16, families=("one_hop", "two_hop"))
    assert [q.text for q, _ in a] != [q.text for q, _ in c]


def test_scarce_answer_is_filled_with_the_other(caplog: pytest.LogCaptureFixture) -> None:
    far = np.array([[4.0 * k, 9.0] for k in range(5)])  # nothing is related: all False
    with caplog.at_level(logging.DEBUG, logger="curiosity.lang.sampling"):
        pairs = sample_balanced(far, np.random.default_rng(0), n=12)
    assert len(pairs) == 12 and not any(a for _, a in pairs)
    assert "filling the rest" in caplog.text
    zero = sample_balanced(far, np.random.default_rng(0), families=("zero_hop",), n=4)
    assert all(a for _, a in zero) and len({q for q, _ in zero}) == 4


def test_synonyms_flag_and_errors() -> None:
    positions = _scene(5)
    plain = sample_balanced(positions, np.random.default_rng(1), n=30, synonyms=False)
    words = " ".join(q.text for q, _ in plain)
    assert "ball" not in words and "matte" not in words
    assert sample_balanced(positions, np.random.default_rng(1), n=0) == []
    with pytest.raises(ValueError, match="only 10 programs"):
        sample_balanced(positions, np.random.default_rng(1), families=("zero_hop",), n=11)
    with pytest.raises(ValueError, match="distinct"):
        sample_balanced(positions, np.random.default_rng(1), families=("one_hop", "one_hop"), n=2)
    with pytest.raises(ValueError, match="non-negative"):
        sample_balanced(positions, np.random.default_rng(1), n=-1)
    with pytest.raises(ValueError, match="shape"):
        sample_balanced(np.zeros((2, 5, 2)), np.random.default_rng(1), n=2)
