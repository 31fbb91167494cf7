"""CLEVR-style functional programs.

A :class:`Program` is a tuple of :class:`Node` s. Each node names earlier nodes as inputs; the
last node is the answer. Values are sets of object indices or booleans:

==================  ======  ===========  =========================================
type                inputs  side inputs  value
==================  ======  ===========  =========================================
``scene``           0       0            all objects
``filter_color``    1 set   colour       objects of the input set with that colour
``filter_material`` 1 set   material     ... with that material
``filter_shape``    1 set   shape        ... with that shape ("thing" keeps all)
``filter_size``     1 set   size         ... with that size
``relate``          1 set   relation     {j : exists i in X, j is R of i}
``intersect``       2 sets  --           X & Y
``union``           2 sets  --           X | Y
``exist``           1 set   --           X non-empty (bool)
``and``             2 bools --           a and b (bool)
==================  ======  ===========  =========================================

Nodes whose output nobody uses ("dangling") are allowed; they do not affect the answer.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from curiosity.lang.relations import RELATIONS

SET = "set"
BOOL = "bool"


@dataclass(frozen=True)
class NodeSpec:
    """Signature of a node type: input count and kind, side-input count, output kind."""

    num_inputs: int
    input_kind: str
    num_side_inputs: int
    output_kind: str


NODE_SPECS: dict[str, NodeSpec] = {
    "scene": NodeSpec(0, SET, 0, SET),
    "filter_color": NodeSpec(1, SET, 1, SET),
    "filter_material": NodeSpec(1, SET, 1, SET),
    "filter_shape": NodeSpec(1, SET, 1, SET),
    "filter_size": NodeSpec(1, SET, 1, SET),
    "relate": NodeSpec(1, SET, 1, SET),
    "intersect": NodeSpec(2, SET, 0, SET),
    "union": NodeSpec(2, SET, 0, SET),
    "exist": NodeSpec(1, SET, 0, BOOL),
    "and": NodeSpec(2, BOOL, 0, BOOL),
}
"""Every supported node type."""

NODE_TYPES: tuple[str, ...] = tuple(NODE_SPECS)

FILTER_ATTRIBUTE: dict[str, str] = {
    "filter_color": "color",
    "filter_material": "material",
    "filter_shape": "shape",
    "filter_size": "size",
}
"""The object attribute each filter node type tests."""


@dataclass(frozen=True)
class Node:
    """One program step.

    Attributes:
        type: One of :data:`NODE_TYPES`.
        inputs: Indices of earlier nodes.
        side_inputs: Literal arguments (a colour, a relation, ...).
        key: Compact JSON of the node (derived).

    Raises:
        ValueError: For an unknown type, a wrong number of inputs or side inputs, or an unknown
            relation.
    """

    type: str
    inputs: tuple[int, ...] = ()
    side_inputs: tuple[str, ...] = ()
    key: str = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        spec = NODE_SPECS.get(self.type)
        if spec is None:
            raise ValueError(f"unknown node type {self.type!r}; expected one of {NODE_TYPES}")
        inputs = tuple(self.inputs)
        sides = tuple(self.side_inputs)
        if not all(isinstance(i, int) and not isinstance(i, bool) for i in inputs):
            raise ValueError(f"node {self.type!r}: inputs must be integers, got {inputs!r}")
        if not all(isinstance(s, str) for s in sides):
            raise ValueError(f"node {self.type!r}: side inputs must be strings, got {sides!r}")
        if len(inputs) != spec.num_inputs:
            raise ValueError(
                f"node {self.type!r} takes {spec.num_inputs} input(s), got {len(inputs)}"
            )
        if len(sides) != spec.num_side_inputs:
            raise ValueError(
                f"node {self.type!r} takes {spec.num_side_inputs} side input(s), got {len(sides)}"
            )
        if self.type == "relate" and sides[0] not in RELATIONS:
            raise ValueError(f"unknown relation {sides[0]!r}; expected one of {RELATIONS}")
        if self.type in FILTER_ATTRIBUTE and not sides[0]:
            raise ValueError(f"node {self.type!r}: the filter value must not be empty")
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "side_inputs", sides)
        object.__setattr__(self, "key", json.dumps(self.to_json(), separators=(",", ":")))

    def to_json(self) -> dict[str, Any]:
        """The node as ``{"type", "inputs", "side_inputs"}``."""
        return {
            "type": self.type,
            "inputs": list(self.inputs),
            "side_inputs": list(self.side_inputs),
        }


@dataclass(frozen=True, eq=False)
class Program:
    """A validated functional program; equality and hash go by :attr:`key`.

    Attributes:
        nodes: The steps; each node's inputs refer to earlier nodes; the last node is the
            boolean answer.
        key: Canonical compact JSON of the program (stable identity): exactly
            ``json.dumps(program.to_json(), separators=(",", ":"))``.

    Raises:
        ValueError: For an empty program, an input index that is not earlier, an input of the
            wrong kind (set vs bool) or a non-boolean answer node.
    """

    nodes: tuple[Node, ...]
    key: str = field(init=False, repr=False)

    def __post_init__(self) -> None:
        nodes = tuple(self.nodes)
        if not nodes:
            raise ValueError("a program needs at least one node")
        kinds: list[str] = []
        for index, node in enumerate(nodes):
            if not isinstance(node, Node):
                raise ValueError(f"program node {index} is not a Node: {node!r}")
            spec = NODE_SPECS[node.type]
            for source in node.inputs:
                if not 0 <= source < index:
                    raise ValueError(
                        f"node {index} ({node.type}) has input {source}, "
                        "which is not an earlier node"
                    )
                if kinds[source] != spec.input_kind:
                    raise ValueError(
                        f"node {index} ({node.type}) needs {spec.input_kind} inputs, but node "
                        f"{source} ({nodes[source].type}) gives a {kinds[source]}"
                    )
            kinds.append(spec.output_kind)
        if kinds[-1] != BOOL:
            raise ValueError(f"the last node must give a bool (exist/and), got {nodes[-1].type!r}")
        object.__setattr__(self, "nodes", nodes)
        # Identical to json.dumps(self.to_json(), separators=(",", ":")), built from the nodes'
        # cached fragments.
        object.__setattr__(self, "key", "[" + ",".join(n.key for n in nodes) + "]")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Program):
            return NotImplemented
        return self.key == other.key

    def __hash__(self) -> int:
        return hash(self.key)

    def __len__(self) -> int:
        return len(self.nodes)

    def to_json(self) -> list[dict[str, Any]]:
        """The program as a list of ``{"type", "inputs", "side_inputs"}`` dicts."""
        return [n.to_json() for n in self.nodes]

    @classmethod
    def from_json(cls, data: str | Sequence[Mapping[str, Any]]) -> Program:
        """Build a program from :meth:`to_json` output (or its JSON string).

        Keys starting with ``_`` (such as the original generator's ``_output`` caches) are
        ignored; ``inputs`` and ``side_inputs`` may be omitted when empty.

        Raises:
            ValueError: For malformed JSON, unknown keys or an invalid program.
        """
        if isinstance(data, str):
            try:
                data = json.loads(data)
            except json.JSONDecodeError as error:
                raise ValueError(f"program JSON is malformed: {error}") from None
        if not isinstance(data, Sequence) or isinstance(data, str | bytes):
            raise ValueError("a program must be a list of node objects")
        nodes = []
        for index, item in enumerate(data):
            if not isinstance(item, Mapping):
                raise ValueError(f"program node {index} must be an object, got {item!r}")
            unknown = sorted(k for k in item if k not in _JSON_KEYS and not str(k).startswith("_"))
            if unknown:
                raise ValueError(f"program node {index} has unknown key(s) {unknown}")
            if "type" not in item:
                raise ValueError(f"program node {index} has no 'type'")
            nodes.append(
                Node(
                    str(item["type"]),
                    tuple(item.get("inputs", ())),
                    tuple(item.get("side_inputs", ())),
                )
            )
        return cls(tuple(nodes))

    def live_nodes(self) -> tuple[int, ...]:
        """Indices of the nodes the answer depends on, ascending."""
        live = {len(self.nodes) - 1}
        for index in range(len(self.nodes) - 1, -1, -1):
            if index in live:
                live.update(self.nodes[index].inputs)
        return tuple(sorted(live))

    def relation_triples(self) -> list[tuple[str, str, str]]:
        """The (anchor colour, relation, target colour) triples the program relates: see
        :func:`relation_triples`.

        Example:
            >>> from curiosity.lang import parse_question
            >>> q = parse_question("There is a red sphere; are there any blue balls left of it?")
            >>> q.program.relation_triples()
            [('red', 'left', 'blue')]
        """
        return relation_triples(self)


def relation_triples(program: Program | str) -> list[tuple[str, str, str]]:
    """The (anchor colour, relation, target colour) triples a program relates.

    For each ``relate[R]`` node, in program order: the anchor is the colour filtered on the
    set it starts from (the last colour of that set's filter chain), the target is the first
    colour filtered on the set it produces (through the filter chain that follows it). A
    relate without both colours gives no triple. In this world every colour names one
    object, so each triple is one pair relation and an answer is the AND of its triples.

    Args:
        program: A program, or the JSON of a valid one (:attr:`Program.key`, a dataset's
            ``/programs``), read as it is: not validated, several times faster than
            :meth:`Program.from_json` for the thousands of programs of a file.
    """
    if isinstance(program, Program):
        steps = [(n.type, n.inputs, n.side_inputs) for n in program.nodes]
    else:
        steps = [
            (d["type"], d.get("inputs", ()), d.get("side_inputs", ())) for d in json.loads(program)
        ]
    colour: list[str | None] = []  # per node: the colour its filter chain filtered on last
    origin: list[int | None] = []  # per node: the relate node its filter chain starts at
    found: dict[int, tuple[str | None, str, str | None]] = {}  # relate node -> triple
    for index, (kind, inputs, sides) in enumerate(steps):
        if kind == "relate":
            found[index] = (colour[inputs[0]], sides[0], None)
            colour.append(None)
            origin.append(index)
        elif kind in FILTER_ATTRIBUTE:
            parent = inputs[0]
            is_colour = kind == "filter_color"
            colour.append(sides[0] if is_colour else colour[parent])
            start = origin[parent]
            origin.append(start)
            if is_colour and start is not None and found[start][2] is None:
                anchor, relation, _ = found[start]
                found[start] = (anchor, relation, sides[0])
        else:
            colour.append(None)
            origin.append(None)
    return [(a, r, t) for a, r, t in found.values() if a is not None and t is not None]


_JSON_KEYS = frozenset({"type", "inputs", "side_inputs"})
