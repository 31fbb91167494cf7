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

Each task also decides whether a sampled start state is acceptable: no task starts solved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from curiosity.env.scene_xml import OBJECT_COLORS
from curiosity.lang import (
    Question,
    compile_questions,
    enumerate_questions,
    parse_question,
    relation_tensor,
)
from curiosity.lang.relations import RELATION_MAX_DISTANCE, RELATION_MIN_COSINE, RELATIONS

TASKS: tuple[str, ...] = ("none", "goal", "ordering")
ORDERING: tuple[str, ...] = ("cyan", "purple", "green", "blue", "red")
"""The paper's colour order, left to right."""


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
        self._compiled = compile_questions([self._fixed]) if self._fixed is not None else None

    def set_goal(self, goal: str | Question) -> None:
        """Fix the goal (for the next and later episodes)."""
        self._fixed = parse_question(goal) if isinstance(goal, str) else goal
        self.question = self._fixed
        self._compiled = compile_questions([self._fixed])

    def start(self, positions: NDArray[np.float64], rng: np.random.Generator) -> bool:
        if self._fixed is not None:
            assert self._compiled is not None
            return not bool(self._compiled.answer(positions)[0])
        assert self._compiled_candidates is not None
        false_ones = np.flatnonzero(~self._compiled_candidates.answer(positions))
        if false_ones.size == 0:
            return False
        self.question = self._candidates[int(rng.choice(false_ones))]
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
        rel = relation_tensor(
            np.asarray(positions), min_cosine=self.min_cosine, max_distance=self.max_distance
        )
        if not bool(np.all(rel[self._relation, self._left, self._right])):
            return False
        if self.y_spread_max is not None:
            y = np.asarray(positions)[:, 1]
            return bool(y.max() - y.min() <= self.y_spread_max)
        return True

    def start(self, positions: NDArray[np.float64], rng: np.random.Generator) -> bool:
        return not self.solved(positions)

    def evaluate(self, positions: NDArray[np.float64]) -> Outcome:
        success = self.solved(positions)
        return Outcome(self.reward if success else 0.0, success)

    @property
    def description(self) -> str:
        return "order the objects " + ", ".join(ORDERING) + " from left to right"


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
