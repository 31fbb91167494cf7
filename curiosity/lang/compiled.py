"""The batched answering path: many questions on many scenes at once.

:func:`compile_questions` lowers every program into one shared, hash-consed graph
(:mod:`curiosity.lang.lowering`: dead nodes pruned, filters fused into attribute masks,
position-independent parts folded to constants, ``exist(relate(.))`` fused), then groups the
graph's nodes by structure (:mod:`curiosity.lang.groups`). A call to
:meth:`CompiledQuestions.answer` computes the relation tensor once and evaluates each group
with a few numpy operations over all its scenes and nodes at once (mostly one gather from the
flattened relation tensor per group), then gathers the answer node of every question. The
result equals the scalar interpreter :func:`~curiosity.lang.executor.execute` exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from curiosity.lang.groups import (
    FLAT_KINDS,
    TENSOR_KINDS,
    Group,
    build_groups,
    evaluate,
    group_cost,
)
from curiosity.lang.lowering import IRGraph
from curiosity.lang.program import Program
from curiosity.lang.relations import RELATION_MAX_DISTANCE, RELATION_MIN_COSINE, relation_tensor
from curiosity.lang.scene import DEFAULT_OBJECTS, ObjectAttributes

if TYPE_CHECKING:
    from curiosity.lang.question import Question

_CHUNK_ELEMENTS = 1 << 23  # bound on the per-call working set, in array elements


class CompiledQuestions:
    """Questions compiled for fast batched answering (see the module docstring).

    Build with :func:`compile_questions`.

    Attributes:
        programs: The compiled programs, in question (output column) order.
        objects: The attribute table the masks were computed for.
        min_cosine: Relation direction threshold.
        max_distance: Relation distance threshold.
    """

    def __init__(
        self,
        programs: Sequence[Program],
        objects: tuple[ObjectAttributes, ...],
        min_cosine: float,
        max_distance: float,
    ) -> None:
        self.programs = tuple(programs)
        self.objects = tuple(objects)
        self.min_cosine = float(min_cosine)
        self.max_distance = float(max_distance)
        n = len(self.objects)
        graph = IRGraph(self.objects)
        roots = [graph.lower(p) for p in self.programs]
        self._groups: list[Group]
        self._groups, locations = build_groups(graph, roots, n)
        self._needs_tensor = any(g.kind in TENSOR_KINDS for g in self._groups)
        self._needs_flat = any(g.kind in FLAT_KINDS for g in self._groups)
        per_scene = 1 + len(self.programs) + sum(group_cost(g, n) for g in self._groups)
        self._chunk = max(1, _CHUNK_ELEMENTS // per_scene)
        by_group: dict[int, tuple[list[int], list[int]]] = {}
        for q, (group, index) in enumerate(locations):
            columns, indices = by_group.setdefault(group, ([], []))
            columns.append(q)
            indices.append(index)
        self._outputs = [
            (g, np.asarray(cols, dtype=np.intp), np.asarray(idx, dtype=np.intp))
            for g, (cols, idx) in by_group.items()
        ]
        # Fast exit when a single group holds every answer in question order.
        self._direct: tuple[int, NDArray[np.intp]] | None = None
        if len(self._outputs) == 1 and np.array_equal(self._outputs[0][1], np.arange(len(roots))):
            self._direct = (self._outputs[0][0], self._outputs[0][2])

    def __len__(self) -> int:
        return len(self.programs)

    @property
    def num_objects(self) -> int:
        """The number of objects N every scene must have."""
        return len(self.objects)

    def answer(self, positions: ArrayLike) -> NDArray[np.bool_]:
        """Answer every question on every scene.

        Args:
            positions: ``(B, N, 2|3)`` centres, or ``(N, 2|3)`` for one scene.

        Returns:
            ``(B, Q)`` booleans, or ``(Q,)`` for one scene.

        Raises:
            ValueError: On a wrong shape, a wrong object count or non-finite centres.
        """
        p = np.asarray(positions, dtype=np.float64)
        single = p.ndim == 2
        if single:
            p = p[None]
        if p.ndim != 3 or p.shape[-1] not in (2, 3):
            raise ValueError(
                f"positions must have shape (B, N, 2|3) or (N, 2|3), got {np.shape(positions)}"
            )
        if p.shape[1] != len(self.objects):
            raise ValueError(
                f"scenes have {p.shape[1]} objects but the questions were compiled for "
                f"{len(self.objects)}"
            )
        if not np.isfinite(p).all():
            raise ValueError("positions must be finite (found NaN or inf)")
        batch = p.shape[0]
        if batch <= self._chunk:
            out = self._answer_chunk(p)
        else:
            out = np.empty((batch, len(self.programs)), dtype=np.bool_)
            for start in range(0, batch, self._chunk):
                stop = start + self._chunk
                out[start:stop] = self._answer_chunk(p[start:stop])
        return out[0] if single else out

    def _answer_chunk(self, p: NDArray[np.float64]) -> NDArray[np.bool_]:
        batch, n = p.shape[0], p.shape[1]
        tensor = flat = None
        if self._needs_tensor or self._needs_flat:
            tensor = relation_tensor(p, min_cosine=self.min_cosine, max_distance=self.max_distance)
            flat = tensor.reshape(batch, 4 * n * n)
        values: list[NDArray[np.bool_]] = []
        for group in self._groups:
            values.append(evaluate(group, self._groups, values, tensor, flat))
        if self._direct is not None:
            source, index = self._direct
            value = values[source]
            if value.ndim == 1:  # a constant group: the same answers for every scene
                return np.broadcast_to(value[index], (batch, index.size)).copy()
            return value[:, index]
        out = np.empty((batch, len(self.programs)), dtype=np.bool_)
        for source, columns, index in self._outputs:
            out[:, columns] = values[source][..., index]
        return out

    def describe(self) -> dict[str, int]:
        """Distinct nodes per kernel kind (``kind -> count``), for diagnostics."""
        sizes: dict[str, int] = {}
        for group in self._groups:
            sizes[group.kind] = sizes.get(group.kind, 0) + group.size
        return sizes


def compile_questions(
    questions: Sequence[Question | Program],
    *,
    objects: Sequence[ObjectAttributes] = DEFAULT_OBJECTS,
    min_cosine: float = RELATION_MIN_COSINE,
    max_distance: float = RELATION_MAX_DISTANCE,
) -> CompiledQuestions:
    """Compile questions (or bare programs) for :meth:`CompiledQuestions.answer`.

    Args:
        questions: Questions or programs, in output column order.
        objects: The attribute table the scenes will have (default: the default world).
        min_cosine: Relation direction threshold.
        max_distance: Relation distance threshold.

    Raises:
        TypeError: If an item is neither a Question nor a Program.
    """
    programs = []
    for index, item in enumerate(questions):
        program = getattr(item, "program", item)
        if not isinstance(program, Program):
            raise TypeError(f"item {index} is neither a Question nor a Program: {item!r}")
        programs.append(program)
    return CompiledQuestions(programs, tuple(objects), min_cosine, max_distance)
