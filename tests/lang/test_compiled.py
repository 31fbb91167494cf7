"""The batched compiled path must equal the scalar interpreter exactly."""

from __future__ import annotations

import numpy as np
import pytest

import curiosity.lang.compiled as compiled_module
from curiosity.lang import (
    DEFAULT_OBJECTS,
    Node,
    ObjectAttributes,
    Program,
    Scene,
    compile_questions,
    enumerate_questions,
    execute,
    parse_question,
)
from curiosity.lang.relations import RELATIONS


def random_scenes(
    rng: np.random.Generator, batch: int, n: int = 5, dim: int = 3, spread: float = 0.5
) -> np.ndarray:
    """Centres on the table (z near the settled height in 3-D)."""
    scenes = np.empty((batch, n, dim))
    scenes[..., 0] = rng.uniform(-spread, spread, size=(batch, n))
    scenes[..., 1] = rng.uniform(-0.3, -0.3 + 1.6 * spread, size=(batch, n))
    if dim == 3:
        scenes[..., 2] = rng.normal(-0.191, 0.004, size=(batch, n))
    return scenes


def reference(programs, scenes, objects=DEFAULT_OBJECTS) -> np.ndarray:
    built = [Scene(s, objects) for s in scenes]
    return np.array([[execute(p, s) for p in programs] for s in built], dtype=bool)


def test_all_one_hop_on_200_scenes() -> None:
    rng = np.random.default_rng(1)
    questions = enumerate_questions("one_hop")
    programs = [q.program for q in questions]
    scenes = random_scenes(rng, 200, dim=3)
    got = compile_questions(questions).answer(scenes)
    assert got.shape == (200, 320) and got.dtype == np.bool_
    np.testing.assert_array_equal(got, reference(programs, scenes))
    assert 0.1 < got.mean() < 0.4


def test_all_one_hop_on_2d_scenes() -> None:
    rng = np.random.default_rng(2)
    questions = enumerate_questions("one_hop")
    scenes = random_scenes(rng, 60, dim=2, spread=0.35)
    got = compile_questions(questions).answer(scenes)
    np.testing.assert_array_equal(got, reference([q.program for q in questions], scenes))


@pytest.mark.parametrize("family", ["two_hop", "three_hop"])
def test_random_multi_hop(family: str) -> None:
    rng = np.random.default_rng(len(family))
    questions = enumerate_questions(family)
    picks = [questions[int(i)] for i in rng.choice(len(questions), size=300, replace=False)]
    scenes = random_scenes(rng, 40, spread=0.3)  # crowded, so that many answers are True
    got = compile_questions(picks).answer(scenes)
    np.testing.assert_array_equal(got, reference([q.program for q in picks], scenes))
    assert got.any() and not got.all()


def test_whole_two_hop_family_against_reference_on_a_few_scenes() -> None:
    rng = np.random.default_rng(7)
    questions = enumerate_questions("two_hop")
    scenes = random_scenes(rng, 3, spread=0.3)
    got = compile_questions(questions).answer(scenes)
    np.testing.assert_array_equal(got, reference([q.program for q in questions], scenes))


def test_zero_hop_and_impossible_materials() -> None:
    rng = np.random.default_rng(3)
    questions = enumerate_questions("zero_hop", materials=("", "rubber", "metal"))
    questions += enumerate_questions("one_hop", materials=("metal", "rubber"))
    scenes = random_scenes(rng, 30, spread=0.35)
    got = compile_questions(questions).answer(scenes)
    np.testing.assert_array_equal(got, reference([q.program for q in questions], scenes))
    metal = np.array(["metal" in dict(q.params).values() for q in questions])
    zero = np.array([q.family == "zero_hop" for q in questions])
    assert got[:, zero & ~metal].all()  # every colour exists, in rubber
    assert not got[:, metal].any()  # nothing is metal
    assert got[:, ~zero & ~metal].any()


def test_single_scene_shape_and_question_order() -> None:
    rng = np.random.default_rng(4)
    questions = enumerate_questions("one_hop")[::-7] + enumerate_questions("zero_hop")[:3]
    compiled = compile_questions(questions)
    assert len(compiled) == len(questions)
    scene = random_scenes(rng, 1)[0]
    single = compiled.answer(scene)
    assert single.shape == (len(questions),)
    np.testing.assert_array_equal(single, compiled.answer(scene[None])[0])
    np.testing.assert_array_equal(single, reference([q.program for q in questions], [scene])[0])
    assert compile_questions([]).answer(random_scenes(rng, 4)).shape == (4, 0)
    assert compiled.answer(np.zeros((0, 5, 2))).shape == (0, len(questions))
    only_constant = compile_questions(enumerate_questions("zero_hop")).answer(random_scenes(rng, 3))
    assert only_constant.shape == (3, 10) and only_constant.all()


def test_programs_and_questions_mix() -> None:
    q = parse_question("There is a red sphere; are there any blue spheres left of it?")
    compiled = compile_questions([q, q.program, q])
    scenes = random_scenes(np.random.default_rng(5), 30, spread=0.3)
    got = compiled.answer(scenes)
    assert (got[:, 0] == got[:, 1]).all() and (got[:, 1] == got[:, 2]).all()
    with pytest.raises(TypeError, match="neither a Question nor a Program"):
        compile_questions(["There is a red sphere"])  # type: ignore[list-item]


