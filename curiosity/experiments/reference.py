"""Reference rows of the studies: a random policy (the floor) and a greedy planner (a ceiling).

Every learning curve of a study is read against two policies that learn nothing, evaluated on
the same tasks, rungs, time limit and start states as the runs:

* ``random``: a uniformly random push every step;
* ``greedy``: a one-step look-ahead planner. At every step it tries each of the 40 pushes on a
  copy of the physics state and takes the one that leaves the task closest to solved (ties
  broken at random). "Closest" is the task's rule at a ladder of :data:`RELAXATIONS` of the
  relation thresholds: the score of a state is the number of relaxations at which the rule
  already holds, plus, for the ordering task, the fraction of adjacent pairs that hold at the
  task's own thresholds. A push that solves the task scores highest.

Episode ``i`` of a reference row starts from the env reset with ``seed + i``, and the policy
draws its actions from a generator seeded with ``(seed, i)``, so a row is the same whatever the
number of worker processes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import NDArray

from curiosity.errors import InputError
from curiosity.experiments.presets import LADDER
from curiosity.world import EPISODE_STEPS

POLICIES: tuple[str, ...] = ("random", "greedy")
RELAXATIONS: tuple[tuple[float, float], ...] = (
    (0.6, 0.7),
    (0.45, 0.8),
    (0.3, 0.9),
    (0.15, 1.0),
    (0.0, 1.2),
    (-0.3, 1.5),
    (-0.6, 2.0),
)
"""(min_cosine, max_distance) of the relation, from the world's own outwards (the greedy
planner's measure of progress; each is looser than the one before)."""


@dataclass(frozen=True)
class Setting:
    """A task (and rung) that reference policies are evaluated on.

    Attributes:
        task: ``goal`` (the paper's dense goal) or ``ordering``.
        rung: The ordering rung (``full`` for the goal task).
    """

    task: str
    rung: str = "full"


def default_settings() -> list[Setting]:
    """The dense goal task and the ordering task on every rung (easiest first)."""
    return [Setting("goal"), *(Setting("ordering", r) for r in LADDER)]


def parse_settings(text: str) -> list[Setting]:
    """``goal,ordering/r3,ordering`` -> settings (``ordering`` alone is the full rule).

    Raises:
        ValueError: An unknown task or rung.
    """
    from curiosity.training.config import RUNGS

    settings = []
    for item in (s.strip() for s in text.split(",") if s.strip()):
        task, _, rung = item.partition("/")
        rung = rung or "full"
        known = task == "ordering" and rung in RUNGS or task == "goal" and rung == "full"
        if not known:
            raise InputError(
                f"unknown setting {item!r}; expected goal, ordering or "
                f"ordering/RUNG with RUNG in {RUNGS}"
            )
        settings.append(Setting(task, rung))
    if not settings:
        raise InputError("no setting given")
    return settings


class Progress:
    """How close a state is to solving a task (the greedy planner's score).

    Args:
        task: The env's task (an ``OrderingTask`` or a ``GoalTask`` with its episode's goal).
    """

    def __init__(self, task: Any) -> None:
        from curiosity.env.tasks import GoalTask, OrderingTask
        from curiosity.lang import compile_questions

        self._ordering: list[OrderingTask] = []
        self._goal: list[Any] = []
        self._base: OrderingTask | None = None
        levels = [
            (min(c, getattr(task, "min_cosine", c)), max(d, getattr(task, "max_distance", d)))
            for c, d in RELAXATIONS
        ]
        if isinstance(task, OrderingTask):
            self._base = task
            self._ordering = [_relaxed_ordering(task, c, d) for c, d in levels]
        elif isinstance(task, GoalTask):
            assert task.question is not None, "the goal task has no goal yet"
            self._goal = [
                compile_questions([task.question], min_cosine=c, max_distance=d) for c, d in levels
            ]
        else:
            raise ValueError(f"no progress measure for task {task.name!r}")

    def score(self, positions: NDArray[np.float64]) -> NDArray[np.float64]:
        """Scores of (B, 5, 3) states (higher is closer; solving the task scores highest)."""
        positions = np.asarray(positions)
        if self._base is not None:
            total = sum(t.solved_many(positions).astype(np.float64) for t in self._ordering)
            pairs = self._base.pairs_holding(positions)
            total = total + pairs / (self._base.pairs + 1)
            solved = self._base.solved_many(positions)
        else:
            total = sum(c.answer(positions)[:, 0].astype(np.float64) for c in self._goal)
            solved = self._goal[0].answer(positions)[:, 0]
        return np.where(solved, 1e6, total)


