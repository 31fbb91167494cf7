"""Which questions are asked about a frame: balanced True/False per family, spread over colours
and relations, optionally avoiding held-out (colour, relation, colour) triples.

Answers are computed on meanings: every family is enumerated once with the material slots unset
(80 one-hop, 960 two-hop, 1920 three-hop meanings) and answered in one batched call per frame.
In the default world every object is rubber, so a material word never changes an answer; each
sampled question then gets its material slots ("", "rubber") and its wording (synonyms) at
random, and the file stores that exact program, re-checked by the tests.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from curiosity.lang import Question, compile_questions, enumerate_questions, make_question
from curiosity.lang.templates import load_grammar
from curiosity.lang.text import render_uniforms

MATERIAL_CHOICES: tuple[str, ...] = ("", "rubber")
"""The values a sampled question's material slots take, uniformly."""

MAX_DRAWS = 32
"""Uniform numbers reserved per question for its wording (one for the pattern, one per slot;
:func:`curiosity.lang.text.render_uniforms`), after one per material slot."""


@dataclass(frozen=True)
class Sampled:
    """A question chosen for a frame, with the index of its meaning in its family."""

    question: Question
    family_index: int
    meaning_index: int
    answer: bool
    heldout: bool


class FrameQuestionSampler:
    """Samples the questions of each frame.

    Args:
        families: Family names, in the config's order.
        heldout: Held-out (anchor colour, relation, target colour) triples.
    """

    def __init__(self, families: Sequence[str], heldout: frozenset[tuple[str, str, str]]):
        self.families = tuple(families)
        self.meanings: list[list[Question]] = []
        self.compiled = []
        self.heldout_masks: list[NDArray[np.bool_]] = []
        self._material_slots: list[tuple[str, ...]] = []
        self._dressed: dict[tuple[int, int, tuple[str, ...]], Question] = {}
        grammar = load_grammar()
        for family in self.families:
            fam = grammar.family(family)
            self._material_slots.append(tuple(p.name for p in fam.params if p.type == "Material"))
            meanings = enumerate_questions(family, materials=("",))
            self.meanings.append(meanings)
            self.compiled.append(compile_questions(meanings))
            self.heldout_masks.append(
                np.array([bool(set(q.program.relation_triples()) & heldout) for q in meanings])
            )

    def answers(self, positions: NDArray[np.float64]) -> list[NDArray[np.bool_]]:
        """Answers of every meaning of every family on each of (T, 5, 3) frames: (T, Q_f)."""
        return [c.answer(positions) for c in self.compiled]

    def sample(
        self,
        answers: Sequence[NDArray[np.bool_]],
        count: int,
        rng: np.random.Generator,
        *,
        allow_heldout: bool,
        rotation: int = 0,
    ) -> list[Sampled]:
        """Choose ``count`` questions for one frame given its meaning answers.

        Rows are split evenly between families (the remainder rotates with ``rotation``), and
        within a family half are True and half False (an odd row is True or False at random).
        If one answer is too rare, the other fills in.
        """
        per_family = [count // len(self.families)] * len(self.families)
        for k in range(count % len(self.families)):
            per_family[(rotation + k) % len(self.families)] += 1
        chosen: list[Sampled] = []
        for f, k in enumerate(per_family):
            if k == 0:
                continue
            allowed = np.ones_like(answers[f]) if allow_heldout else ~self.heldout_masks[f]
            true_ids = np.flatnonzero(allowed & answers[f])
            false_ids = np.flatnonzero(allowed & ~answers[f])
            want_true = k // 2 + (int(rng.integers(2)) if k % 2 else 0)
            n_true = min(want_true, true_ids.size)
            n_false = min(k - n_true, false_ids.size)
            n_true = min(k - n_false, true_ids.size)
            picks = np.concatenate(
                [
                    rng.choice(true_ids, size=n_true, replace=False),
                    rng.choice(false_ids, size=n_false, replace=False),
                ]
            ).astype(np.int64)
            for index in rng.permutation(picks):
                chosen.append(self._dress(f, int(index), answers[f], rng))
        return chosen

    def _dress(
        self, f: int, index: int, answers: NDArray[np.bool_], rng: np.random.Generator
    ) -> Sampled:
        slots = self._material_slots[f]
        draws = rng.random(len(slots) + MAX_DRAWS)
        materials = tuple(
            MATERIAL_CHOICES[int(u * len(MATERIAL_CHOICES))] for u in draws[: len(slots)]
        )
        key = (f, index, materials)
        question = self._dressed.get(key)
        if question is None:
            meaning = self.meanings[f][index]
            values = dict(meaning.params)
            values.update(zip(slots, materials, strict=False))
            question = make_question(meaning.family, values)
            self._dressed[key] = question
        question = question.with_text(render_uniforms(question, draws[len(slots) :]))
        return Sampled(question, f, index, bool(answers[index]), bool(self.heldout_masks[f][index]))
