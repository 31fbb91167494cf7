"""Where objects start: the original's rejection sampler, confined to the arena, and validation
of user-given placements."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from curiosity.world import ARENA_X, ARENA_Y, NUM_OBJECTS, OBJECT_RADIUS

MIN_SURFACE_GAP = 0.1
"""Minimum gap between two sampled spheres' surfaces (the original's ``min_dist``)."""

MIN_MARGIN = 0.01
"""A sampled |dx| or |dy| to any placed object strictly between 0 and this is rejected
(the original's ``min_margin``)."""

TRIES_PER_OBJECT = 10


def sample_positions(
    rng: np.random.Generator,
    *,
    min_gap: float = MIN_SURFACE_GAP,
    min_margin: float = MIN_MARGIN,
    x_range: tuple[float, float] = ARENA_X,
    y_range: tuple[float, float] = ARENA_Y,
) -> NDArray[np.float64]:
    """Sample five non-overlapping object centres inside the walls.

    The original's procedure (10 tries per object, then start the whole scene again) with its
    distance and margin rules (candidates are drawn in blocks and tested as bit masks, with the
    same draws and the same generator state afterwards as one draw per candidate), but drawing
    x and y from the wall-free area instead of the original's larger box (a project decision:
    the original put a sphere through a wall in 92.5% of resets).

    Args:
        rng: The random generator (the environment's ``np_random``).
        min_gap: Minimum distance between two spheres' surfaces.
        min_margin: The unambiguous-relation margin on |dx| and |dy|.
        x_range: Range of x for a centre.
        y_range: Range of y for a centre.

    Returns:
        (5, 2) centres in the fixed colour order.
    """
    min_centre_dist = min_gap + 2 * OBJECT_RADIUS
    low = np.array([x_range[0], y_range[0]])
    high = np.array([x_range[1], y_range[1]])
    start = rng.bit_generator.state
    candidates = rng.uniform(low, high, size=(_BLOCK, 2))
    compatible = _compatibility(candidates, min_centre_dist, min_margin)
    i = 0
    while True:  # one pass = one attempt at a whole scene
        placed: list[int] = []
        mask = 0  # bit j set: candidate j is placed in this attempt
        for _ in range(NUM_OBJECTS):
            for _ in range(TRIES_PER_OBJECT):
                if i == len(compatible):  # rare: draw more candidates from where the block ended
                    more = rng.uniform(low, high, size=(_BLOCK, 2))
                    candidates = np.concatenate([candidates, more])
                    compatible = _compatibility(candidates, min_centre_dist, min_margin)
                ok = compatible[i] & mask == mask
                i += 1
                if ok:
                    placed.append(i - 1)
                    mask |= 1 << (i - 1)
                    break
            else:
                break  # this object failed ten times: start the scene again
        if len(placed) == NUM_OBJECTS:
            # Leave the generator exactly where one draw per candidate would have left it.
            rng.bit_generator.state = start
            rng.uniform(low, high, size=(i, 2))
            return candidates[placed]


_BLOCK = 96
"""Candidates drawn at once (a reset takes about 75 on average)."""


def _compatibility(
    candidates: NDArray[np.float64], min_centre_dist: float, min_margin: float
) -> list[int]:
    """Row i as a bit mask: bit j set if candidates i and j may both be placed.

    The same floating-point tests as the one-candidate-at-a-time rule: the squared centre
    distance must not be below ``min_centre_dist ** 2``, and neither |dx| nor |dy| may lie strictly
    between 0 and ``min_margin``.
    """
    dx = candidates[:, None, 0] - candidates[None, :, 0]
    dy = candidates[:, None, 1] - candidates[None, :, 1]
    too_close = dx * dx + dy * dy < min_centre_dist * min_centre_dist
    adx, ady = np.abs(dx), np.abs(dy)
    ambiguous = ((adx > 0.0) & (adx < min_margin)) | ((ady > 0.0) & (ady < min_margin))
    rows = np.packbits(~(too_close | ambiguous), axis=1, bitorder="little")
    return [int.from_bytes(row.tobytes(), "little") for row in rows]


def validate_positions(positions: object) -> NDArray[np.float64]:
    """Check user-given object positions and return them as a (5, 2) float array.

    Accepts five [x, y] or [x, y, z] entries (z is ignored: objects are placed on the table).

    Raises:
        ValueError: Wrong shape, non-finite values, a centre outside the arena
            (x in [-0.47, 0.47], y in [-0.17, 0.57]) or two spheres overlapping.
    """
    try:
        array = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"object_positions must be numbers: {error}") from None
    if array.ndim != 2 or array.shape[0] != NUM_OBJECTS or array.shape[1] not in (2, 3):
        raise ValueError(
            f"object_positions must be {NUM_OBJECTS} [x, y] (or [x, y, z]) entries in the order "
            f"red, blue, green, purple, cyan; got shape {array.shape}"
        )
    xy = array[:, :2].copy()
    if not np.all(np.isfinite(xy)):
        raise ValueError("object_positions contains a non-finite value")
    eps = 1e-9
    for i, (x, y) in enumerate(xy):
        if not (
            ARENA_X[0] - eps <= x <= ARENA_X[1] + eps and ARENA_Y[0] - eps <= y <= ARENA_Y[1] + eps
        ):
            raise ValueError(
                f"object {i} at ({x:.3f}, {y:.3f}) is outside the arena: centres must lie in "
                f"x in [{ARENA_X[0]:.2f}, {ARENA_X[1]:.2f}], "
                f"y in [{ARENA_Y[0]:.2f}, {ARENA_Y[1]:.2f}]"
            )
    for i in range(NUM_OBJECTS):
        for j in range(i + 1, NUM_OBJECTS):
            dist = float(np.hypot(*(xy[i] - xy[j])))
            if dist < 2 * OBJECT_RADIUS - eps:
                raise ValueError(
                    f"objects {i} and {j} overlap: their centres are {dist:.3f} apart, "
                    f"less than one diameter ({2 * OBJECT_RADIUS:.2f})"
                )
    return xy
