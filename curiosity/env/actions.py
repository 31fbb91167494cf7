"""Action spaces of the CLEVR-Robot world and how each is executed on the physics.

* ``"perfect"`` (default, the paper's 40 actions): ``a = 8 * object + direction``. The agent is
  teleported 0.15 * d behind the object's centre (d unnormalised, so diagonals are 1.13x longer)
  with zero velocity, then pushes with force d for 40 substeps (0.4 s).
* ``"discrete"`` (the original's 800-way grid): ``a = 100 * direction + 10 * i + j``; the agent
  starts at (-0.7 + 0.14 i, -0.35 + 0.12 j) and pushes with force 1.1 d for 40 substeps.
* ``"continuous"`` (the original's 4-d action): start (0.7 a0, 0.7 a1), force
  1.2 (cos(pi a2), sin(pi a2)), int((a3 + 1) * 60) substeps.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from curiosity.world import NUM_OBJECTS

if TYPE_CHECKING:  # the physics (MuJoCo) only where an action is executed
    from curiosity.env.physics import ClevrPhysics

DIRECTIONS: NDArray[np.float64] = np.array(
    [
        (1.0, 0.0),
        (0.0, 1.0),
        (-1.0, 0.0),
        (0.0, -1.0),
        (0.8, 0.8),
        (-0.8, 0.8),
        (0.8, -0.8),
        (-0.8, -0.8),
    ]
)
"""Push directions in the original's index order: +x, +y, -x, -y, then the four diagonals."""

DIRECTION_NAMES: tuple[str, ...] = (
    "right",
    "front",
    "left",
    "behind",
    "front-right",
    "front-left",
    "behind-right",
    "behind-left",
)

PUSH_SUBSTEPS = 40
PUSH_OFFSET = 0.15
ACTION_TYPES: tuple[str, ...] = ("perfect", "discrete", "continuous")

_GRID_X = -0.7 + 0.14 * np.arange(10)
_GRID_Y = -0.35 + 0.12 * np.arange(10)


def make_action_space(action_type: str) -> spaces.Space:
    """The Gymnasium space of an action type."""
    if action_type == "perfect":
        return spaces.Discrete(NUM_OBJECTS * len(DIRECTIONS))
    if action_type == "discrete":
        return spaces.Discrete(len(DIRECTIONS) * 100)
    if action_type == "continuous":
        return spaces.Box(low=-1.0, high=1.1, shape=(4,), dtype=np.float32)
    raise ValueError(f"unknown action_type {action_type!r}; expected one of {ACTION_TYPES}")


def decode_perfect(action: int) -> tuple[int, int]:
    """Split a perfect action into (object index, direction index)."""
    return divmod(int(action), len(DIRECTIONS))


def execute(physics: ClevrPhysics, action_type: str, action: object) -> None:
    """Run one action on the physics. The action must already be validated."""
    if action_type == "perfect":
        obj, direction = decode_perfect(int(action))  # type: ignore[call-overload]
        d = DIRECTIONS[direction]
        com = physics.object_position(obj)
        physics.teleport_agent(
            (com[0] - PUSH_OFFSET * d[0], com[1] - PUSH_OFFSET * d[1]), forward=False
        )
        physics.apply_force(d, PUSH_SUBSTEPS)
    elif action_type == "discrete":
        direction, rest = divmod(int(action), 100)  # type: ignore[call-overload]
        i, j = divmod(rest, 10)
        physics.teleport_agent((_GRID_X[i], _GRID_Y[j]), forward=False)
        physics.apply_force(1.1 * DIRECTIONS[direction], PUSH_SUBSTEPS)
    elif action_type == "continuous":
        a = np.asarray(action, dtype=np.float64)
        physics.teleport_agent((0.7 * a[0], 0.7 * a[1]), forward=False)
        force = (1.2 * math.cos(math.pi * a[2]), 1.2 * math.sin(math.pi * a[2]))
        physics.apply_force(force, int((a[3] + 1.0) * 60))
    else:  # pragma: no cover - validated at construction
        raise ValueError(f"unknown action_type {action_type!r}")
