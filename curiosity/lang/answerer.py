"""The answerer interface shared by the ground truth and a learned (VQA) answerer."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from curiosity.lang.compiled import CompiledQuestions, compile_questions
from curiosity.lang.executor import execute
from curiosity.lang.parser import parse_question
from curiosity.lang.question import Question
from curiosity.lang.scene import DEFAULT_OBJECTS, ObjectAttributes, Scene


@dataclass(frozen=True)
class SceneBatch:
    """A batch of scenes, as whatever inputs an answerer needs.

    Attributes:
        positions: ``(B, N, 2|3)`` object centres, or None.
        frames: ``(B, H, W, 3)`` uint8 images, or None.
    """

    positions: NDArray[np.float64] | None = None
    frames: NDArray[np.uint8] | None = None


@runtime_checkable
class Answerer(Protocol):
    """Answers questions about scenes.

    Attributes:
        requires: Which :class:`SceneBatch` fields it reads (subset of
            ``{"positions", "frames"}``).
    """

    requires: frozenset[str]

    def answer(self, questions: Sequence[Question], scenes: SceneBatch) -> NDArray[np.bool_]:
        """``(B, Q)`` answers."""
        ...


class CacheInfo(NamedTuple):
    """Compile-cache statistics of :class:`GroundTruthAnswerer`."""

    hits: int
    misses: int
    size: int
    maxsize: int


class GroundTruthAnswerer:
    """Exact answers from object positions, through :class:`CompiledQuestions`.

    Compiled question sets are cached per tuple of program keys (least recently used first
    out), so asking the same questions every step compiles once.

    Args:
        objects: The attribute table of the scenes.
        cache_size: How many compiled question sets to keep.
    """

    requires: frozenset[str] = frozenset({"positions"})

    def __init__(
        self, objects: Sequence[ObjectAttributes] = DEFAULT_OBJECTS, cache_size: int = 16
    ) -> None:
        if cache_size < 1:
            raise ValueError(f"cache_size must be at least 1, got {cache_size}")
        self.objects = tuple(objects)
        self._maxsize = int(cache_size)
        self._cache: OrderedDict[tuple[str, ...], CompiledQuestions] = OrderedDict()
        self._hits = 0
        self._misses = 0

    def compiled(self, questions: Sequence[Question]) -> CompiledQuestions:
        """The compiled form of ``questions`` (from the cache when possible)."""
        key = tuple(q.program.key for q in questions)
        found = self._cache.get(key)
        if found is not None:
            self._hits += 1
            self._cache.move_to_end(key)
            return found
        self._misses += 1
        found = compile_questions(questions, objects=self.objects)
        self._cache[key] = found
        if len(self._cache) > self._maxsize:
            self._cache.popitem(last=False)
        return found

    def answer(self, questions: Sequence[Question], scenes: SceneBatch) -> NDArray[np.bool_]:
        """``(B, Q)`` exact answers; a ``(N, 2|3)`` positions array counts as ``B = 1``.

        Raises:
            ValueError: If ``scenes.positions`` is None or badly shaped.
        """
        if scenes.positions is None:
            raise ValueError(
                "GroundTruthAnswerer needs scenes.positions (object centres); got a SceneBatch "
                "without positions"
            )
        positions = np.asarray(scenes.positions, dtype=np.float64)
        if positions.ndim == 2:
            positions = positions[None]
        return self.compiled(questions).answer(positions)

    def cache_info(self) -> CacheInfo:
        """Hits, misses and size of the compile cache."""
        return CacheInfo(self._hits, self._misses, len(self._cache), self._maxsize)


def answer(
    question: str | Question,
    positions: ArrayLike,
    *,
    objects: Sequence[ObjectAttributes] = DEFAULT_OBJECTS,
) -> bool:
    """Answer one question (text or :class:`Question`) on one scene of ``(N, 2|3)`` centres.

    Uses the scalar reference interpreter.

    Raises:
        QuestionParseError: If the text does not parse.
        ValueError: On bad positions.
    """
    q = parse_question(question) if isinstance(question, str) else question
    return execute(q.program, Scene(np.asarray(positions, dtype=np.float64), tuple(objects)))
