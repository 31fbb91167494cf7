"""The block sampler of start positions against the one-candidate-at-a-time rule it replaces."""

from __future__ import annotations

import numpy as np
import pytest

from curiosity.env.placement import (
    MIN_MARGIN,
    MIN_SURFACE_GAP,
    TRIES_PER_OBJECT,
    sample_positions,
)
from curiosity.world import ARENA_X, ARENA_Y, OBJECT_RADIUS


def _reference(
    rng: np.random.Generator,
    min_gap: float = MIN_SURFACE_GAP,
    x_range: tuple[float, float] = ARENA_X,
) -> np.ndarray:
    """The original's sampler, literally: one candidate per draw, tested against each placed."""
    min_centre_dist = min_gap + 2 * OBJECT_RADIUS
    low = np.array([x_range[0], ARENA_Y[0]])
    high = np.array([x_range[1], ARENA_Y[1]])
    while True:
        placed: list[np.ndarray] = []
        for _ in range(5):
            for _ in range(TRIES_PER_OBJECT):
                c = rng.uniform(low, high)
                if all(
                    (c[0] - o[0]) ** 2 + (c[1] - o[1]) ** 2 >= min_centre_dist**2
                    and not 0.0 < abs(c[0] - o[0]) < MIN_MARGIN
                    and not 0.0 < abs(c[1] - o[1]) < MIN_MARGIN
                    for o in placed
                ):
                    placed.append(c)
                    break
            else:
                break
        if len(placed) == 5:
            return np.stack(placed)


@pytest.mark.parametrize("seed", range(40))
def test_same_positions_and_same_generator_state(seed: int) -> None:
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    for _ in range(5):  # consecutive resets from one generator
        assert np.array_equal(sample_positions(a), _reference(b))
        assert a.bit_generator.state == b.bit_generator.state


def test_long_searches_draw_more_blocks() -> None:
    """Wider gaps need hundreds of candidates: the sampler extends its block exactly."""
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(3):
        got = sample_positions(a, min_gap=0.15)
        assert np.array_equal(got, _reference(b, min_gap=0.15))
        assert a.bit_generator.state == b.bit_generator.state
