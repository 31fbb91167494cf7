"""Question families and surface forms, loaded from the package data in ``templates/``.

``families.json`` holds, per family, its parameters (slots) with their types, its text
patterns, a node template (which may use the macros ``filter`` and ``relate_filter``) and its
constraints. ``surface_forms.json`` holds the words for every slot value. Nothing about a
family is hard-coded here: this module only interprets the data.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache, cached_property, lru_cache
from importlib import resources
from typing import Any

from curiosity.lang.program import Node, Program

SLOT_RE = re.compile(r"<([A-Za-z][A-Za-z0-9_]*)(:plural)?>")
"""A slot in a text pattern: ``<C1>`` (singular form) or ``<S2:plural>``."""

PARAM_TYPES: tuple[str, ...] = ("Color", "Material", "Shape", "Relation")


@dataclass(frozen=True)
class Param:
    """A slot of a family: its name (``C1``) and type (``Color``)."""

    name: str
    type: str


@dataclass(frozen=True)
class TemplateNode:
    """A node of a family's program template; side inputs may be ``<SLOT>`` references."""

    type: str
    inputs: tuple[int, ...] = ()
    side_inputs: tuple[str, ...] = ()


@dataclass(frozen=True)
class Constraint:
    """A constraint on slot values. The only type is ``distinct`` (pairwise different)."""

    type: str
    params: tuple[str, ...]

    def violation(self, values: Mapping[str, str]) -> str | None:
        """A message describing how ``values`` break the constraint, or None."""
        chosen = [values[p] for p in self.params]
        if len(set(chosen)) != len(chosen):
            listed = ", ".join(f"{p}={values[p]!r}" for p in self.params)
            return f"{', '.join(self.params)} must be pairwise different (got {listed})"
        return None


@dataclass(frozen=True)
class SurfaceForm:
    """The words for one slot value: rendered ``forms`` (first is canonical), ``plural``
    forms for plural slots, and ``parse_only`` forms accepted by the parser only."""

    forms: tuple[str, ...]
    plural: tuple[str, ...] = ()
    parse_only: tuple[str, ...] = ()

    def rendered(self, plural: bool) -> tuple[str, ...]:
        """The forms a renderer may choose from."""
        return self.plural if plural else self.forms

    def parsed(self, plural: bool) -> tuple[str, ...]:
        """The forms a parser accepts."""
        return self.rendered(plural) + self.parse_only


@dataclass(frozen=True)
class Family:
    """One question family.

    Attributes:
        name: Family name (``one_hop``).
        hops: Number of relation hops.
        meaning: One-line description of what a True answer means.
        params: The slots, in canonical order.
        patterns: Alternative text patterns; the first is canonical.
        nodes: The program template.
        constraints: Constraints on slot values.
    """

    name: str
    hops: int
    meaning: str
    params: tuple[Param, ...]
    patterns: tuple[str, ...]
    nodes: tuple[TemplateNode, ...]
    constraints: tuple[Constraint, ...]

    @cached_property
    def param_names(self) -> tuple[str, ...]:
        """Slot names, in canonical order."""
        return tuple(p.name for p in self.params)

    @cached_property
    def param_types(self) -> dict[str, str]:
        """Slot name -> slot type."""
        return {p.name: p.type for p in self.params}

    def param_type(self, name: str) -> str:
        """The type of slot ``name``."""
        try:
            return self.param_types[name]
        except KeyError:
            raise ValueError(f"family {self.name!r} has no slot {name!r}") from None

    @cached_property
    def _distinct_positions(self) -> tuple[tuple[int, ...], ...]:
        return tuple(
            tuple(self.param_names.index(name) for name in c.params) for c in self.constraints
        )

    def accepts(self, combo: tuple[str, ...]) -> bool:
        """Whether slot values given in slot order satisfy every constraint (fast check)."""
        return all(len({combo[i] for i in idx}) == len(idx) for idx in self._distinct_positions)

    def violation(self, values: Mapping[str, str]) -> str | None:
        """The first constraint ``values`` break, as a message, or None."""
        for constraint in self.constraints:
            message = constraint.violation(values)
            if message is not None:
                return message
        return None


@dataclass(frozen=True)
class Grammar:
    """All families, macros, enumeration domains and surface forms."""

    families: tuple[Family, ...]
    macros: Mapping[str, tuple[str, ...]]
    domains: Mapping[str, tuple[str, ...]]
    surface: Mapping[str, Mapping[str, SurfaceForm]]

    def family(self, name: str) -> Family:
        """The family called ``name``.

        Raises:
            ValueError: For an unknown family.
        """
        for fam in self.families:
            if fam.name == name:
                return fam
        names = tuple(f.name for f in self.families)
        raise ValueError(f"unknown question family {name!r}; expected one of {names}")

    def check_value(self, param_type: str, value: str) -> None:
        """Raise ValueError unless ``value`` is a known value of ``param_type``."""
        if value not in self.surface[param_type]:
            known = tuple(self.surface[param_type])
            raise ValueError(f"unknown {param_type} value {value!r}; expected one of {known}")


