"""The answerer interface and the ground-truth answerer."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import curiosity.lang
from curiosity.lang import (
    Answerer,
    GroundTruthAnswerer,
    Scene,
    SceneBatch,
    answer,
    enumerate_questions,
    execute,
)


def _scenes(batch: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack(
        [rng.uniform(-0.3, 0.3, size=(batch, 5)), rng.uniform(-0.2, 0.4, size=(batch, 5))], axis=-1
    )


def test_ground_truth_answerer_shapes_and_values() -> None:
    answerer = GroundTruthAnswerer()
    assert isinstance(answerer, Answerer)
    assert answerer.requires == frozenset({"positions"})
    questions = enumerate_questions("one_hop")[:40] + enumerate_questions("two_hop")[:10]
    scenes = _scenes(16)
    got = answerer.answer(questions, SceneBatch(positions=scenes))
    assert got.shape == (16, 50) and got.dtype == np.bool_
    expected = [[execute(q.program, Scene(s)) for q in questions] for s in scenes]
    np.testing.assert_array_equal(got, np.array(expected))
    one = answerer.answer(questions, SceneBatch(positions=scenes[0]))
    assert one.shape == (1, 50)
    np.testing.assert_array_equal(one[0], got[0])


def test_compile_cache_hits_and_eviction() -> None:
    answerer = GroundTruthAnswerer(cache_size=2)
    a = enumerate_questions("one_hop")[:5]
    b = enumerate_questions("one_hop")[5:9]
    c = enumerate_questions("zero_hop")[:2]
    batch = SceneBatch(positions=_scenes(3))
    answerer.answer(a, batch)
    answerer.answer([q.with_text("other words") for q in a], batch)  # same programs: a hit
    info = answerer.cache_info()
    assert (info.hits, info.misses, info.size, info.maxsize) == (1, 1, 1, 2)
    assert answerer.compiled(a) is answerer.compiled(a)
    answerer.answer(b, batch)
    answerer.answer(a, batch)  # a is now the most recently used
    answerer.answer(c, batch)  # evicts b
    assert answerer.cache_info().size == 2
    misses = answerer.cache_info().misses
    answerer.answer(a, batch)
    assert answerer.cache_info().misses == misses
    answerer.answer(b, batch)
    assert answerer.cache_info().misses == misses + 1


def test_missing_positions_is_a_clear_error() -> None:
    frames = np.zeros((2, 64, 64, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match="needs scenes.positions"):
        GroundTruthAnswerer().answer(enumerate_questions("one_hop")[:1], SceneBatch(frames=frames))
    with pytest.raises(ValueError, match="cache_size"):
        GroundTruthAnswerer(cache_size=0)


def test_answer_convenience() -> None:
    positions = np.array([[0.0, 0.0], [-0.4, 0.0], [3, 3], [6, 6], [9, 9]])
    assert answer("There is a red sphere; are there any blue spheres left of it?", positions)
    assert not answer("There is a red sphere; are there any blue spheres right of it?", positions)
    q = enumerate_questions("one_hop")[0]
    assert answer(q, positions) == execute(q.program, Scene(positions))


def test_public_api_is_exported() -> None:
    for name in curiosity.lang.__all__:
        assert hasattr(curiosity.lang, name), name


def test_no_heavy_dependencies_are_imported() -> None:
    package = Path(curiosity.lang.__file__).parent
    for path in package.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            for name in names:
                root = name.split(".")[0]
                assert root not in {"mujoco", "gymnasium", "gym", "torch", "dm_control"}, path
                if root == "curiosity":  # itself, and the world's facts (pure constants)
                    assert name.startswith("curiosity.lang") or name == "curiosity.world", (
                        path,
                        name,
                    )
