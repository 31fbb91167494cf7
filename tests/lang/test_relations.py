"""The relation rule: thresholds, directions, 2-D vs 3-D, scalar reference vs tensor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from curiosity.lang.relations import (
    RELATION_MAX_DISTANCE,
    RELATION_MIN_COSINE,
    RELATIONS,
    relation_holds,
    relation_index,
    relation_tensor,
)

ORIGIN = (0.0, 0.0, 0.0)
# Offsets whose cosine with the named axis is exactly 0.6 (0.375 / 0.625, all exact in binary).
AT_COSINE = {
    "left": (-0.375, 0.5, 0.0),
    "right": (0.375, 0.5, 0.0),
    "front": (0.5, 0.375, 0.0),
    "behind": (0.5, -0.375, 0.0),
}
# The same offsets nudged so that the cosine is just above 0.6.
ABOVE_COSINE = {
    "left": (-0.375, 0.4999, 0.0),
    "right": (0.375, 0.4999, 0.0),
    "front": (0.4999, 0.375, 0.0),
    "behind": (0.4999, -0.375, 0.0),
}
AXIS = {
    "left": (-1.0, 0.0, 0.0),
    "right": (1.0, 0.0, 0.0),
    "front": (0.0, 1.0, 0.0),
    "behind": (0.0, -1.0, 0.0),
}


def _pair_tensor(offset: tuple[float, ...]) -> np.ndarray:
    return relation_tensor(np.array([ORIGIN[: len(offset)], offset]))


def test_constants_and_order() -> None:
    assert RELATIONS == ("left", "right", "front", "behind")
    assert RELATION_MIN_COSINE == 0.6
    assert RELATION_MAX_DISTANCE == 0.7
    assert [relation_index(r) for r in RELATIONS] == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="unknown relation 'above'"):
        relation_index("above")


@pytest.mark.parametrize("relation", RELATIONS)
def test_cosine_exactly_at_threshold_is_false(relation: str) -> None:
    assert 0.375 / 0.625 == 0.6  # the construction really hits the threshold
    offset = AT_COSINE[relation]
    assert not relation_holds(ORIGIN, offset, relation)
    assert not _pair_tensor(offset)[relation_index(relation), 0, 1]


@pytest.mark.parametrize("relation", RELATIONS)
def test_cosine_just_above_threshold_is_true(relation: str) -> None:
    offset = ABOVE_COSINE[relation]
    assert relation_holds(ORIGIN, offset, relation)
    tensor = _pair_tensor(offset)
    assert tensor[relation_index(relation), 0, 1]
    # The offset is within 53.13 degrees of two axes (the relations' cones overlap).
    assert tensor[:, 0, 1].sum() == 2


@pytest.mark.parametrize("relation", RELATIONS)
def test_distance_threshold(relation: str) -> None:
    axis = np.array(AXIS[relation])
    assert math.sqrt(0.7 * 0.7) == 0.7
    at = tuple(axis * 0.7)
    below = tuple(axis * 0.6999)
    assert not relation_holds(ORIGIN, at, relation)
    assert relation_holds(ORIGIN, below, relation)
    assert not _pair_tensor(at)[relation_index(relation), 0, 1]
    assert _pair_tensor(below)[relation_index(relation), 0, 1]


@pytest.mark.parametrize("relation", RELATIONS)
def test_direction_is_from_i_to_j(relation: str) -> None:
    offset = tuple(np.array(AXIS[relation]) * 0.3)
    assert relation_holds(ORIGIN, offset, relation)
    assert not relation_holds(offset, ORIGIN, relation)  # i is the opposite relation of j
    opposite = {"left": "right", "right": "left", "front": "behind", "behind": "front"}
    assert relation_holds(offset, ORIGIN, opposite[relation])
    tensor = _pair_tensor(offset)
    assert tensor[relation_index(relation), 0, 1]
    assert tensor[relation_index(opposite[relation]), 1, 0]
    assert tensor.sum() == 2


def test_same_object_or_coincident_centres_are_never_related() -> None:
    c = (0.1, 0.2, -0.19)
    for relation in RELATIONS:
        assert not relation_holds(c, c, relation)
    tensor = relation_tensor(np.array([c, c, (0.3, 0.2, -0.19)]))
    assert not tensor[:, [0, 1, 2], [0, 1, 2]].any()
    assert not tensor[:, 0, 1].any() and not tensor[:, 1, 0].any()
    assert tensor[relation_index("right"), 0, 2] and tensor[relation_index("right"), 1, 2]


def test_two_d_means_z_zero_and_z_counts_in_three_d() -> None:
    flat = (0.5, 0.0)
    lifted = (0.5, 0.0, 0.6)  # |d| = sqrt(0.61) > 0.7 although the x-y distance is 0.5
    assert relation_holds((0.0, 0.0), flat, "right")
    assert relation_holds(ORIGIN, (0.5, 0.0, 0.0), "right")
    assert not relation_holds(ORIGIN, lifted, "right")
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.5, 0.5, size=(50, 5, 2))
    xyz = np.concatenate([xy, np.zeros((50, 5, 1))], axis=-1)
    np.testing.assert_array_equal(relation_tensor(xy), relation_tensor(xyz))


def test_threshold_keywords() -> None:
    offset = (0.65, 0.0, 0.0)
    assert relation_holds(ORIGIN, offset, "right")
    assert not relation_holds(ORIGIN, offset, "right", max_distance=0.6)
    assert relation_holds(ORIGIN, (0.3, 0.3, 0.0), "right", min_cosine=0.7)
    assert not relation_holds(ORIGIN, (0.3, 0.3, 0.0), "right", min_cosine=0.71)
    tensor = relation_tensor(np.array([ORIGIN, offset]), max_distance=0.6)
    assert not tensor.any()


@pytest.mark.parametrize("dim", [2, 3])
def test_scalar_equals_tensor_on_random_scenes(dim: int) -> None:
    rng = np.random.default_rng(dim)
    scenes = rng.uniform(-0.45, 0.45, size=(300, 5, dim))
    if dim == 3:
        scenes[..., 2] = rng.normal(-0.191, 0.01, size=(300, 5))
    tensor = relation_tensor(scenes)
    assert tensor.shape == (300, 4, 5, 5) and tensor.dtype == np.bool_
    expected = np.array(
        [
            [
                [[relation_holds(s[i], s[j], r) for j in range(5)] for i in range(5)]
                for r in RELATIONS
            ]
            for s in scenes
        ]
    )
    np.testing.assert_array_equal(tensor, expected)
    assert 0.05 < tensor.mean() < 0.3  # the scenes are not degenerate


def test_scalar_equals_tensor_near_the_thresholds() -> None:
    # Offsets that sit on or straddle both thresholds in every direction, plus random jitter
    # of a few ulps: the two implementations must agree bit for bit.
    rng = np.random.default_rng(0)
    offsets = [*AT_COSINE.values(), *ABOVE_COSINE.values()]
    offsets += [tuple(np.array(a) * d) for a in AXIS.values() for d in (0.7, 0.6999, 0.70001)]
    for offset in offsets:
        for _ in range(20):
            jitter = np.array(offset) * (1 + rng.integers(-4, 5, size=3) * np.finfo(float).eps)
            scene = np.array([ORIGIN, tuple(jitter)])
            tensor = relation_tensor(scene)
            for r, name in enumerate(RELATIONS):
                assert tensor[r, 0, 1] == relation_holds(scene[0], scene[1], name)
                assert tensor[r, 1, 0] == relation_holds(scene[1], scene[0], name)


def test_tensor_shapes_and_errors() -> None:
    assert relation_tensor(np.zeros((5, 2))).shape == (4, 5, 5)
    assert relation_tensor(np.zeros((2, 3, 5, 3))).shape == (2, 3, 4, 5, 5)
    assert relation_tensor(np.zeros((0, 5, 2))).shape == (0, 4, 5, 5)
    with pytest.raises(ValueError, match="shape"):
        relation_tensor(np.zeros((5, 4)))
    with pytest.raises(ValueError, match="shape"):
        relation_tensor(np.zeros(5))
    with pytest.raises(ValueError, match="unknown relation"):
        relation_holds(ORIGIN, ORIGIN, "above")
    with pytest.raises(ValueError, match="coordinates"):
        relation_holds((0.0, 0.0), ORIGIN, "left")


@pytest.mark.parametrize(("min_cosine", "max_distance"), [(-1.5, 0.7), (0.0, np.inf), (0.6, 0.0)])
def test_unusual_thresholds_keep_the_diagonal_false(min_cosine: float, max_distance: float) -> None:
    rng = np.random.default_rng(11)
    scenes = rng.uniform(-0.4, 0.4, size=(40, 5, 3))
    scenes[:, 1] = scenes[:, 0]  # two coincident objects
    tensor = relation_tensor(scenes, min_cosine=min_cosine, max_distance=max_distance)
    kwargs = {"min_cosine": min_cosine, "max_distance": max_distance}
    expected = np.array(
        [
            [
                [[relation_holds(s[i], s[j], r, **kwargs) for j in range(5)] for i in range(5)]
                for r in RELATIONS
            ]
            for s in scenes
        ]
    )
    np.testing.assert_array_equal(tensor, expected)
    assert not tensor[..., [0, 1, 2, 3, 4], [0, 1, 2, 3, 4]].any()
