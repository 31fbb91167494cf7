"""Families from the JSON data: enumeration, program layouts, rendering."""

from __future__ import annotations

import numpy as np
import pytest

from curiosity.lang import (
    COLORS,
    FAMILIES,
    RELATIONS,
    Question,
    enumerate_questions,
    family_for_hops,
    make_question,
    render_text,
    render_uniforms,
)
from curiosity.lang.templates import load_grammar
from curiosity.lang.wording import pattern_forms

COUNTS = {
    "zero_hop": (10, 5),
    "one_hop": (320, 80),
    "two_hop": (7680, 960),
    "three_hop": (30720, 1920),
}


def test_data_matches_code_constants() -> None:
    grammar = load_grammar()
    assert tuple(f.name for f in grammar.families) == FAMILIES
    assert [f.hops for f in grammar.families] == [0, 1, 2, 3]
    assert grammar.domains["Color"] == COLORS
    assert grammar.domains["Relation"] == RELATIONS
    assert set(grammar.surface["Relation"]) == set(RELATIONS)
    assert set(COLORS) <= set(grammar.surface["Color"])


def test_family_for_hops() -> None:
    assert [family_for_hops(h) for h in range(4)] == list(FAMILIES)
    with pytest.raises(ValueError, match="no question family with 4 hops"):
        family_for_hops(4)


@pytest.mark.parametrize("family", FAMILIES)
def test_enumeration_counts_and_uniqueness(family: str) -> None:
    questions = enumerate_questions(family)
    programs, meanings = COUNTS[family]
    assert len(questions) == programs
    assert len({q.program.key for q in questions}) == programs
    assert len({q.text for q in questions}) == programs
    assert len({q.semantic_key for q in questions}) == meanings
    assert all(q.family == family and q.hops == FAMILIES.index(family) for q in questions)
    assert enumerate_questions(family) == questions  # deterministic


def test_enumeration_with_other_materials() -> None:
    assert len(enumerate_questions("one_hop", materials=("rubber",))) == 80
    assert len(enumerate_questions("one_hop", materials=("", "rubber", "metal"))) == 720
    assert len(enumerate_questions("zero_hop", materials=("",))) == 5
    with pytest.raises(ValueError, match="unknown Material value 'wood'"):
        enumerate_questions("one_hop", materials=("wood",))
    with pytest.raises(ValueError, match="unknown question family 'four_hop'"):
        enumerate_questions("four_hop")


def test_one_hop_layout_is_the_originals() -> None:
    q = make_question(
        "one_hop",
        {
            "C1": "blue",
            "M1": "",
            "S1": "sphere",
            "R1": "front",
            "C2": "purple",
            "M2": "rubber",
            "S2": "sphere",
        },
    )
    assert [(n.type, n.inputs, n.side_inputs) for n in q.program.nodes] == [
        ("scene", (), ()),
        ("filter_color", (0,), ("blue",)),
        ("filter_shape", (1,), ("sphere",)),
        ("exist", (2,), ()),
        ("relate", (2,), ("front",)),
        ("filter_color", (4,), ("purple",)),
        ("filter_material", (5,), ("rubber",)),
        ("filter_shape", (6,), ("sphere",)),
        ("exist", (7,), ()),
    ]
    assert q.text == "There is a blue sphere; are there any purple rubber spheres in front of it?"
    layouts = {len(x.program) for x in enumerate_questions("one_hop")}
    assert layouts == {8, 9, 10}  # 8 without materials, 9 with one, 10 with both


def test_two_and_three_hop_layouts() -> None:
    two = enumerate_questions("two_hop")[0]
    assert [n.type for n in two.program.nodes] == [
        "scene",
        "filter_color",
        "filter_shape",
        "relate",
        "filter_color",
        "filter_shape",
        "relate",
        "filter_color",
        "filter_shape",
        "exist",
    ]
    assert dict(two.params)["C1"] == "red" and two.text.endswith("that is left of the red sphere?")
    three = enumerate_questions("three_hop")[0]
    types = [n.type for n in three.program.nodes]
    assert types.count("scene") == 2 and types[-1] == "and" and types.count("exist") == 2
    # First clause: relate from C2's filters, then C1's filters.
    relate = types.index("relate")
    assert three.program.nodes[relate - 2].side_inputs == (dict(three.params)["C2"],)
    assert three.program.nodes[relate + 1].side_inputs == (dict(three.params)["C1"],)


