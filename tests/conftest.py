"""Shared fixtures. Rendering is real (EGL); MUJOCO_GL is set before mujoco is imported."""

from __future__ import annotations

import os
import signal

os.environ.setdefault("MUJOCO_GL", "egl")

# A shell without job control starts background commands (`make test &`, nohup) with SIGINT
# ignored, and an ignored signal stays ignored across exec: the `ane` processes the interrupt
# tests start would then never see their SIGINT (Python installs its KeyboardInterrupt handler
# only where SIGINT is at its default). A handler set here is reset to the default in every child.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

# A scene with every sphere far from the others (pairwise centre distance >= 0.5).
SPREAD_POSITIONS = np.array(
    [[-0.35, -0.05], [0.35, -0.05], [0.0, 0.2], [-0.35, 0.47], [0.35, 0.47]]
)


@pytest.fixture
def spread_positions() -> np.ndarray:
    return SPREAD_POSITIONS.copy()