def _relaxed_ordering(task: Any, min_cosine: float, max_distance: float) -> Any:
    """An ordering task like ``task`` with other relation thresholds."""
    from curiosity.env.tasks import OrderingTask

    return OrderingTask(
        reward=task.reward,
        min_cosine=min_cosine,
        max_distance=max_distance,
        y_spread_max=task.y_spread_max,
    )


def greedy_action(env: Any, progress: Progress, rng: np.random.Generator) -> int:
    """The push whose outcome scores best, tried on a copy of ``env``'s physics state."""
    from curiosity.env import actions

    physics = env.physics
    qpos, qvel = physics.get_state()
    n = env.action_space.n
    outcomes = np.empty((n, *env.object_positions.shape))
    for a in range(n):
        physics.set_state(qpos, qvel)
        actions.execute(physics, env.action_type, a)
        outcomes[a] = physics.object_positions()
    physics.set_state(qpos, qvel)
    scores = progress.score(outcomes)
    best = np.flatnonzero(scores == scores.max())
    return int(rng.choice(best))


def env_for(setting: Setting, max_episode_steps: int = EPISODE_STEPS) -> Any:
    """The (state-observation) env a study's run on ``setting`` trains in."""
    from curiosity.env.clevr_env import ClevrRobotEnv
    from curiosity.training.config import TrainConfig
    from curiosity.training.envs import env_kwargs

    # parse_settings() and default_settings() give known tasks and rungs only
    task = cast("Literal['goal', 'ordering']", setting.task)
    rung = cast("Literal['full', 'r1', 'r3', 'r10']", setting.rung)
    config = TrainConfig(task=task, rung=rung, obs="state", max_episode_steps=max_episode_steps)
    kwargs = env_kwargs(config, False)
    kwargs.pop("frame_in_info", None)
    return ClevrRobotEnv(**kwargs)


def run_episodes(
    setting: Setting,
    policy: str,
    episodes: Sequence[int],
    *,
    seed: int,
    max_episode_steps: int = EPISODE_STEPS,
) -> list[tuple[int, bool, int]]:
    """Play the given episode indices; ``(index, success, steps)`` for each."""
    if policy not in POLICIES:
        raise ValueError(f"unknown reference policy {policy!r}; expected one of {POLICIES}")
    env = env_for(setting, max_episode_steps)
    results = []
    try:
        for i in episodes:
            env.reset(seed=seed + int(i))
            rng = np.random.default_rng([seed, int(i)])
            progress = Progress(env.task) if policy == "greedy" else None
            success, steps = False, 0
            while steps < max_episode_steps and not success:
                if progress is None:
                    action = int(rng.integers(env.action_space.n))
                else:
                    action = greedy_action(env, progress, rng)
                _, _, success, _, _ = env.step(action)
                steps += 1
            results.append((int(i), bool(success), steps))
    finally:
        env.close()
    return results


def _work(item: tuple[Setting, str, list[int], int, int]) -> list[tuple[int, bool, int]]:
    setting, policy, episodes, seed, max_steps = item
    return run_episodes(setting, policy, episodes, seed=seed, max_episode_steps=max_steps)


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score 95% interval of a success rate (sensible at 0 and n successes)."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


REFERENCE_FIELDS: tuple[str, ...] = (
    "task",
    "rung",
    "policy",
    "episodes",
    "successes",
    "success_rate",
    "ci_low",
    "ci_high",
    "median_steps_to_success",
    "max_episode_steps",
    "seed",
)


