"""Parsing: every renderable wording, parse-only forms, the paper's and the pickle's examples."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from curiosity.lang import (
    QuestionParseError,
    answer,
    enumerate_questions,
    parse_question,
    render_text,
    render_uniforms,
)
from curiosity.lang.templates import SLOT_RE, load_grammar
from curiosity.lang.wording import pattern_forms


def _all_wordings(question) -> list[str]:
    """Every text of every pattern with every combination of surface forms (built here from
    the JSON data, independently of the renderer)."""
    grammar = load_grammar()
    family = grammar.family(question.family)
    values = dict(question.params)
    texts = []
    for pattern in family.patterns:
        slots = list(SLOT_RE.finditer(pattern))
        choices = []
        for m in slots:
            entry = grammar.surface[family.param_type(m.group(1))][values[m.group(1)]]
            choices.append(entry.plural if m.group(2) else entry.forms)
        for combo in itertools.product(*choices):
            text = pattern
            for m, form in zip(slots, combo, strict=True):
                text = text.replace(m.group(0), form, 1)
            texts.append(" ".join(text.split()))
    return texts


def test_every_one_hop_wording_parses_back() -> None:
    total = 0
    for question in enumerate_questions("one_hop"):
        wordings = _all_wordings(question)
        total += len(wordings)
        for text in wordings:
            parsed = parse_question(text)
            assert parsed.program == question.program, text
            assert parsed.params == question.params and parsed.text == text
    assert total == 11520


@pytest.mark.parametrize("family", ["zero_hop", "two_hop", "three_hop"])
def test_random_wordings_parse_back(family: str) -> None:
    rng = np.random.default_rng(len(family))
    questions = enumerate_questions(family)
    picks = rng.choice(len(questions), size=min(600, len(questions)), replace=True)
    for index in picks:
        question = questions[int(index)]
        text = render_text(question, rng)
        assert parse_question(text).program == question.program, text
        assert parse_question(question.text).program == question.program


def test_renderer_only_produces_enumerated_wordings() -> None:
    rng = np.random.default_rng(0)
    for question in enumerate_questions("one_hop")[::16]:
        allowed = set(_all_wordings(question))
        for _ in range(20):
            assert render_text(question, rng) in allowed


def test_uniform_renderer_reaches_exactly_the_enumerated_wordings() -> None:
    """``render_uniforms`` (the dataset's wording) covers every wording and nothing else."""
    grammar = load_grammar()
    for question in enumerate_questions("one_hop")[::16]:
        family = grammar.family(question.family)
        reached = set()
        for p in range(len(family.patterns)):
            pieces = pattern_forms(family, p, dict(question.params))
            slots = [forms for forms in pieces if not isinstance(forms, str)]
            for combo in itertools.product(*(range(len(forms)) for forms in slots)):
                uniforms = [(p + 0.5) / len(family.patterns)]
                uniforms += [(c + 0.5) / len(forms) for c, forms in zip(combo, slots, strict=True)]
                reached.add(render_uniforms(question, uniforms))
        assert reached == set(_all_wordings(question))


@pytest.mark.parametrize(
    ("text", "relation"),
    [
        ("There is a blue rubber sphere; are there any red spheres right it?", "right"),
        ("There is a blue rubber sphere; are there any red spheres front it?", "front"),
        ("There is a blue rubber sphere; are there any red spheres behind it?", "behind"),
        ("There is a blue rubber sphere; are there any red spheres left it?", "left"),
        ("There is a blue rubber sphere, are there any red spheres left it?", "left"),
    ],
)
def test_parse_only_bare_relations(text: str, relation: str) -> None:
    q = parse_question(text)
    assert q.family == "one_hop"
    assert dict(q.params) == {
        "C1": "blue",
        "M1": "rubber",
        "S1": "sphere",
        "R1": relation,
        "C2": "red",
        "M2": "",
        "S2": "sphere",
    }
    canonical = enumerate_questions("one_hop")
    assert q in canonical  # same program as the enumerated (grammatical) question


def test_paper_examples() -> None:
    one = parse_question(
        "There is a red metallic sphere; are there any green matte balls left of it?"
    )
    assert one.family == "one_hop" and one.param("M1") == "metal" and one.param("M2") == "rubber"
    two = parse_question(
        "Are there any purple rubber balls that are on the left side of the red sphere that is "
        "behind the blue matte ball?"
    )
    assert two.family == "two_hop"
    assert two.semantic_key == ("two_hop", "blue", "behind", "red", "left", "purple")
    three = parse_question(
        "There is a green rubber ball behind the red metallic sphere; are there any blue balls "
        "in front of the purple matte sphere?"
    )
    assert three.family == "three_hop"
    assert three.semantic_key == ("three_hop", "green", "behind", "red", "blue", "front", "purple")
    # No object is metal in the default world, so "metallic" phrases match nothing.
    positions = np.array([[0.0, 0.0], [0.0, -0.4], [-0.4, 0.0], [0.5, 0.0], [0.5, 0.4]])
    assert answer(one, positions) is False
    assert answer(three, positions) is False
    assert answer(two, positions) is False  # red is not behind blue here
    positions[0] = [0.0, -0.8]  # now red is behind blue ...
    positions[3] = [-0.4, -0.8]  # ... and purple is left of red
    assert answer(two, positions) is True


@pytest.mark.parametrize(
    ("text", "anchor", "relation", "target", "target_material"),
    [
        (
            "There is a blue ball; are there any purple rubber spheres in front of it?",
            "blue",
            "front",
            "purple",
            "rubber",
        ),
        (
            "There is a purple rubber sphere; are there any red spheres behind it?",
            "purple",
            "behind",
            "red",
            "",
        ),
        (
            "There is a blue rubber sphere; are there any cyan rubber balls on the right side of "
            "it?",
            "blue",
            "right",
            "cyan",
            "rubber",
        ),
        (
            "There is a cyan ball, are there any purple matte balls right of it?",
            "cyan",
            "right",
            "purple",
            "rubber",
        ),
    ],
)
def test_pickle_examples(
    text: str, anchor: str, relation: str, target: str, target_material: str
) -> None:
    q = parse_question(text)
    assert (q.param("C1"), q.param("R1"), q.param("C2"), q.param("M2")) == (
        anchor,
        relation,
        target,
        target_material,
    )
    # Meaning: the target object is `relation` of the anchor.
    offsets = {"front": (0.0, 0.4), "behind": (0.0, -0.4), "right": (0.4, 0.0), "left": (-0.4, 0.0)}
    colours = ["red", "blue", "green", "purple", "cyan"]
    positions = np.array([[3.0 * k, 5.0] for k in range(5)])  # far apart: nothing related
    positions[colours.index(anchor)] = (0.0, 0.0)
    assert answer(q, positions) is False
    positions[colours.index(target)] = offsets[relation]
    assert answer(q, positions) is True


def test_case_whitespace_and_question_mark_are_free() -> None:
    reference = parse_question("There is a red sphere; are there any blue spheres left of it?")
    for text in [
        "there is a red sphere; are there any blue spheres left of it?",
        "THERE IS A RED SPHERE; ARE THERE ANY BLUE SPHERES LEFT OF IT?",
        "  There   is a red\tsphere ;are there any blue spheres  left of it",
        "There is a red sphere; are there any blue spheres left of it ?",
        "There is a red sphere; are there any blue spheres left of it??",
    ]:
        assert parse_question(text) == reference


def test_unknown_words_are_named() -> None:
    with pytest.raises(QuestionParseError, match="unknown word 'gren'"):
        parse_question("There is a gren sphere; are there any red spheres left of it?")
    with pytest.raises(QuestionParseError, match=r"unknown words 'pink', 'cubez'"):
        parse_question("Are there any pink cubez?")
    with pytest.raises(QuestionParseError, match="unknown word '!'"):
        parse_question("Is there a red sphere!")


@pytest.mark.parametrize(
    "text",
    [
        "Is there a red sphere left of it?",
        "There is a red sphere; are there any blue spheres?",
        "Are there any red sphere?",  # singular where the pattern has a plural
        "sphere red a there is",
        "",
    ],
)
def test_wrong_sentence_shapes(text: str) -> None:
    with pytest.raises(QuestionParseError, match="does not match any question family"):
        parse_question(text)


def test_constraint_violation_and_bad_type() -> None:
    with pytest.raises(QuestionParseError, match="one_hop.*pairwise different"):
        parse_question("There is a red sphere; are there any red spheres left of it?")
    with pytest.raises(QuestionParseError, match="must be a string"):
        parse_question(3)  # type: ignore[arg-type]
    assert issubclass(QuestionParseError, ValueError)


def test_other_shapes_and_materials_parse() -> None:
    q = parse_question("There is a red shiny cube; are there any blue objects to the left of it?")
    assert q.param("S1") == "cube" and q.param("M1") == "metal" and q.param("S2") == "thing"
    q = parse_question("Is there a cyan cylinder?")
    assert q.family == "zero_hop" and q.param("S1") == "cylinder"
    z = parse_question("are there any purple matte blocks")
    assert (z.param("M1"), z.param("S1")) == ("rubber", "cube")


def test_material_before_colour_is_the_papers_goal_wording() -> None:
    from curiosity.lang import parse_question

    paper = parse_question(
        "There is a green sphere; are there any rubber cyan balls in front of it?"
    )
    templates = parse_question(
        "There is a green sphere; are there any cyan rubber balls in front of it?"
    )
    assert paper.program.key == templates.program.key
    assert paper.text.startswith("There is a green sphere; are there any rubber cyan")
    two = parse_question(
        "Are there any matte purple balls that are left of the red sphere that is "
        "behind the blue ball?"
    )
    assert two.param("M3") == "rubber" and two.param("C3") == "purple"