def _read_json(name: str) -> Any:
    text = resources.files("curiosity.lang").joinpath("templates", name).read_text("utf-8")
    return json.loads(text)


def _parse_family(raw: Mapping[str, Any], macros: Mapping[str, tuple[str, ...]]) -> Family:
    name = raw["name"]
    params = tuple(Param(p["name"], p["type"]) for p in raw["params"])
    names = {p.name for p in params}
    for p in params:
        if p.type not in PARAM_TYPES:
            raise ValueError(f"family {name!r}: slot {p.name!r} has unknown type {p.type!r}")
    patterns = tuple(raw["text"])
    for pattern in patterns:
        used = [m.group(1) for m in SLOT_RE.finditer(pattern)]
        if sorted(used) != sorted(names):
            raise ValueError(f"family {name!r}: pattern {pattern!r} must use each slot once")
    nodes = tuple(
        TemplateNode(n["type"], tuple(n.get("inputs", ())), tuple(n.get("side_inputs", ())))
        for n in raw["nodes"]
    )
    constraints = tuple(Constraint(c["type"], tuple(c["params"])) for c in raw["constraints"])
    for c in constraints:
        if c.type != "distinct" or not set(c.params) <= names:
            raise ValueError(f"family {name!r}: bad constraint {c!r}")
    family = Family(
        name, int(raw["hops"]), raw.get("meaning", ""), params, patterns, nodes, constraints
    )
    for node in nodes:
        if node.type in macros and len(node.side_inputs) != len(macros[node.type]):
            raise ValueError(
                f"family {name!r}: macro {node.type!r} needs {len(macros[node.type])} side inputs"
            )
    return family


@lru_cache(maxsize=1)
def load_grammar() -> Grammar:
    """Load and check ``families.json`` and ``surface_forms.json`` (cached)."""
    fam_raw = _read_json("families.json")
    surf_raw = _read_json("surface_forms.json")
    macros = {k: tuple(v) for k, v in fam_raw["macros"].items()}
    surface = {
        t: {
            value: SurfaceForm(
                tuple(entry["forms"]),
                tuple(entry.get("plural", ())),
                tuple(entry.get("parse_only", ())),
            )
            for value, entry in values.items()
        }
        for t, values in surf_raw["types"].items()
    }
    if set(surface) != set(PARAM_TYPES):
        raise ValueError(f"surface_forms.json must define exactly the types {PARAM_TYPES}")
    domains = {t: tuple(v) for t, v in fam_raw["domains"].items()}
    for t, values in domains.items():
        for value in values:
            if value not in surface[t]:
                raise ValueError(f"domain value {value!r} of {t} has no surface form")
    families = tuple(_parse_family(f, macros) for f in fam_raw["families"])
    return Grammar(families, macros, domains, surface)


@lru_cache(maxsize=4096)
def _node(node_type: str, inputs: tuple[int, ...], sides: tuple[str, ...]) -> Node:
    """Nodes are immutable, so identical ones are shared between programs."""
    return Node(node_type, inputs, sides)


_Step = tuple[tuple[str, ...], bool, tuple[int, ...], tuple[tuple[bool, str], ...]]


@cache
def _plan(family_name: str) -> tuple[_Step, ...]:
    """The node template with macros and slot references resolved once."""
    grammar = load_grammar()
    macros = grammar.macros
    steps: list[_Step] = []
    for template in grammar.family(family_name).nodes:
        sides = []
        for side in template.side_inputs:
            match = SLOT_RE.fullmatch(side)
            sides.append((True, match.group(1)) if match else (False, side))
        is_macro = template.type in macros
        types = macros[template.type] if is_macro else (template.type,)
        steps.append((types, is_macro, template.inputs, tuple(sides)))
    return tuple(steps)


def build_program(family: Family, values: Mapping[str, str]) -> Program:
    """Instantiate ``family``'s node template with slot ``values``.

    A macro expands into one node per side input, chained; a ``filter_*`` step whose value is
    empty (an unset material) is left out. Template indices then refer to the last node of
    each expansion.

    Raises:
        ValueError: If the instantiated program is invalid.
    """
    nodes: list[Node] = []
    index_map: list[int] = []
    for types, is_macro, template_inputs, side_refs in _plan(family.name):
        inputs = tuple(index_map[i] for i in template_inputs)
        sides = [values[ref] if is_slot else ref for is_slot, ref in side_refs]
        if not is_macro:
            nodes.append(_node(types[0], inputs, tuple(sides)))
            index_map.append(len(nodes) - 1)
            continue
        current = inputs
        for node_type, side in zip(types, sides, strict=True):
            if side == "" and node_type.startswith("filter_"):
                continue
            nodes.append(_node(node_type, current, (side,)))
            current = (len(nodes) - 1,)
        if current == inputs:
            raise ValueError(f"a macro of family {family.name!r} expanded to no node")
        index_map.append(current[0])
    return Program(tuple(nodes))
