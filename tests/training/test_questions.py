"""The question schedule of Algorithm 1: pool, table, shuffling, retirement at alpha."""

from __future__ import annotations

import numpy as np
import pytest

from curiosity.lang import enumerate_questions
from curiosity.rewards.questions import QuestionSchedule, ScheduleConfig


def test_pool_table_and_reserve() -> None:
    s = QuestionSchedule(
        ScheduleConfig(rollout_length=4, pool_size=10, questions_per_step=2), n_envs=1, seed=0
    )
    assert len(s.questions) == 10
    assert len({q.program.key for q in s.questions}) == 10  # distinct by meaning
    assert s.table.shape == (4, 2) and len(set(s.table.ravel())) == 8
    assert sorted(list(s.table.ravel()) + s.reserve) == list(range(10))
    one_hop = {q.program.key for q in enumerate_questions("one_hop")}
    assert all(q.program.key in one_hop for q in s.questions)


def test_rows_shuffled_every_rollout() -> None:
    s = QuestionSchedule(ScheduleConfig(rollout_length=8, pool_size=20), n_envs=1, seed=1)
    orders = []
    for _ in range(3):
        orders.append(s.row_order.copy())
        asked = []
        for _ in range(8):
            asked.append(int(s.current[0]))
            s.record(np.zeros((1, 1), bool))
        assert sorted(asked) == sorted(s.table[:, 0].tolist())  # each row once per rollout
    assert not all(np.array_equal(orders[0], o) for o in orders[1:])
    assert s.rollout == 3


def test_retire_at_alpha_and_replace_from_reserve() -> None:
    s = QuestionSchedule(ScheduleConfig(rollout_length=2, pool_size=4, alpha=0.5), n_envs=1, seed=0)
    first = int(s.current[0])
    next_in_reserve = s.reserve[0]
    retired = s.record(np.ones((1, 1), bool))  # flips once in rollout 1: 1 / 1 >= 0.5
    assert retired == 1 and s.retired == [first]
    assert first not in s.table and next_in_reserve in s.table
    assert s.reserve == [] or next_in_reserve not in s.reserve


def test_below_alpha_stays() -> None:
    s = QuestionSchedule(ScheduleConfig(rollout_length=2, pool_size=4, alpha=0.9), n_envs=2, seed=0)
    q = int(s.current[0])
    s.record(np.array([[True], [False]]))  # 1 flip / (1 rollout x 2 envs) = 0.5 < 0.9
    assert q in s.table and s.retired == []


def test_asked_rate_and_exhaustion() -> None:
    s = QuestionSchedule(
        ScheduleConfig(rollout_length=2, pool_size=2, alpha=0.5, rate="asked"), n_envs=1, seed=0
    )
    assert s.reserve == []  # the whole pool is in the table
    q = int(s.current[0])
    s.record(np.ones((1, 1), bool))
    assert s.exhausted == 1 and q in s.table  # nothing to replace it with: it stays


def test_table_repeats_when_pool_is_smaller() -> None:
    s = QuestionSchedule(
        ScheduleConfig(rollout_length=8, pool_size=5, questions_per_step=2), n_envs=1, seed=0
    )
    assert s.table.shape == (8, 2) and set(s.table.ravel()) == set(range(5))
    assert s.reserve == []


def test_state_round_trip() -> None:
    s = QuestionSchedule(ScheduleConfig(rollout_length=3, pool_size=9, alpha=0.5), n_envs=2, seed=4)
    rng = np.random.default_rng(0)
    for _ in range(5):
        s.record(rng.random((2, 1)) < 0.3)
    t = QuestionSchedule.from_state_dict(s.state_dict())
    for _ in range(7):
        flips = rng.random((2, 1)) < 0.3
        assert np.array_equal(s.current, t.current)
        assert s.record(flips) == t.record(flips)
    assert s.retired == t.retired and np.array_equal(s.table, t.table)


def test_bad_config() -> None:
    with pytest.raises(ValueError, match="alpha"):
        ScheduleConfig(alpha=1.5)
    with pytest.raises(ValueError, match="rate"):
        ScheduleConfig(rate="sometimes")


def test_pool_deduplicated_by_answer_function() -> None:
    from curiosity.rewards.questions import answer_signatures, build_pool

    by_program = build_pool(ScheduleConfig(pool_size=256), np.random.default_rng(0))
    by_answers = build_pool(
        ScheduleConfig(pool_size=256, dedup="answers"), np.random.default_rng(0)
    )
    assert len({q.program.key for q in by_program}) == 256  # the paper's S: distinct programs
    meanings = answer_signatures(by_program)
    assert len(set(meanings)) < 64  # ... with far fewer answer functions among them
    kept = answer_signatures(by_answers)
    assert (
        len(set(kept)) == len(kept) == len(set(answer_signatures(enumerate_questions("one_hop"))))
    )  # one question per answer function, all of them
    with pytest.raises(ValueError, match="dedup must be one of"):
        ScheduleConfig(dedup="text")
