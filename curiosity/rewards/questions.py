"""The question schedule of Ask & Explore (Kaur et al., Algorithm 1 and appendix B).

* ``S``: a set of ``M`` questions, built from environment descriptions (balanced True/False
  questions about sampled scenes, ``sample_balanced``) until ``M`` distinct programs are in it.
  Questions are identified by their program, not their wording. Distinct programs can still
  share one answer function ("j right of i" is "i left of j"; every object is rubber):
  ``dedup="answers"`` (a deviation, for the density study) keeps one question per answer
  function, judged on :data:`SIGNATURE_SCENES` fixed random scenes.
* ``D``: a table of ``K x n`` questions taken from ``S`` (K = rollout length, n = questions per
  step); its rows are shuffled at the start of every rollout and row ``j`` is asked at step
  ``j`` of the rollout.
* ``C``: flip counts. When a question's flip rate reaches ``alpha`` it is retired and replaced
  everywhere in ``D`` by the next question of ``S`` (index 0); retired questions never return.

Decisions where the paper is silent:

* Parallel environments share one ``S``, ``D`` and ``C``: at step ``j`` every env asks row
  ``D[j]``; flips are counted over all envs.
* Flip rate: by default the paper's Algorithm 1, ``C[q] / beta`` with beta the rollout index,
  scaled by the number of envs (``C[q] / (beta * E) >= alpha``), so with one env it is the
  literal algorithm. ``rate="asked"`` uses flips / times asked (the appendix's "650 flips out of
  the 1000 times it was sampled"), which is fairer to questions that entered ``D`` late.
* If ``n * K`` exceeds ``M`` (e.g. n = 8 one-hop questions per step: 1024 > 320 one-hop
  programs), ``D`` is filled from ``S`` until it runs out and the remaining slots repeat
  questions already in ``D``; a retired question is replaced in all its slots.
* When ``S`` runs out, a question that reaches ``alpha`` stays in ``D`` (and keeps rewarding);
  this is counted as ``exhausted``. The authors' code stopped training at that point instead.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from curiosity.lang import Question, enumerate_questions, parse_question, sample_balanced
from curiosity.world import NUM_OBJECTS, OBJECT_Z

RATES: tuple[str, ...] = ("rollouts", "asked")
DEDUPS: tuple[str, ...] = ("program", "answers")
SIGNATURE_SCENES = 4096
"""Random scenes on which two questions with the same answers count as one meaning."""


@dataclass(frozen=True)
class ScheduleConfig:
    """Parameters of the question schedule.

    Attributes:
        family: Question family (``one_hop``, ``two_hop``, ``three_hop``).
        questions_per_step: ``n``, questions asked at every step.
        rollout_length: ``K``, steps per rollout (PPO's ``n_steps``).
        pool_size: ``M``, questions in ``S`` at the start (capped at the family's size).
        alpha: Retirement threshold on the flip rate (0.5 <= alpha <= 1 in the paper).
        rate: ``rollouts`` (Algorithm 1) or ``asked`` (flips per time asked).
        descriptions_per_scene: Questions drawn from each sampled scene while building ``S``.
        dedup: ``program`` (the paper: one question per program) or ``answers`` (one per
            answer function; a deviation).
    """

    family: str = "one_hop"
    questions_per_step: int = 1
    rollout_length: int = 128
    pool_size: int = 256
    alpha: float = 0.9
    rate: str = "rollouts"
    descriptions_per_scene: int = 20
    dedup: str = "program"

    def __post_init__(self) -> None:
        if self.questions_per_step < 1:
            raise ValueError(f"questions per step must be >= 1, got {self.questions_per_step}")
        if self.rollout_length < 1 or self.pool_size < 1:
            raise ValueError("rollout length and pool size must be positive")
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha}")
        if self.rate not in RATES:
            raise ValueError(f"rate must be one of {RATES}, got {self.rate!r}")
        if self.dedup not in DEDUPS:
            raise ValueError(f"dedup must be one of {DEDUPS}, got {self.dedup!r}")


def answer_signatures(questions: Sequence[Question]) -> list[bytes]:
    """Each question's answers on :data:`SIGNATURE_SCENES` fixed random scenes (equal bytes: the
    same answer function, as far as those scenes tell)."""
    from curiosity.env.placement import sample_positions
    from curiosity.lang import compile_questions

    rng = np.random.default_rng(20260101)  # fixed: the same meanings in every run
    z = np.full((NUM_OBJECTS, 1), OBJECT_Z)
    scenes = np.stack(
        [np.concatenate([sample_positions(rng), z], axis=1) for _ in range(SIGNATURE_SCENES)]
    )
    answers = compile_questions(list(questions)).answer(scenes)
    return [np.packbits(answers[:, i]).tobytes() for i in range(answers.shape[1])]


def build_pool(config: ScheduleConfig, rng: np.random.Generator) -> list[Question]:
    """``S``: distinct questions from descriptions of random scenes, in order of discovery
    (distinct programs, or with ``dedup="answers"`` distinct answer functions)."""
    from curiosity.env.placement import sample_positions

    family = enumerate_questions(config.family)
    meaning: dict[str, Any] = {q.program.key: q.program.key for q in family}
    if config.dedup == "answers":
        meaning = dict(zip(meaning, answer_signatures(family), strict=True))
    target = min(config.pool_size, len(set(meaning.values())))
    pool: dict[Any, Question] = {}
    per_scene = min(config.descriptions_per_scene, len(family))
    for _ in range(100_000):
        if len(pool) >= target:
            break
        xy = sample_positions(rng)
        positions = np.concatenate([xy, np.full((NUM_OBJECTS, 1), OBJECT_Z)], axis=1)
        for question, _answer in sample_balanced(
            positions, rng, families=(config.family,), n=per_scene
        ):
            pool.setdefault(meaning[question.program.key], question)
            if len(pool) >= target:
                break
    return list(pool.values())


class QuestionSchedule:
    """``S``, ``D`` and ``C`` of Algorithm 1, shared by all parallel environments.

    Args:
        config: The schedule's parameters.
        n_envs: Parallel environments asking ``D``'s rows.
        seed: Seed of pool building and row shuffling.
    """

    def __init__(self, config: ScheduleConfig, n_envs: int, seed: int) -> None:
        self.config = config
        self.n_envs = int(n_envs)
        self.rng = np.random.default_rng(seed)
        self.questions: list[Question] = build_pool(config, self.rng)  # registry, by index
        order = list(range(len(self.questions)))
        self.rng.shuffle(order)
        k, n = config.rollout_length, config.questions_per_step
        table = order[: k * n]
        reused = 0
        while len(table) < k * n:  # S ran out while filling D: repeat D's questions
            table.append(table[reused % len(order)])
            reused += 1
        self.table: NDArray[np.int64] = np.array(table, dtype=np.int64).reshape(k, n)
        self.reserve: list[int] = order[k * n :]  # what is left of S, index 0 first
        self.flips = np.zeros(len(self.questions), np.int64)
        self.asked = np.zeros(len(self.questions), np.int64)
        self.retired: list[int] = []
        self.exhausted = 0
        self.rollout = 0  # beta - 1
        self.step_in_rollout = 0
        self.row_order = np.arange(k)
        self._start_rollout()

    def _start_rollout(self) -> None:
        self.row_order = self.rng.permutation(self.config.rollout_length)
        self.step_in_rollout = 0

    @property
    def current(self) -> NDArray[np.int64]:
        """Indices (into :attr:`questions`) of the ``n`` questions of this step."""
        return self.table[self.row_order[self.step_in_rollout]]

    def current_questions(self) -> list[Question]:
        """The questions of this step."""
        return [self.questions[i] for i in self.current]

    def record(self, flipped: NDArray[np.bool_]) -> int:
        """Count this step's flips, retire and replace questions, advance to the next step.

        Args:
            flipped: (n_envs, n) whether each env's answer to each question changed.

        Returns:
            The number of questions retired at this step.
        """
        ids = self.current
        flipped = np.asarray(flipped, bool).reshape(self.n_envs, len(ids))
        np.add.at(self.asked, ids, self.n_envs)
        np.add.at(self.flips, ids, flipped.sum(axis=0))
        beta = self.rollout + 1
        retired_now = 0
        for q in dict.fromkeys(int(i) for i in ids[flipped.any(axis=0)]):
            denominator = beta * self.n_envs if self.config.rate == "rollouts" else self.asked[q]
            if self.flips[q] / denominator >= self.config.alpha and q not in self.retired:
                if not self.reserve:
                    self.exhausted += 1
                    continue
                self.table[self.table == q] = self.reserve.pop(0)
                self.retired.append(q)
                retired_now += 1
        self.step_in_rollout += 1
        if self.step_in_rollout == self.config.rollout_length:
            self.rollout += 1
            self._start_rollout()
        return retired_now

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly (JSON-friendly)."""
        return {
            "config": asdict(self.config),
            "n_envs": self.n_envs,
            "questions": [{"text": q.text, "program": q.program.key} for q in self.questions],
            "table": self.table.tolist(),
            "reserve": list(self.reserve),
            "flips": self.flips.tolist(),
            "asked": self.asked.tolist(),
            "retired": list(self.retired),
            "exhausted": self.exhausted,
            "rollout": self.rollout,
            "step_in_rollout": self.step_in_rollout,
            "row_order": self.row_order.tolist(),
            "rng": self.rng.bit_generator.state,
        }

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> QuestionSchedule:
        """Inverse of :meth:`state_dict`."""
        self = cls.__new__(cls)
        self.config = ScheduleConfig(**state["config"])
        self.n_envs = int(state["n_envs"])
        self.questions = []
        for entry in state["questions"]:
            question = parse_question(entry["text"])
            if question.program.key != entry["program"]:
                raise ValueError(f"question {entry['text']!r} no longer parses to its program")
            self.questions.append(question)
        self.table = np.array(state["table"], np.int64)
        self.reserve = [int(i) for i in state["reserve"]]
        self.flips = np.array(state["flips"], np.int64)
        self.asked = np.array(state["asked"], np.int64)
        self.retired = [int(i) for i in state["retired"]]
        self.exhausted = int(state["exhausted"])
        self.rollout = int(state["rollout"])
        self.step_in_rollout = int(state["step_in_rollout"])
        self.row_order = np.array(state["row_order"], np.int64)
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = state["rng"]
        return self

    def all_questions(self) -> Sequence[Question]:
        """Every question the schedule may ask (the pool, by index)."""
        return self.questions
