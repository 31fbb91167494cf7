"""Rewards, termination and start states of the three tasks."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import curiosity
from curiosity.env.tasks import OrderingTask
from curiosity.lang import compile_questions, parse_question

# cyan, purple, green, blue left to right in a shallow zig-zag; red (index 0) placed separately.
_ZIGZAG = {
    "cyan": (-0.47, 0.0),
    "purple": (-0.235, 0.13),
    "green": (0.0, 0.0),
    "blue": (0.235, 0.13),
}
_ORDER = ("red", "blue", "green", "purple", "cyan")


def _positions(red: tuple[float, float]) -> np.ndarray:
    table = dict(_ZIGZAG, red=red)
    return np.array([table[c] for c in _ORDER])


def _make(**kwargs: object) -> gym.Env:
    return gym.make(curiosity.ENV_ID, obs_type="state", disable_env_checker=True, **kwargs)


def test_none_task_never_rewards_and_truncates_at_limit() -> None:
    env = _make(task="none", max_episode_steps=5)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for t in range(5):
        _, reward, terminated, truncated, info = env.step(int(rng.integers(40)))
        assert reward == 0.0 and not terminated and not info["is_success"]
        assert truncated == (t == 4)
    env.close()


def test_goal_rewards_and_terminates_when_it_becomes_true(spread_positions: np.ndarray) -> None:
    goal = "There is a blue sphere; are there any red spheres to the left of it?"
    env = _make(task="goal", goal=goal)
    # red (-0.35, -0.05) and blue (0.35, -0.05) are exactly 0.7 apart: not 'left' yet.
    _, info = env.reset(options={"object_positions": spread_positions})
    assert info["goal"] == goal and not info["is_success"]
    _, reward, terminated, truncated, info = env.step(8 * 3 + 2)  # push purple away: no change
    assert reward == 0.0 and not terminated
    _, reward, terminated, truncated, info = env.step(8 * 0 + 0)  # push red towards blue (+x)
    assert reward == 1.0 and terminated and not truncated and info["is_success"]
    env.close()


def test_goal_given_at_reset_and_already_true_is_refused(spread_positions: np.ndarray) -> None:
    env = _make(task="goal")
    true_goal = "There is a red sphere; are there any green spheres right of it?"
    with pytest.raises(ValueError, match="already solve"):
        env.reset(options={"object_positions": spread_positions, "goal": true_goal})
    env.close()


@pytest.mark.parametrize("family", ["one_hop", "two_hop", "three_hop"])
def test_sampled_goal_never_true_at_reset(family: str) -> None:
    env = _make(task="goal", goal_family=family)
    goals = set()
    for seed in range(60):
        _, info = env.reset(seed=seed)
        question = parse_question(info["goal"])
        assert question.family == family
        assert not compile_questions([question]).answer(info["object_positions"])[0]
        goals.add(info["goal"])
    assert len(goals) > 30  # sampled per episode, not fixed
    env.close()


def test_fixed_goal_never_true_at_reset() -> None:
    goal = "There is a green sphere; are there any cyan rubber balls in front of it?"
    env = _make(task="goal", goal=goal)
    compiled = compile_questions([parse_question(goal)])
    for seed in range(100):
        _, info = env.reset(seed=seed)
        assert not compiled.answer(info["object_positions"])[0]
    env.close()


def test_ordering_rewards_ten_and_terminates() -> None:
    env = _make(task="ordering")
    _, info = env.reset(options={"object_positions": _positions(red=(0.47, 0.5))})
    assert not info["is_success"]
    _, reward, terminated, _, info = env.step(8 * 0 + 3)  # push red towards the camera (-y)
    assert reward == 10.0 and terminated and info["is_success"]
    env.close()


def test_ordering_start_state_is_never_solved() -> None:
    env = _make(task="ordering")
    with pytest.raises(ValueError, match="already solve"):
        env.reset(options={"object_positions": _positions(red=(0.47, 0.0))})
    task = env.unwrapped.task
    for seed in range(200):
        _, info = env.reset(seed=seed)
        assert not task.solved(info["object_positions"])
    env.close()


def test_ordering_y_spread_bound() -> None:
    solved = _positions(red=(0.47, 0.0))
    assert OrderingTask().solved(solved)
    assert OrderingTask(y_spread_max=0.26).solved(solved)
    assert not OrderingTask(y_spread_max=0.1).solved(solved)


def test_ordering_rule_equals_four_one_hop_statements() -> None:
    order = ["cyan", "purple", "green", "blue", "red"]
    statements = [
        parse_question(f"There is a {a} sphere; are there any {b} spheres to the right of it?")
        for a, b in zip(order, order[1:], strict=False)
    ]
    compiled = compile_questions(statements)
    task = OrderingTask()
    rng = np.random.default_rng(0)
    base = _positions(red=(0.47, 0.0))
    agree = 0
    for _ in range(2000):
        scene = base + rng.normal(0, 0.08, size=base.shape)
        assert task.solved(scene) == bool(compiled.answer(scene).all())
        agree += task.solved(scene)
    assert 50 < agree < 1950  # both outcomes were exercised


def test_task_batch_equals_each_tasks_own_evaluation() -> None:
    """Worlds with different fixed goals, evaluated together, as each task alone would."""
    from curiosity.env.placement import sample_positions
    from curiosity.env.tasks import GoalTask, TaskBatch
    from curiosity.lang import enumerate_questions

    questions = enumerate_questions("one_hop")
    tasks = [GoalTask(goal=questions[i].text) for i in (0, 5, 0, 17)]
    batch = TaskBatch(tasks)
    rng = np.random.default_rng(0)
    for _ in range(50):
        positions = np.stack([np.c_[sample_positions(rng), np.full(5, -0.195)] for _ in tasks])
        rewards, success = batch.evaluate(positions)
        alone = [t.evaluate(p) for t, p in zip(tasks, positions, strict=True)]
        assert list(success) == [o.success for o in alone]
        assert list(rewards) == [o.reward for o in alone]


def test_the_ordering_ladder_loosens_only_the_direction() -> None:
    from curiosity.env.tasks import LADDER, RUNGS, OrderingTask, rung_rule
    from curiosity.training import config
    from curiosity.training.envs import env_kwargs

    assert config.RUNGS == RUNGS  # the config's copy, kept free of world imports
    assert [LADDER[r].min_cosine for r in RUNGS] == sorted(
        (LADDER[r].min_cosine for r in RUNGS), reverse=True
    )  # hardest first
    # a state solved by a harder rung is solved by every easier one, and r10 takes more states
    rng = np.random.default_rng(0)
    states = rng.uniform(-0.6, 0.6, size=(20000, 5, 3))
    states[..., 2] = 0.0
    tasks = [OrderingTask(**{"min_cosine": rung_rule(r)["ordering_min_cosine"]}) for r in RUNGS]
    solved = np.stack([t.solved_many(states) for t in tasks])
    assert np.all(solved[:-1] <= solved[1:]) and solved[-1].sum() > solved[0].sum()
    cfg = config.TrainConfig(task="ordering", rung="r3", obs="state", goal=None)
    assert env_kwargs(cfg, False)["ordering_min_cosine"] == LADDER["r3"].min_cosine
    assert "ordering_min_cosine" not in env_kwargs(config.TrainConfig(task="ordering"), False)
    with pytest.raises(ValueError, match="unknown rung"):
        rung_rule("r9")


def test_the_configs_choice_lists_match_the_parts_that_take_them() -> None:
    """TrainConfig's copies of the env's observation kinds and the question pool's retirement
    rates and dedup modes (kept there so that reading a config imports no world code) are the
    lists those parts accept."""
    from curiosity.env.clevr_env import OBS_TYPES
    from curiosity.rewards.questions import DEDUPS, RATES
    from curiosity.training import config

    assert config.OBSERVATIONS == OBS_TYPES
    assert config.RETIRE_RATES == RATES
    assert config.POOL_DEDUPS == DEDUPS
