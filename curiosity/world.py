"""The facts of the CLEVR-Robot world, in one place: objects, colours, sizes, heights, arena and
the spatial relation's thresholds.

Pure constants (no numpy, no MuJoCo), imported by the scene, the physics, placement, the
question language, the tasks, the rewards, the VQA code and the benchmarks, so each fact is
written once. The values are the original environment's (docs/environment.md).
"""

from __future__ import annotations

OBJECT_COLORS: tuple[str, ...] = ("red", "blue", "green", "purple", "cyan")
"""Colour of ``obj0..obj4``; the fixed object order of the whole project."""

NUM_OBJECTS = len(OBJECT_COLORS)
"""Objects in the world (5)."""

OBJECT_SHAPE = "sphere"
OBJECT_SIZE = "large"
OBJECT_MATERIAL = "rubber"
"""Every object is a large rubber sphere."""

OBJECT_RADIUS = 0.13
"""Radius of a "large" sphere."""

TABLE_HEIGHT = -0.325
"""z of the table plane; sphere bodies are placed at ``TABLE_HEIGHT + radius`` at reset."""

OBJECT_Z = TABLE_HEIGHT + OBJECT_RADIUS
"""z of an object centre at rest on the table (-0.195)."""

AGENT_HEIGHT = -0.2
"""z of the point-mass agent (it has no z joint)."""

WALL_X = 0.6
WALL_Y_NEAR = -0.3
WALL_Y_FAR = 0.7
"""The invisible walls: x = +-0.6, y = -0.3 (near the camera) and y = +0.7."""

ARENA_X = (-WALL_X + OBJECT_RADIUS, WALL_X - OBJECT_RADIUS)
"""Range of x for an object centre that touches no wall: [-0.47, 0.47]."""

ARENA_Y = (WALL_Y_NEAR + OBJECT_RADIUS, WALL_Y_FAR - OBJECT_RADIUS)
"""Range of y for an object centre that touches no wall: [-0.17, 0.57]."""

RELATION_MIN_COSINE = 0.6
"""'j is R of i': the cosine between c_j - c_i and R's direction is strictly above this (about
53.13 degrees)."""

RELATION_MAX_DISTANCE = 0.7
"""'j is R of i': the centre distance is strictly below this."""

ORDERING: tuple[str, ...] = ("cyan", "purple", "green", "blue", "red")
"""The ordering task's colour order, left to right (the paper's)."""

EPISODE_STEPS = 100
"""The time limit of an episode, in steps (the paper's; ``ClevrRobot-v0`` is registered with it,
and ``ane train`` and ``ane reference`` use it unless told otherwise)."""
