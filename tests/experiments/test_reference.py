"""Reference policies: the greedy planner's measure of progress, its look-ahead on real physics,
reproducible rows whatever the number of workers, and the command's errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from curiosity.cli import main
from curiosity.env import actions
from curiosity.env.tasks import OrderingTask, make_task
from curiosity.experiments.reference import (
    Progress,
    Setting,
    env_for,
    evaluate_references,
    greedy_action,
    parse_settings,
    wilson_interval,
)

# cyan, purple, green, blue, red from left to right (objects in the order red, blue, green,
# purple, cyan), 0.5 apart on a line: the ordering rule holds
LINE = np.array([[1.0, 0, 0], [0.5, 0, 0], [0.0, 0, 0], [-0.5, 0, 0], [-1.0, 0, 0]])


def test_progress_of_the_ordering_task() -> None:
    progress = Progress(OrderingTask())
    solved = progress.score(LINE[None])[0]
    swapped = LINE.copy()
    swapped[[0, 1]] = swapped[[1, 0]]  # red and blue swapped: two adjacent pairs fail
    apart = LINE * 1.5  # 0.75 apart: holds only at looser distances
    far = LINE * 2.0  # 1.0 apart: no pair holds at the world's thresholds
    scores = progress.score(np.stack([swapped, apart, far]))
    assert solved == 1e6 and np.all(scores < solved)
    assert scores[1] > scores[2]  # closer to the rule's distance, more relaxations hold
    assert OrderingTask().pairs_holding(np.stack([LINE, swapped, far])).tolist() == [4, 2, 0]


def test_progress_of_a_goal() -> None:
    task = make_task("goal", goal="There is a red sphere; are there any blue spheres right of it?")
    progress = Progress(task)
    red, blue = 0, 1
    state = np.zeros((3, 5, 3))
    state[:, :, 0] = np.arange(5) * 2.0 - 4  # everything far apart
    state[0, blue] = state[0, red] + [0.5, 0, 0]  # blue right of red: the goal holds
    state[1, blue] = state[1, red] + [0.9, 0.3, 0]  # nearly: holds at looser thresholds
    scores = progress.score(state)
    assert scores[0] == 1e6 and scores[0] > scores[1] > scores[2]


def test_greedy_look_ahead_takes_the_best_push_and_restores_the_state() -> None:
    env = env_for(Setting("ordering", "r10"), max_episode_steps=10)
    env.reset(seed=3)
    before = env.physics.get_state()
    progress = Progress(env.task)
    rng = np.random.default_rng(0)
    action = greedy_action(env, progress, rng)
    after = env.physics.get_state()
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))
    outcomes = []
    for a in range(env.action_space.n):  # every push from the same state, on the real physics
        env.physics.set_state(*before)
        actions.execute(env.physics, env.action_type, a)
        outcomes.append(env.physics.object_positions())
    scores = progress.score(np.stack(outcomes))
    assert scores[action] == scores.max()
    env.close()


@pytest.mark.slow
def test_rows_do_not_depend_on_workers_and_greedy_beats_random() -> None:
    settings = [Setting("goal"), Setting("ordering", "r10")]
    counts = {"random": 60, "greedy": 6}
    one = evaluate_references(settings, episodes=counts, max_episode_steps=20, jobs=1)
    two = evaluate_references(settings, episodes=counts, max_episode_steps=20, jobs=2)
    assert one == two
    rate = {(r["task"], r["policy"]): r["success_rate"] for r in one}
    assert rate[("goal", "greedy")] > rate[("goal", "random")]
    assert rate[("ordering", "greedy")] > rate[("ordering", "random")]
    assert all(r["ci_low"] <= r["success_rate"] <= r["ci_high"] for r in one)


def test_wilson_interval_and_settings() -> None:
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)
    assert wilson_interval(5, 10)[0] == pytest.approx(0.2366, abs=1e-4)
    assert parse_settings("goal, ordering/r3,ordering") == [
        Setting("goal"),
        Setting("ordering", "r3"),
        Setting("ordering", "full"),
    ]
    with pytest.raises(ValueError, match="unknown setting 'goal/r3'"):
        parse_settings("goal/r3")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--settings", "ordering/r7"], "unknown setting 'ordering/r7'"),
        (["--policies", "clever"], "--policies: expected random and/or greedy"),
        (["--out", "no/such/dir/ref.csv"], "directory no/such/dir does not exist"),
    ],
)
def test_reference_errors(
    args: list[str],
    message: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["reference", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
