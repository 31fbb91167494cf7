"""Nodes and programs: validation, JSON, keys, dead nodes."""

from __future__ import annotations

import json

import pytest

from curiosity.lang import (
    NODE_TYPES,
    Node,
    Program,
    enumerate_questions,
    parse_question,
    relation_triples,
)
from curiosity.lang.templates import load_grammar


def _one_hop_nodes() -> list[Node]:
    return [
        Node("scene"),
        Node("filter_color", (0,), ("blue",)),
        Node("filter_shape", (1,), ("sphere",)),
        Node("exist", (2,)),
        Node("relate", (2,), ("front",)),
        Node("filter_color", (4,), ("purple",)),
        Node("filter_material", (5,), ("rubber",)),
        Node("filter_shape", (6,), ("sphere",)),
        Node("exist", (7,)),
    ]


def test_node_types() -> None:
    assert set(NODE_TYPES) == {
        "scene",
        "filter_color",
        "filter_material",
        "filter_shape",
        "filter_size",
        "relate",
        "intersect",
        "union",
        "exist",
        "and",
    }


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("count", (0,)), "unknown node type 'count'"),
        (("scene", (0,)), "takes 0 input"),
        (("exist", ()), "takes 1 input"),
        (("filter_color", (0,)), "takes 1 side input"),
        (("relate", (0,), ("above",)), "unknown relation 'above'"),
        (("filter_material", (0,), ("",)), "must not be empty"),
        (("and", (0, "1")), "integers"),
    ],
)
def test_node_validation(args: tuple, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Node(*args)


def test_node_lists_become_tuples() -> None:
    node = Node("filter_color", [0], ["red"])  # type: ignore[arg-type]
    assert node.inputs == (0,) and node.side_inputs == ("red",)
    assert node == Node("filter_color", (0,), ("red",))


@pytest.mark.parametrize(
    ("nodes", "message"),
    [
        ([], "at least one node"),
        ([Node("scene"), Node("exist", (1,))], "not an earlier node"),
        (
            [
                Node("scene"),
                Node("exist", (0,)),
                Node("relate", (1,), ("left",)),
                Node("exist", (2,)),
            ],
            "needs set inputs",
        ),
        ([Node("scene"), Node("and", (0, 0))], "needs bool inputs"),
        ([Node("scene"), Node("filter_color", (0,), ("red",))], "must give a bool"),
    ],
)
def test_program_validation(nodes: list[Node], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Program(tuple(nodes))


def test_json_round_trip_and_key() -> None:
    program = Program(tuple(_one_hop_nodes()))
    data = program.to_json()
    assert data[4] == {"type": "relate", "inputs": [2], "side_inputs": ["front"]}
    assert Program.from_json(data) == program
    assert Program.from_json(json.dumps(data)) == program
    assert program.key == json.dumps(data, separators=(",", ":"))
    assert hash(program) == hash(Program.from_json(data))
    assert len({program, Program.from_json(data)}) == 1
    assert len(program) == 9


def test_from_json_tolerates_original_caches_and_missing_keys() -> None:
    data = [
        {"type": "scene", "_output": [0, 1, 2, 3, 4]},
        {"type": "filter_color", "inputs": [0], "side_inputs": ["red"], "_output": [0]},
        {"type": "exist", "inputs": [1]},
    ]
    program = Program.from_json(data)
    assert program.nodes[0] == Node("scene")
    with pytest.raises(ValueError, match="unknown key"):
        Program.from_json([{"type": "scene", "value_inputs": []}, {"type": "exist", "inputs": [0]}])
    with pytest.raises(ValueError, match="no 'type'"):
        Program.from_json([{"inputs": []}])
    with pytest.raises(ValueError, match="malformed"):
        Program.from_json("[{")
    with pytest.raises(ValueError, match="list of node"):
        Program.from_json(json.dumps({"type": "scene"}))


def test_programs_differ_by_any_node() -> None:
    a = Program(tuple(_one_hop_nodes()))
    nodes = _one_hop_nodes()
    nodes[4] = Node("relate", (2,), ("behind",))
    b = Program(tuple(nodes))
    assert a != b and a.key != b.key
    assert a != "not a program"


def test_live_nodes_skip_dangling_exist() -> None:
    program = Program(tuple(_one_hop_nodes()))
    assert program.live_nodes() == (0, 1, 2, 4, 5, 6, 7, 8)


def test_relation_triples_of_each_family() -> None:
    one = parse_question("There is a red sphere; are there any blue balls left of it?")
    assert one.program.relation_triples() == [("red", "left", "blue")]
    two = parse_question(
        "Are there any purple rubber balls that are on the left side of the "
        "red sphere that is behind the blue matte ball?"
    )
    assert sorted(two.program.relation_triples()) == [
        ("blue", "behind", "red"),
        ("red", "left", "purple"),
    ]
    three = parse_question(
        "There is a green rubber ball behind the red sphere; are there any "
        "blue balls in front of the purple matte sphere?"
    )
    assert sorted(three.program.relation_triples()) == [
        ("purple", "front", "blue"),
        ("red", "behind", "green"),
    ]


def _triples_of_json(text: str) -> list[tuple[str, str, str]]:
    return relation_triples(parse_question(text).program.key)


def test_relation_triples_of_the_json_form_in_program_order() -> None:
    assert _triples_of_json("There is a purple sphere; are there any red spheres behind it?") == [
        ("purple", "behind", "red")
    ]
    assert _triples_of_json(
        "There is a cyan rubber sphere behind the blue sphere, are there any green matte "
        "spheres in front of the purple ball?"
    ) == [("blue", "behind", "cyan"), ("purple", "front", "green")]
    assert _triples_of_json(
        "Are there any red rubber spheres that are left of the green rubber sphere that is to "
        "the left of the purple sphere?"
    ) == [("purple", "left", "green"), ("green", "left", "red")]


@pytest.mark.parametrize(
    ("family", "count"), [("zero_hop", 0), ("one_hop", 1), ("two_hop", 2), ("three_hop", 2)]
)
def test_every_program_of_a_family_relates_its_slot_colours(family: str, count: int) -> None:
    """One triple per relation slot, made of the question's colour and relation slot values."""
    fam = load_grammar().family(family)
    for question in enumerate_questions(family):
        triples = question.program.relation_triples()
        assert relation_triples(question.program.key) == triples  # the JSON form
        assert len(triples) == count
        colours = {v for k, v in question.params if fam.param_type(k) == "Color"}
        relations = [v for k, v in question.params if fam.param_type(k) == "Relation"]
        assert all({a, t} <= colours and a != t for a, _, t in triples)
        assert sorted(r for _, r, _ in triples) == sorted(relations)
