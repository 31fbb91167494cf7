"""Structure groups: graph nodes of one shape, evaluated together with numpy.

:func:`build_groups` sorts the reachable nodes of a lowered graph
(:mod:`curiosity.lang.lowering`) into groups keyed by kind plus the groups of their inputs,
and precomputes each group's parameters. :func:`evaluate` runs one group on a batch of
scenes. Let ``T`` be the ``(B, 4, N, N)`` relation tensor and ``F`` its flat view
``(B, 4*N*N)``, ``F[:, (r*N + i)*N + j] = T[:, r, i, j]``. With constant inputs, an existential
relation question is an OR over a fixed list of entries of ``F``, so the relation kernels are
*gather-any* kernels over precomputed index lists (padded with index 0, which is the diagonal
entry ``T[:, 0, 0, 0]`` and always False):

* ``exist_relate_const`` (``exist(relate(const X))`` with post-mask M: a whole one-hop
  question): ``any(F[:, idx_u])`` with ``idx_u = {(r_u, i, j) : i in X_u, j in M_u}``; in the
  default world each list has one entry, so a question is one element of ``F``;
* ``relate_const`` (``relate(const X)`` with post-mask M, a set): for each object j,
  ``any(F[:, idx_uj])`` with ``idx_uj = {(r_u, i, j) : i in X_u}`` if j in M_u, else empty;
* ``exist_relate`` (``exist(relate(Y))`` for a position-dependent Y): ``D[p, j]`` = "j has an
  object of M_p that is R_p of it" = ``any(F[:, {(r_p, j, k) : k in M_p}])`` over the distinct
  (relation, post-mask) pairs ``p``, then ``any_j Y & D``;
* ``relate`` (of a position-dependent set), ``exist``, ``intersect``, ``union``, ``and``:
  boolean numpy on gathered ``(B, U, N)`` / ``(B, U)`` arrays.

Everything is boolean indexing and logic, so it is exact, and it needs no BLAS (whose threads
make small matmuls erratic on a busy machine).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

from curiosity.lang.lowering import (
    AND,
    BOOL_CONST,
    EXIST,
    EXIST_RELATE,
    INTERSECT,
    RELATE,
    SET_CONST,
    SET_KINDS,
    UNION,
    IRGraph,
)

RELATE_CONST = "relate_const"
EXIST_RELATE_CONST = "exist_relate_const"
FLAT_KINDS = frozenset({RELATE_CONST, EXIST_RELATE_CONST, EXIST_RELATE})
"""Kinds that read the flat relation tensor ``F``."""
TENSOR_KINDS = frozenset({RELATE})
"""Kinds that read the relation tensor ``T``."""
_SET_GROUP_KINDS = SET_KINDS | {RELATE_CONST}
_PAD = 0  # flat index of T[:, 0, 0, 0], a diagonal entry: always False


@dataclass
class Group:
    """Nodes of one structure, evaluated together (``size`` distinct nodes).

    Attributes:
        kind: Kernel kind.
        size: Number of distinct nodes U.
        children: Per input: (input group, gather indices or None for identity).
        const: Constant values (constant kinds).
        flat_index: Padded lists of flat relation-tensor indices (gather-any kinds).
        relation: Relation index per node (``relate``).
        mask: ``(U, N)`` post-masks (``relate``, ``intersect``, ``union``).
        pair_index: Node -> distinct (relation, post-mask) pair (``exist_relate``), or None.
    """

    kind: str
    size: int
    children: tuple[tuple[int, NDArray[np.intp] | None], ...] = ()
    const: NDArray[np.bool_] | None = None
    flat_index: NDArray[np.intp] | None = None
    relation: NDArray[np.intp] | None = None
    mask: NDArray[np.bool_] | None = None
    pair_index: NDArray[np.intp] | None = None


def _bits(mask: int, n: int) -> NDArray[np.bool_]:
    return np.array([(mask >> i) & 1 for i in range(n)], dtype=np.bool_)


def _members(mask: int, n: int) -> list[int]:
    return [i for i in range(n) if (mask >> i) & 1]


def _padded(lists: list[list[int]], shape: tuple[int, ...]) -> NDArray[np.intp]:
    """Index lists as an array of ``shape + (K,)``, K the longest list, padded with _PAD."""
    width = max(1, max((len(x) for x in lists), default=1))
    out = np.full((len(lists), width), _PAD, dtype=np.intp)
    for row, items in enumerate(lists):
        out[row, : len(items)] = items
    return out.reshape(shape + (width,))


def _take(value: NDArray[np.bool_], index: NDArray[np.intp] | None, is_set: bool) -> NDArray:
    if index is None:
        return value
    return value[..., index, :] if is_set else value[..., index]


def _gather_any(flat: NDArray[np.bool_], index: NDArray[np.intp]) -> NDArray[np.bool_]:
    gathered = flat[:, index]
    if index.shape[-1] == 1:
        return gathered[..., 0]
    # numpy types any() over an axis as an array or a scalar: here it is an array
    return cast("NDArray[np.bool_]", gathered.any(axis=-1))


def build_groups(
    graph: IRGraph, roots: list[int], n: int
) -> tuple[list[Group], list[tuple[int, int]]]:
    """Group the nodes the roots depend on.

    Returns:
        The groups in evaluation order (inputs first) and, per root, its
        ``(group, index in group)``.
    """
    location: dict[int, tuple[int, int]] = {}
    members: list[list[int]] = []
    kinds: list[str] = []
    keys: dict[tuple, int] = {}
    for node_id in graph.reachable(roots):
        node = graph.nodes[node_id]
        kind = node.kind
        child_groups = tuple(location[c][0] for c in node.children)
        if kind in (RELATE, EXIST_RELATE) and kinds[child_groups[0]] == SET_CONST:
            kind = RELATE_CONST if kind == RELATE else EXIST_RELATE_CONST
        key = (kind,) if kind in (SET_CONST, BOOL_CONST) else (kind, child_groups)
        group = keys.setdefault(key, len(members))
        if group == len(members):
            members.append([])
            kinds.append(kind)
        location[node_id] = (group, len(members[group]))
        members[group].append(node_id)
    sizes = [len(m) for m in members]
    groups = [
        _make_group(graph, kinds[g], ids, location, sizes, n) for g, ids in enumerate(members)
    ]
    return groups, [location[r] for r in roots]


def _make_group(
    graph: IRGraph,
    kind: str,
    ids: list[int],
    location: dict[int, tuple[int, int]],
    sizes: list[int],
    n: int,
) -> Group:
    """Precompute the parameters of one group (see the module docstring)."""
    nodes = [graph.nodes[i] for i in ids]
    size = len(ids)
    if kind == SET_CONST:
        return Group(kind, size, const=np.stack([_bits(nd.mask, n) for nd in nodes]))
    if kind == BOOL_CONST:
        return Group(kind, size, const=np.array([bool(nd.mask) for nd in nodes]))
    if kind == EXIST_RELATE_CONST:
        lists = []
        for nd in nodes:
            base = nd.relation * n * n
            anchors = _members(graph.nodes[nd.children[0]].mask, n)
            lists.append([base + i * n + j for i in anchors for j in _members(nd.mask, n)])
        return Group(kind, size, flat_index=_padded(lists, (size,)))
    if kind == RELATE_CONST:
        lists = []
        for nd in nodes:
            base = nd.relation * n * n
            anchors = _members(graph.nodes[nd.children[0]].mask, n)
            for j in range(n):
                lists.append([base + i * n + j for i in anchors] if (nd.mask >> j) & 1 else [])
        return Group(kind, size, flat_index=_padded(lists, (size, n)))
    children = []
    for slot in range(len(nodes[0].children)):
        child_group = location[nodes[0].children[slot]][0]
        index = np.array([location[nd.children[slot]][1] for nd in nodes], dtype=np.intp)
        identity = sizes[child_group] == size and np.array_equal(index, np.arange(size))
        children.append((child_group, None if identity else index))
    result = Group(
        kind,
        size,
        children=tuple(children),
        relation=np.array([nd.relation for nd in nodes], dtype=np.intp),
        mask=np.stack([_bits(nd.mask, n) for nd in nodes]),
    )
    if kind == EXIST_RELATE:
        pairs: dict[tuple[int, int], int] = {}
        pair_index = np.array(
            [pairs.setdefault((nd.relation, nd.mask), len(pairs)) for nd in nodes], dtype=np.intp
        )
        lists = [
            [r * n * n + j * n + k for k in _members(m, n)] for (r, m) in pairs for j in range(n)
        ]
        result.flat_index = _padded(lists, (len(pairs), n))
        result.pair_index = None if np.array_equal(pair_index, np.arange(size)) else pair_index
    return result


def group_cost(group: Group, n: int) -> int:
    """Working-set elements per scene of one group (for chunking large batches)."""
    if group.kind in (SET_CONST, BOOL_CONST):
        return 0
    cost = group.size * n
    if group.kind == RELATE:
        cost *= n
    if group.flat_index is not None:
        cost += 2 * group.flat_index.size
    return cost


def evaluate(
    group: Group,
    groups: list[Group],
    values: list[NDArray[np.bool_]],
    tensor: NDArray[np.bool_] | None,
    flat: NDArray[np.bool_] | None,
) -> NDArray[np.bool_]:
    """Evaluate every node of ``group`` on a batch of scenes.

    Args:
        group: The group to evaluate.
        groups: All groups (to know which inputs are sets).
        values: The values of the groups before this one.
        tensor: ``(B, 4, N, N)`` relation tensor (None if no group needs it).
        flat: Its ``(B, 4*N*N)`` view (None if no group needs it).

    Returns:
        ``(B, U, N)`` sets or ``(B, U)`` booleans; constants are ``(U, N)`` or ``(U,)``.
    """
    kind = group.kind
    if kind in (SET_CONST, BOOL_CONST):
        assert group.const is not None
        return group.const
    if kind in (EXIST_RELATE_CONST, RELATE_CONST):
        assert flat is not None and group.flat_index is not None
        return _gather_any(flat, group.flat_index)
    args = [
        _take(values[g], index, groups[g].kind in _SET_GROUP_KINDS) for g, index in group.children
    ]
    if kind == EXIST_RELATE:
        assert flat is not None and group.flat_index is not None
        reach = _gather_any(flat, group.flat_index)  # (B, pairs, N)
        if group.pair_index is not None:
            reach = reach[:, group.pair_index]
        return cast("NDArray[np.bool_]", (args[0] & reach).any(axis=-1))  # see _gather_any
    if kind == EXIST:
        return cast("NDArray[np.bool_]", args[0].any(axis=-1))
    if kind == AND:
        return args[0] & args[1]
    if kind == RELATE:
        assert tensor is not None and group.relation is not None and group.mask is not None
        gathered = tensor[:, group.relation]  # (B, U, N, N)
        return (args[0][..., :, None] & gathered).any(axis=-2) & group.mask
    if kind == INTERSECT:
        return args[0] & args[1] & group.mask
    if kind == UNION:
        return (args[0] | args[1]) & group.mask
    raise AssertionError(f"unknown group kind {kind!r}")  # pragma: no cover