def test_constraints_are_enforced() -> None:
    for q in enumerate_questions("two_hop"):
        colours = {q.param("C1"), q.param("C2"), q.param("C3")}
        assert len(colours) == 3
    with pytest.raises(ValueError, match="pairwise different"):
        make_question(
            "one_hop",
            {
                "C1": "red",
                "M1": "",
                "S1": "sphere",
                "R1": "left",
                "C2": "red",
                "M2": "",
                "S2": "sphere",
            },
        )
    with pytest.raises(ValueError, match="needs the slots"):
        make_question("zero_hop", {"C1": "red"})
    with pytest.raises(ValueError, match="unknown Color value 'pink'"):
        make_question("zero_hop", {"C1": "pink", "M1": "", "S1": "sphere"})
    with pytest.raises(KeyError):
        enumerate_questions("zero_hop")[0].param("R1")


def test_question_identity_is_the_program() -> None:
    q = enumerate_questions("one_hop")[7]
    other = q.with_text("a different wording")
    assert other == q and hash(other) == hash(q) and other.text != q.text
    assert q != enumerate_questions("one_hop")[8]
    assert isinstance(q, Question) and q != "text"
    assert q.semantic_key == ("one_hop", q.param("C1"), q.param("R1"), q.param("C2"))


def test_render_text_canonical_and_random() -> None:
    q = enumerate_questions("one_hop")[3]
    assert render_text(q) == q.text
    assert render_text(q.params) == q.text  # family inferred from the slot names
    assert render_text(dict(q.params), family="one_hop") == q.text
    texts = {render_text(q, np.random.default_rng(s)) for s in range(200)}
    assert len(texts) > 4
    a = [render_text(q, np.random.default_rng(5)) for _ in range(3)]
    assert len(set(a)) == 1  # deterministic given the generator state
    plain = {render_text(q, np.random.default_rng(s), synonyms=False) for s in range(50)}
    assert plain == {q.text, q.text.replace(";", ",")}
    with pytest.raises(ValueError, match="no question family has exactly the slots"):
        render_text({"C1": "red"})


def test_render_text_and_render_uniforms_word_alike_for_the_same_choices() -> None:
    """Both renderers compose the language's pattern forms: the same pattern and form choices
    give the same text, canonical at zero."""
    for family in ("zero_hop", "one_hop", "two_hop", "three_hop"):
        questions = enumerate_questions(family)
        for index in range(0, len(questions), max(1, len(questions) // 40)):
            q = questions[index]
            assert render_uniforms(q, np.zeros(32)) == q.text
            patterns = load_grammar().family(family).patterns
            rng, replay = np.random.default_rng(index), np.random.default_rng(index)
            text = render_text(q, rng)
            pattern = int(replay.integers(len(patterns)))
            uniforms = [(pattern + 0.5) / len(patterns)]
            for forms in pattern_forms(load_grammar().family(family), pattern, dict(q.params)):
                if not isinstance(forms, str):
                    choice = int(replay.integers(len(forms))) if len(forms) > 1 else 0
                    uniforms.append((choice + 0.5) / len(forms))
            assert render_uniforms(q, uniforms) == text


def test_render_collapses_empty_material() -> None:
    q = make_question("zero_hop", {"C1": "green", "M1": "", "S1": "sphere"})
    assert q.text == "Are there any green spheres?"
    rendered = {render_text(q, np.random.default_rng(s)) for s in range(100)}
    assert rendered == {
        "Are there any green spheres?",
        "Are there any green balls?",
        "Is there a green sphere?",
        "Is there a green ball?",
    }
