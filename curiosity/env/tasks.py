"""Tasks of the CLEVR-Robot world: what is rewarded and when an episode terminates.

* ``"none"``: no extrinsic reward; episodes only truncate (pure exploration).
* ``"goal"`` (the paper's dense setting): a goal question such as "There is a green sphere; are
  there any cyan rubber balls in front of it?", given as text or sampled per episode among the
  questions of a family that are False at the start. Reward ``+1`` and ``terminated`` on the
  step it becomes True.
* ``"ordering"`` (the paper's sparse setting): colours cyan, purple, green, blue, red from left
  to right. Default rule: each adjacent pair satisfies the world's own 'right of' relation
  (unit direction . +x > 0.6 and centre distance < 0.7), optionally with all centres inside a
  vertical band. Reward ``+10`` and ``terminated`` on success.

The ordering rule is very strict: random pushing solves it in well under 1% of 100-step
episodes. :data:`LADDER` names looser rungs of it, for studies of sparsity: all five objects in
the same order and the world's distance threshold, with only the direction tolerance of 'right
of' widened (``min_cosine``), so each rung's successes include those of every harder rung.

Each task also decides whether a sampled start state is acceptable: no task starts solved.
:class:`TaskBatch` evaluates the tasks of many worlds at once (one relation computation for all
of them), with the same results as each task's own :meth:`Task.evaluate`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

from curiosity.lang import (
    GroundTruthAnswerer,
    Question,
    SceneBatch,
    compile_questions,
    enumerate_questions,
    parse_question,
    relation_tensor,
)
from curiosity.lang.relations import RELATIONS
from curiosity.world import OBJECT_COLORS, ORDERING, RELATION_MAX_DISTANCE, RELATION_MIN_COSINE

TASKS: tuple[str, ...] = ("none", "goal", "ordering")


@dataclass(frozen=True)
class Rung:
    """One rung of the ordering ladder.

    Attributes:
        name: The rung's name (``full``, ``r1``, ``r3``, ``r10``).
        min_cosine: The 'right of' direction threshold of each adjacent pair.
        nominal: Random-policy success per 100-step episode the rung was chosen for (its measured
            rate is reported by ``ane reference``; docs/results.md).
    """

    name: str
    min_cosine: float
    nominal: str


LADDER: dict[str, Rung] = {
    r.name: r
    for r in (
        Rung("full", RELATION_MIN_COSINE, "<0.3%"),  # the world's relation: 53 degrees
        Rung("r1", 0.4, "1%"),  # 66.4 degrees
        Rung("r3", 0.2, "3%"),  # 78.5 degrees
        Rung("r10", 0.0, "10%"),  # 90 degrees: strictly to the right, within 0.7
    )
}
"""The sparsity ladder of the ordering task, hardest first. ``full`` is the headline rule."""
RUNGS: tuple[str, ...] = tuple(LADDER)


def rung_rule(rung: str) -> dict[str, float]:
    """The ``ordering_*`` arguments of :func:`make_task` (and of the env) for a rung.

    Raises:
        ValueError: An unknown rung.
    """
    if rung not in LADDER:
        raise ValueError(f"unknown rung {rung!r}; expected one of {RUNGS}")
    return {"ordering_min_cosine": LADDER[rung].min_cosine}


def task_rule(task: str, rung: str) -> dict[str, float]:
    """The numbers behind a run's task that its config names only (the thresholds of a rung
    of the ordering ladder; nothing for the other tasks), recorded in its ``metadata.json`` so
    a run made under another version's rung is not resumed or extended under this one's.

    Raises:
        ValueError: An unknown rung of the ordering task.
    """
    return rung_rule(rung) if task == "ordering" else {}


def task_rule_change(stored: object, task: str, rung: str) -> str | None:
    """How a recorded :func:`task_rule` differs from this version's rule for ``task`` and
    ``rung`` (None: the same, or nothing recorded).

    Raises:
        ValueError: An unknown rung of the ordering task.
    """
    now = task_rule(task, rung)
    if not isinstance(stored, dict) or stored == now:
        return None
    return f"rung {rung} was {stored} when it was trained and is {now} now"


@dataclass(frozen=True)
class Outcome:
    """What a task says about a state: the extrinsic reward and whether it is solved."""

    reward: float
    success: bool


class Task:
    """Base class: no reward, never solved."""

    name = "none"

    def start(self, positions: NDArray[np.float64], rng: np.random.Generator) -> bool:
        """Prepare an episode on a sampled start state.

        Returns:
            False if this state must not start an episode (the task is already solved).
        """
        return True

    def evaluate(self, positions: NDArray[np.float64]) -> Outcome:
        """Reward and success of the state after a step."""
        return Outcome(0.0, False)

    @property
    def description(self) -> str:
        """Human-readable goal of the current episode ("" when there is none)."""
        return ""


class GoalTask(Task):
    """Make a goal question True.

    Args:
        goal: The goal text (fixed for every episode), or None to sample one per episode.
        family: Family of sampled goals (``"one_hop"``, ``"two_hop"``, ...).
        reward: Reward on success.
    """

    name = "goal"

    def __init__(self, goal: str | None = None, family: str = "one_hop", reward: float = 1.0):
        self.reward = float(reward)
        self.family = family
        self._fixed: Question | None = parse_question(goal) if goal is not None else None
        self._candidates: list[Question] = [] if goal is not None else enumerate_questions(family)
        self._compiled_candidates = (
            compile_questions(self._candidates) if self._candidates else None
        )
        self.question: Question | None = self._fixed
        self.candidate: int | None = None
        """Index of the current goal among the sampled candidates (None for a fixed goal)."""
        self._compiled = compile_questions([self._fixed]) if self._fixed is not None else None

    def set_goal(self, goal: str | Question) -> None:
        """Fix the goal (for the next and later episodes)."""
        self._fixed = parse_question(goal) if isinstance(goal, str) else goal
        self.question = self._fixed
        self.candidate = None
        self._compiled = compile_questions([self._fixed])

    def set_candidate(self, index: int) -> None:
        """Make sampled candidate ``index`` this episode's goal (restoring a saved episode).

        Raises:
            ValueError: For a fixed goal, or an index out of range.
        """
        if self._fixed is not None or not 0 <= index < len(self._candidates):
            raise ValueError(f"no sampled goal candidate {index}")
        self.candidate = int(index)
        self.question = self._candidates[self.candidate]
        self._compiled = compile_questions([self.question])

    def start(self, positions: NDArray[np.float64], rng: np.random.Generator) -> bool:
        if self._fixed is not None:
            assert self._compiled is not None
            return not bool(self._compiled.answer(positions)[0])
        assert self._compiled_candidates is not None
        false_ones = np.flatnonzero(~self._compiled_candidates.answer(positions))
        if false_ones.size == 0:
            return False
        self.candidate = int(rng.choice(false_ones))
        self.question = self._candidates[self.candidate]
        self._compiled = compile_questions([self.question])
        return True

    def evaluate(self, positions: NDArray[np.float64]) -> Outcome:
        assert self._compiled is not None, "start() must be called before evaluate()"
        success = bool(self._compiled.answer(positions)[0])
        return Outcome(self.reward if success else 0.0, success)

    @property
    def description(self) -> str:
        return self.question.text if self.question is not None else ""


class OrderingTask(Task):
    """Arrange the objects cyan, purple, green, blue, red from left to right.

    Args:
        reward: Reward on success (the paper's +10).
        min_cosine: The 'right of' direction threshold for each adjacent pair.
        max_distance: The 'right of' distance threshold for each adjacent pair.
        y_spread_max: If set, all centres must also lie within a vertical band this wide.
    """

    name = "ordering"

    def __init__(
        self,
        reward: float = 10.0,
        min_cosine: float = RELATION_MIN_COSINE,
        max_distance: float = RELATION_MAX_DISTANCE,
        y_spread_max: float | None = None,
    ) -> None:
        self.reward = float(reward)
        self.min_cosine = float(min_cosine)
        self.max_distance = float(max_distance)
        self.y_spread_max = None if y_spread_max is None else float(y_spread_max)
        order = [OBJECT_COLORS.index(c) for c in ORDERING]
        self._left = np.array(order[:-1])
        self._right = np.array(order[1:])
        self._relation = RELATIONS.index("right")

    def solved(self, positions: NDArray[np.float64]) -> bool:
        """Whether the ordering rule holds for (5, 2|3) centres."""
        return bool(self.solved_many(np.asarray(positions)[None])[0])

    @property
    def pairs(self) -> int:
        """Adjacent pairs of the rule (4)."""
        return len(self._left)

    def pairs_holding(self, positions: NDArray[np.float64]) -> NDArray[np.int64]:
        """How many adjacent pairs satisfy 'right of', for (B, 5, 2|3) centres."""
        return self._pair_relations(np.asarray(positions)).sum(axis=1)

    def _pair_relations(self, positions: NDArray[np.float64]) -> NDArray[np.bool_]:
        rel = relation_tensor(positions, min_cosine=self.min_cosine, max_distance=self.max_distance)
        return rel[:, self._relation, self._left, self._right]

    def solved_many(self, positions: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether the ordering rule holds, for (B, 5, 2|3) centres at once."""
        positions = np.asarray(positions)
        solved = np.all(self._pair_relations(positions), axis=1)
        if self.y_spread_max is not None:
            y = positions[:, :, 1]
            solved &= y.max(axis=1) - y.min(axis=1) <= self.y_spread_max
        return solved

    @property
    def rule(self) -> tuple[float, float, float | None]:
        """The thresholds that define the rule (tasks with equal rules evaluate together)."""
        return (self.min_cosine, self.max_distance, self.y_spread_max)

    def start(self, positions: NDArray[np.float64], rng: np.random.Generator) -> bool:
        return not self.solved(positions)

    def evaluate(self, positions: NDArray[np.float64]) -> Outcome:
        success = self.solved(positions)
        return Outcome(self.reward if success else 0.0, success)

    @property
    def description(self) -> str:
        return "order the objects " + ", ".join(ORDERING) + " from left to right"


class TaskBatch:
    """The tasks of many worlds, evaluated together.

    The worlds' tasks must be of one kind (and, for ordering, one rule); goal tasks may each
    have their own goal. Each call computes the relation tensor of all worlds once.

    Args:
        tasks: One task per world, in world order (kept by reference: goals sampled by
            :meth:`Task.start` are seen by the next :meth:`evaluate`).
    """

    def __init__(self, tasks: Sequence[Task]) -> None:
        self.tasks = list(tasks)
        kinds = {type(t) for t in self.tasks}
        if len(kinds) != 1:
            names = sorted(k.__name__ for k in kinds)
            raise ValueError(f"a task batch needs tasks of one kind, got {names}")
        first = self.tasks[0]
        rules = {getattr(t, "rule", None) for t in self.tasks}
        if isinstance(first, OrderingTask) and len(rules) != 1:
            raise ValueError("the ordering tasks of a batch must share one rule")
        self._rewards = np.array([getattr(t, "reward", 0.0) for t in self.tasks], np.float64)
        self._answerer = GroundTruthAnswerer(cache_size=64)  # compiled goal sets, LRU

    def evaluate(
        self,
        positions: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Rewards and successes of (B, 5, 3) states, world b under task b.

        Returns:
            ``(rewards, success)``, each of shape (B,); equal to each task's :meth:`Task.evaluate`.
        """
        first = self.tasks[0]
        if isinstance(first, OrderingTask):
            success = first.solved_many(positions)
        elif isinstance(first, GoalTask):
            success = self._goals_hold(positions)
        else:
            success = np.zeros(len(self.tasks), bool)
        return np.where(success, self._rewards, 0.0), success

    def _goals_hold(self, positions: NDArray[np.float64]) -> NDArray[np.bool_]:
        tasks: list[GoalTask] = self.tasks  # type: ignore[assignment]
        rows = np.arange(len(tasks))
        first = tasks[0]
        sampled = first._compiled_candidates
        if sampled is not None and all(
            t.candidate is not None and t.family == first.family for t in tasks
        ):  # per-episode goals of one family: answer every candidate, pick each world's own
            candidates = cast("list[int]", [t.candidate for t in tasks])  # none is None
            return sampled.answer(positions)[rows, candidates]
        questions = [t.question for t in tasks]
        if any(q is None for q in questions):
            raise ValueError("start() must be called before evaluate()")
        asked = cast("list[Question]", questions)  # none is None
        by_key = {q.program.key: q for q in asked}
        column = {key: i for i, key in enumerate(by_key)}
        answers = self._answerer.answer(list(by_key.values()), SceneBatch(positions=positions))
        return answers[rows, [column[q.program.key] for q in asked]]


def make_task(
    task: str,
    *,
    goal: str | None = None,
    goal_family: str = "one_hop",
    goal_reward: float = 1.0,
    ordering_reward: float = 10.0,
    ordering_min_cosine: float = RELATION_MIN_COSINE,
    ordering_max_distance: float = RELATION_MAX_DISTANCE,
    ordering_y_spread: float | None = None,
) -> Task:
    """Build a task by name (see the module docstring)."""
    if task == "none":
        if goal is not None:
            raise ValueError("a goal was given but task='none'; use task='goal'")
        return Task()
    if task == "goal":
        return GoalTask(goal=goal, family=goal_family, reward=goal_reward)
    if task == "ordering":
        return OrderingTask(
            reward=ordering_reward,
            min_cosine=ordering_min_cosine,
            max_distance=ordering_max_distance,
            y_spread_max=ordering_y_spread,
        )
    raise ValueError(f"unknown task {task!r}; expected one of {TASKS}")