def test_input_errors() -> None:
    compiled = compile_questions(enumerate_questions("one_hop")[:4])
    with pytest.raises(ValueError, match="compiled for 5"):
        compiled.answer(np.zeros((2, 4, 2)))
    with pytest.raises(ValueError, match="shape"):
        compiled.answer(np.zeros((2, 5, 4)))
    with pytest.raises(ValueError, match="finite"):
        compiled.answer(np.full((5, 2), np.inf))


def test_chunked_batches_equal_one_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(6)
    questions = enumerate_questions("two_hop")[::37]
    scenes = random_scenes(rng, 50, spread=0.3)
    expected = compile_questions(questions).answer(scenes)
    monkeypatch.setattr(compiled_module, "_CHUNK_ELEMENTS", 2000)
    small = compile_questions(questions)
    assert small._chunk < 50
    np.testing.assert_array_equal(small.answer(scenes), expected)


def _random_program(rng: np.random.Generator) -> Program:
    """A random well-typed program using every node type."""
    filters = [
        ("filter_color", ["red", "blue", "green"]),
        ("filter_shape", ["thing", "cube", "sphere"]),
        ("filter_material", ["rubber", "metal"]),
        ("filter_size", ["small", "large"]),
    ]
    nodes = [Node("scene")]
    sets, bools = [0], []
    for _ in range(int(rng.integers(3, 10))):
        choice = rng.integers(5)
        if choice == 0:
            name, values = filters[int(rng.integers(len(filters)))]
            nodes.append(Node(name, (int(rng.choice(sets)),), (str(rng.choice(values)),)))
        elif choice == 1:
            nodes.append(
                Node("relate", (int(rng.choice(sets)),), (RELATIONS[int(rng.integers(4))],))
            )
        elif choice == 2:
            kind = "intersect" if rng.random() < 0.5 else "union"
            nodes.append(Node(kind, (int(rng.choice(sets)), int(rng.choice(sets)))))
        elif choice == 3:
            nodes.append(Node("scene"))
        else:
            nodes.append(Node("exist", (int(rng.choice(sets)),)))
            bools.append(len(nodes) - 1)
            continue
        sets.append(len(nodes) - 1)
    nodes.append(Node("exist", (len(nodes) - 1 if sets[-1] == len(nodes) - 1 else sets[-1],)))
    bools.append(len(nodes) - 1)
    while len(bools) > 1 and rng.random() < 0.7:
        nodes.append(Node("and", (bools[-1], int(rng.choice(bools[:-1])))))
        bools.append(len(nodes) - 1)
    return Program(tuple(nodes))


def test_random_programs_on_another_attribute_table() -> None:
    rng = np.random.default_rng(8)
    objects = (
        ObjectAttributes("red", shape="cube", material="metal", size="small"),
        ObjectAttributes("red"),
        ObjectAttributes("blue", shape="cylinder"),
        ObjectAttributes("green", shape="cube"),
        ObjectAttributes("blue", material="metal"),
        ObjectAttributes("green", size="small"),
    )
    programs = [_random_program(rng) for _ in range(300)]
    scenes = random_scenes(rng, 40, n=6, spread=0.3)
    compiled = compile_questions(programs, objects=objects)
    got = compiled.answer(scenes)
    np.testing.assert_array_equal(got, reference(programs, scenes, objects))
    assert got.any() and not got.all()
    kinds = compiled.describe()
    assert {"relate", "exist", "union", "intersect"} <= set(kinds)  # the general kernels ran


def test_thresholds_are_passed_through() -> None:
    q = parse_question("There is a red sphere; are there any blue spheres right of it?")
    scene = np.array([[0.0, 0.0], [0.65, 0.0], [5, 5], [9, 9], [-5, 5]])
    assert compile_questions([q]).answer(scene)[0]
    assert not compile_questions([q], max_distance=0.6).answer(scene)[0]
    assert not execute(q.program, Scene(scene), max_distance=0.6)


def test_sharing_is_exploited() -> None:
    sizes = compile_questions(enumerate_questions("two_hop")).describe()
    assert sizes == {"set_const": 5, "relate_const": 80, "exist_relate": 960}
    sizes = compile_questions(enumerate_questions("one_hop")).describe()
    assert sizes == {"set_const": 5, "exist_relate_const": 80}


def test_unusual_thresholds_match_the_reference() -> None:
    rng = np.random.default_rng(12)
    questions = enumerate_questions("one_hop")[::5] + enumerate_questions("two_hop")[::97]
    scenes = random_scenes(rng, 20, spread=0.4)
    for kwargs in ({"min_cosine": -0.5}, {"max_distance": 2.0}, {"min_cosine": 0.9}):
        got = compile_questions(questions, **kwargs).answer(scenes)
        expected = np.array(
            [[execute(q.program, Scene(s), **kwargs) for q in questions] for s in scenes]
        )
        np.testing.assert_array_equal(got, expected)
