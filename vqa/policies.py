"""Behaviour policies that drive the environment while a dataset is recorded.

The learned answerer must see the states an exploring agent reaches: objects pushed around,
clustered together and against the walls. ``random`` pushes uniformly; ``cluster`` pushes a
random object towards another one (the push direction closest to the line between them);
``wall`` pushes a random object towards its nearest wall; ``mixed`` (default) picks one of those
per push with probabilities 0.5 / 0.35 / 0.15.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from curiosity.env.actions import DIRECTIONS
from curiosity.world import NUM_OBJECTS, WALL_X, WALL_Y_FAR, WALL_Y_NEAR

Policy = Callable[[NDArray[np.float64], np.random.Generator], int]
_UNIT = DIRECTIONS / np.linalg.norm(DIRECTIONS, axis=1, keepdims=True)


def _closest_direction(vector: NDArray[np.float64]) -> int:
    return int(np.argmax(_UNIT @ vector))


def random_push(positions: NDArray[np.float64], rng: np.random.Generator) -> int:
    """A uniformly random one of the 40 pushes."""
    return int(rng.integers(NUM_OBJECTS * len(DIRECTIONS)))


def cluster_push(positions: NDArray[np.float64], rng: np.random.Generator) -> int:
    """Push a random object towards another random object."""
    obj, other = rng.choice(NUM_OBJECTS, size=2, replace=False)
    direction = _closest_direction(positions[other, :2] - positions[obj, :2])
    return int(obj) * len(DIRECTIONS) + direction


def wall_push(positions: NDArray[np.float64], rng: np.random.Generator) -> int:
    """Push a random object towards its nearest wall."""
    obj = int(rng.integers(NUM_OBJECTS))
    x, y = positions[obj, :2]
    gaps = {0: WALL_X - x, 1: WALL_Y_FAR - y, 2: x + WALL_X, 3: y - WALL_Y_NEAR}
    return obj * len(DIRECTIONS) + min(gaps, key=gaps.__getitem__)


_MIX = ((random_push, 0.5), (cluster_push, 0.35), (wall_push, 0.15))


def mixed_push(positions: NDArray[np.float64], rng: np.random.Generator) -> int:
    """One of random / cluster / wall pushes, with probabilities 0.5 / 0.35 / 0.15."""
    pick = rng.choice(len(_MIX), p=[p for _, p in _MIX])
    return _MIX[int(pick)][0](positions, rng)


POLICIES: dict[str, Policy] = {
    "random": random_push,
    "cluster": cluster_push,
    "wall": wall_push,
    "mixed": mixed_push,
}


def get_policy(name: str) -> Policy:
    """The policy called ``name``."""
    try:
        return POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown policy {name!r}; expected one of {tuple(POLICIES)}") from None
