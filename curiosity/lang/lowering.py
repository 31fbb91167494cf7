"""Lowering programs into one shared, simplified dataflow graph.

Lowering a program for a given attribute table:

* drops dead nodes (only the answer's ancestors are lowered);
* folds ``scene`` and every chain of filters into one constant attribute mask, and fuses the
  filters that follow a relate/intersect/union into that node's *post-mask*;
* folds everything that does not depend on positions (``exist`` of a constant set, ``and``
  with a constant, relate of the empty set, ...) into constants;
* fuses ``exist(relate(X))`` into one ``exist_relate`` node (never materialising the set);
* hash-conses nodes, so a sub-computation shared by many questions (say, "the blue objects
  that are left of the red one") appears once.

Sets are Python ``int`` bit masks over object indices (bit i = object i).
"""

from __future__ import annotations

from dataclasses import dataclass

from curiosity.lang.program import FILTER_ATTRIBUTE, Program
from curiosity.lang.relations import relation_index
from curiosity.lang.scene import ObjectAttributes, attribute_matches

SET_CONST = "set_const"
BOOL_CONST = "bool_const"
RELATE = "relate"
EXIST_RELATE = "exist_relate"
EXIST = "exist"
INTERSECT = "intersect"
UNION = "union"
AND = "and"

SET_KINDS = frozenset({SET_CONST, RELATE, INTERSECT, UNION})
"""Kinds whose value is a set (the others give booleans)."""


@dataclass(frozen=True)
class IRNode:
    """A node of the lowered graph.

    Attributes:
        kind: One of the kind constants of this module.
        children: Ids of input nodes (earlier in the graph).
        relation: Relation index for ``relate``/``exist_relate`` (else -1).
        mask: ``set_const``: the set; ``relate``/``intersect``/``union``/``exist_relate``:
            the post-mask the result is intersected with (the fused filters); ``bool_const``:
            0 or 1.
    """

    kind: str
    children: tuple[int, ...] = ()
    relation: int = -1
    mask: int = 0


class IRGraph:
    """A hash-consed graph of :class:`IRNode` s for one attribute table."""

    def __init__(self, objects: tuple[ObjectAttributes, ...]) -> None:
        self.objects = objects
        self.full = (1 << len(objects)) - 1
        self.nodes: list[IRNode] = []
        self._ids: dict[IRNode, int] = {}
        self._attribute_masks: dict[tuple[str, str], int] = {}
        self._lowered: dict[tuple[str, tuple[str, ...], tuple[int, ...]], int] = {}

    def add(self, node: IRNode) -> int:
        """The id of ``node``, adding it if new."""
        found = self._ids.get(node)
        if found is None:
            found = len(self.nodes)
            self.nodes.append(node)
            self._ids[node] = found
        return found

    def attribute_mask(self, attribute: str, value: str) -> int:
        """Bit mask of the objects that pass ``filter_<attribute>[value]`` (cached)."""
        key = (attribute, value)
        mask = self._attribute_masks.get(key)
        if mask is None:
            mask = sum(
                1 << i
                for i, obj in enumerate(self.objects)
                if attribute_matches(obj, attribute, value)
            )
            self._attribute_masks[key] = mask
        return mask

    def set_const(self, mask: int) -> int:
        return self.add(IRNode(SET_CONST, mask=mask))

    def bool_const(self, value: bool) -> int:
        return self.add(IRNode(BOOL_CONST, mask=int(value)))

    def _filter(self, source: int, mask: int) -> int:
        node = self.nodes[source]
        combined = node.mask & mask
        if node.kind == SET_CONST or combined == 0:
            return self.set_const(combined)
        return self.add(IRNode(node.kind, node.children, node.relation, combined))

    def _relate(self, source: int, relation: int) -> int:
        node = self.nodes[source]
        if node.kind == SET_CONST and node.mask == 0:
            return self.set_const(0)
        return self.add(IRNode(RELATE, (source,), relation, self.full))

    def _combine(self, kind: str, a: int, b: int) -> int:
        na, nb = self.nodes[a], self.nodes[b]
        if na.kind == SET_CONST and nb.kind == SET_CONST:
            value = na.mask & nb.mask if kind == INTERSECT else na.mask | nb.mask
            return self.set_const(value)
        if kind == INTERSECT and (na.kind, na.mask) == (SET_CONST, 0):
            return a
        if kind == INTERSECT and (nb.kind, nb.mask) == (SET_CONST, 0):
            return b
        return self.add(IRNode(kind, tuple(sorted((a, b))), -1, self.full))

    def _exist(self, source: int) -> int:
        node = self.nodes[source]
        if node.kind == SET_CONST:
            return self.bool_const(node.mask != 0)
        if node.kind == RELATE:
            return self.add(IRNode(EXIST_RELATE, node.children, node.relation, node.mask))
        return self.add(IRNode(EXIST, (source,)))

    def _and(self, a: int, b: int) -> int:
        na, nb = self.nodes[a], self.nodes[b]
        if na.kind == BOOL_CONST:
            return b if na.mask else a
        if nb.kind == BOOL_CONST:
            return a if nb.mask else b
        if a == b:
            return a
        return self.add(IRNode(AND, tuple(sorted((a, b)))))

    def lower(self, program: Program) -> int:
        """Lower ``program`` and return the id of its answer node."""
        values: dict[int, int] = {}
        memo = self._lowered
        for index in program.live_nodes():
            node = program.nodes[index]
            args = tuple(values[i] for i in node.inputs)
            key = (node.type, node.side_inputs, args)
            found = memo.get(key)
            if found is None:
                found = memo[key] = self._lower_node(node.type, node.side_inputs, args)
            values[index] = found
        return values[len(program.nodes) - 1]

    def _lower_node(self, node_type: str, sides: tuple[str, ...], args: tuple[int, ...]) -> int:
        if node_type == "scene":
            return self.set_const(self.full)
        if node_type in FILTER_ATTRIBUTE:
            mask = self.attribute_mask(FILTER_ATTRIBUTE[node_type], sides[0])
            return self._filter(args[0], mask)
        if node_type == "relate":
            return self._relate(args[0], relation_index(sides[0]))
        if node_type in (INTERSECT, UNION):
            return self._combine(node_type, args[0], args[1])
        if node_type == "exist":
            return self._exist(args[0])
        if node_type == "and":
            return self._and(args[0], args[1])
        raise ValueError(f"cannot lower node type {node_type!r}")  # pragma: no cover

    def reachable(self, roots: list[int]) -> list[int]:
        """Ids of the nodes the roots depend on, ascending (children before parents)."""
        seen: set[int] = set()
        stack = list(roots)
        while stack:
            current = stack.pop()
            if current in seen:
                continue
            seen.add(current)
            stack.extend(self.nodes[current].children)
        return sorted(seen)
