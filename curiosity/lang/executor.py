"""The scalar reference interpreter.

One handler per node type, working on Python ``frozenset`` s of object indices and on
:func:`~curiosity.lang.relations.relation_holds` (never the vectorised tensor), so it is an
independent reference for the compiled path in :mod:`curiosity.lang.compiled`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from curiosity.lang.program import FILTER_ATTRIBUTE, Node, Program
from curiosity.lang.relations import RELATION_MAX_DISTANCE, RELATION_MIN_COSINE, relation_holds
from curiosity.lang.scene import ObjectAttributes, Scene, attribute_matches

Value = frozenset[int] | bool


@dataclass(frozen=True)
class _Context:
    objects: tuple[ObjectAttributes, ...]
    centres: tuple[tuple[float, ...], ...]
    min_cosine: float
    max_distance: float


Handler = Callable[[_Context, Node, Sequence[Value]], Value]


def _scene(ctx: _Context, node: Node, args: Sequence[Value]) -> Value:
    return frozenset(range(len(ctx.objects)))


def _filter(ctx: _Context, node: Node, args: Sequence[Value]) -> Value:
    attribute = FILTER_ATTRIBUTE[node.type]
    value = node.side_inputs[0]
    (members,) = args
    assert isinstance(members, frozenset)
    return frozenset(i for i in members if attribute_matches(ctx.objects[i], attribute, value))


def _relate(ctx: _Context, node: Node, args: Sequence[Value]) -> Value:
    relation = node.side_inputs[0]
    (anchors,) = args
    assert isinstance(anchors, frozenset)
    found = set()
    for j in range(len(ctx.objects)):
        for i in anchors:
            if i != j and relation_holds(
                ctx.centres[i],
                ctx.centres[j],
                relation,
                min_cosine=ctx.min_cosine,
                max_distance=ctx.max_distance,
            ):
                found.add(j)
                break
    return frozenset(found)


def _intersect(ctx: _Context, node: Node, args: Sequence[Value]) -> Value:
    a, b = args
    assert isinstance(a, frozenset) and isinstance(b, frozenset)
    return a & b


def _union(ctx: _Context, node: Node, args: Sequence[Value]) -> Value:
    a, b = args
    assert isinstance(a, frozenset) and isinstance(b, frozenset)
    return a | b


def _exist(ctx: _Context, node: Node, args: Sequence[Value]) -> Value:
    (members,) = args
    assert isinstance(members, frozenset)
    return len(members) > 0


def _and(ctx: _Context, node: Node, args: Sequence[Value]) -> Value:
    a, b = args
    return bool(a) and bool(b)


HANDLERS: dict[str, Handler] = {
    "scene": _scene,
    "filter_color": _filter,
    "filter_material": _filter,
    "filter_shape": _filter,
    "filter_size": _filter,
    "relate": _relate,
    "intersect": _intersect,
    "union": _union,
    "exist": _exist,
    "and": _and,
}
"""Dispatch table: one handler per node type."""


def execute(
    program: Program,
    scene: Scene,
    *,
    min_cosine: float = RELATION_MIN_COSINE,
    max_distance: float = RELATION_MAX_DISTANCE,
) -> bool:
    """Answer ``program`` on ``scene`` with the scalar reference interpreter.

    Every node runs in order (dangling nodes too; they cannot change the answer).

    Args:
        program: The program to run.
        scene: Centres and attributes.
        min_cosine: Relation direction threshold.
        max_distance: Relation distance threshold.

    Returns:
        The value of the last node.
    """
    ctx = _Context(scene.objects, scene.coordinates, float(min_cosine), float(max_distance))
    values: list[Value] = []
    for node in program.nodes:
        values.append(HANDLERS[node.type](ctx, node, [values[i] for i in node.inputs]))
    return bool(values[-1])
