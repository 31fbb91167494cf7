"""Shared fixtures. Rendering is real (EGL); MUJOCO_GL is set before mujoco is imported."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

# A scene with every sphere far from the others (pairwise centre distance >= 0.5).
SPREAD_POSITIONS = np.array(
    [[-0.35, -0.05], [0.35, -0.05], [0.0, 0.2], [-0.35, 0.47], [0.35, 0.47]]
)


@pytest.fixture
def spread_positions() -> np.ndarray:
    return SPREAD_POSITIONS.copy()