Outcome = tuple[int, bool, int]
"""An episode's ``(index, success, steps)``."""

CHUNK = 50
"""Episodes per work item (one worker's call of :func:`run_episodes`)."""


def reference_row(
    setting: Setting, policy: str, outcomes: list[Outcome], *, max_episode_steps: int, seed: int
) -> dict[str, Any]:
    """A policy's row on a setting from its episodes' outcomes: its success per episode with
    the Wilson 95% interval and the median steps of its successes (the fields of
    :data:`REFERENCE_FIELDS`)."""
    done = sorted(outcomes)
    wins = [steps for _, ok, steps in done if ok]
    low, high = wilson_interval(len(wins), len(done))
    return {
        "task": setting.task,
        "rung": setting.rung,
        "policy": policy,
        "episodes": len(done),
        "successes": len(wins),
        "success_rate": len(wins) / len(done),
        "ci_low": low,
        "ci_high": high,
        "median_steps_to_success": float(np.median(wins)) if wins else math.nan,
        "max_episode_steps": max_episode_steps,
        "seed": seed,
    }


def _play(
    items: list[tuple[Setting, str, list[int], int, int]],
    jobs: int,
    on_progress: Callable[[int], None] | None,
) -> dict[tuple[Setting, str], list[Outcome]]:
    """Every work item's episodes, in this process or in ``jobs`` spawned workers, by
    (setting, policy)."""
    outcomes: dict[tuple[Setting, str], list[Outcome]] = {}
    if jobs <= 1:
        results: Iterable[list[Outcome]] = map(_work, items)
        _collect(items, results, outcomes, on_progress)
    else:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            _collect(items, pool.imap(_work, items), outcomes, on_progress)
    return outcomes


def evaluate_references(
    settings: Iterable[Setting],
    *,
    policies: Sequence[str] = POLICIES,
    episodes: dict[str, int] | None = None,
    seed: int = 0,
    max_episode_steps: int = EPISODE_STEPS,
    jobs: int = 1,
    on_progress: Callable[[int], None] | None = None,
) -> list[dict[str, Any]]:
    """Success per episode of each policy on each setting.

    Args:
        settings: Tasks and rungs.
        policies: ``random`` and/or ``greedy``.
        episodes: Episodes per policy (default random 2000, greedy 200).
        seed: Episode ``i`` starts from the reset with ``seed + i``.
        max_episode_steps: The time limit (the studies' 100).
        jobs: Worker processes (results do not depend on it).
        on_progress: Called with the number of episodes just finished.

    Returns:
        One row per (setting, policy) with the fields of :data:`REFERENCE_FIELDS`.
    """
    counts = {"random": 2000, "greedy": 200, **(episodes or {})}
    settings = list(settings)
    for p in policies:
        if p not in POLICIES:
            raise ValueError(f"unknown reference policy {p!r}; expected one of {POLICIES}")
    items = [
        (s, p, list(range(lo, min(lo + CHUNK, counts[p]))), seed, max_episode_steps)
        for s in settings
        for p in policies
        for lo in range(0, counts[p], CHUNK)
    ]
    outcomes = _play(items, jobs, on_progress)
    return [
        reference_row(s, p, outcomes[(s, p)], max_episode_steps=max_episode_steps, seed=seed)
        for s in settings
        for p in policies
    ]


def _collect(
    items: list[Any],
    results: Iterable[list[tuple[int, bool, int]]],
    outcomes: dict[Any, list[tuple[int, bool, int]]],
    on_progress: Callable[[int], None] | None,
) -> None:
    for item, result in zip(items, results, strict=True):
        outcomes.setdefault((item[0], item[1]), []).extend(result)
        if on_progress is not None:
            on_progress(len(result))


__all__ = [
    "POLICIES",
    "RELAXATIONS",
    "REFERENCE_FIELDS",
    "Progress",
    "Setting",
    "default_settings",
    "evaluate_references",
    "greedy_action",
    "parse_settings",
    "reference_row",
    "run_episodes",
    "wilson_interval",
]
