"""The spheres' geometry metrics (x-span, mean pair distance, the rule's ordered pairs)."""

from __future__ import annotations

import numpy as np
import pytest

from curiosity.env.geometry import GEOMETRY_FIELDS, scene_geometry
from curiosity.env.tasks import LADDER, OrderingTask
from curiosity.world import OBJECT_COLORS, ORDERING


def _row(order: tuple[str, ...], gap: float) -> np.ndarray:
    """Centres on the x axis, ``gap`` apart, the colours of ``order`` from left to right."""
    positions = np.zeros((5, 2))
    for k, colour in enumerate(order):
        positions[OBJECT_COLORS.index(colour)] = [-2 * gap + gap * k, 0.0]
    return positions


def test_a_solved_row_and_its_mirror() -> None:
    solved = _row(ORDERING, 0.4)
    mirrored = _row(ORDERING[::-1], 0.4)
    assert OrderingTask().solved(solved)
    got, back = scene_geometry([solved]), scene_geometry([mirrored])
    assert got["ordered_pairs"] == 4.0 and back["ordered_pairs"] == 0.0
    assert got["x_span"] == pytest.approx(1.6) and back["x_span"] == pytest.approx(1.6)
    # pair distances of five points 0.4 apart on a line: 4 x 0.4, 3 x 0.8, 2 x 1.2, 1 x 1.6
    assert got["pair_distance"] == pytest.approx((4 * 0.4 + 3 * 0.8 + 2 * 1.2 + 1.6) / 10)


def test_too_far_apart_holds_no_pair_and_rungs_widen_the_direction() -> None:
    assert scene_geometry([_row(ORDERING, 0.75)])["ordered_pairs"] == 0.0  # beyond 0.7
    tilted = _row(ORDERING, 0.3)
    tilted[OBJECT_COLORS.index(ORDERING[1]), 1] = 0.45  # purple 56 degrees off the row
    assert scene_geometry([tilted])["ordered_pairs"] == 2.0  # cyan->purple, purple->green fail
    loose = LADDER["r3"].min_cosine
    assert scene_geometry([tilted], loose)["ordered_pairs"] == 4.0
    task = OrderingTask(min_cosine=loose)
    assert task.pairs_holding(tilted[None])[0] == 4


def test_means_over_every_leading_axis_and_agrees_with_the_task() -> None:
    rng = np.random.default_rng(0)
    positions = rng.uniform(-1.5, 1.5, size=(7, 3, 5, 3))
    got = scene_geometry(positions)
    flat = positions.reshape(-1, 5, 3)
    assert got["ordered_pairs"] == pytest.approx(OrderingTask().pairs_holding(flat).mean())
    assert got["x_span"] == pytest.approx(np.ptp(flat[:, :, 0], axis=1).mean())
    assert set(got) == set(GEOMETRY_FIELDS)
    assert all(np.isnan(v) for v in scene_geometry(np.zeros((0, 5, 2))).values())


@pytest.mark.parametrize("shape", [(5,), (4, 2), (5, 4), (2, 6, 2)])
def test_wrong_shapes_are_refused(shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match="shape"):
        scene_geometry(np.zeros(shape))
