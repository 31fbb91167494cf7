"""MuJoCo physics of the CLEVR-Robot world: compiled once, reset by writing state, pushes.

The push mechanics follow the original 'perfect' action exactly: teleport the point mass behind
the object (the state is written through ``mj_resetData`` + qpos/qvel + ``mj_forward``, which is
what dm_control's ``reset_context`` did), then apply a constant force for a number of substeps.
Object velocities carry over between pushes.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from curiosity.env.scene_xml import SceneOptions, scene_xml
from curiosity.world import NUM_OBJECTS, OBJECT_RADIUS, TABLE_HEIGHT

_FREE_QPOS = 7
_FREE_QVEL = 6
_DEFAULT_OPTIONS = SceneOptions()


class ClevrPhysics:
    """The compiled model and its data, with the operations the environment needs.

    Args:
        options: Rendering switches baked into the model (shadows, framebuffer size).
    """

    def __init__(self, options: SceneOptions = _DEFAULT_OPTIONS) -> None:
        self.options = options
        self.model = mujoco.MjModel.from_xml_string(scene_xml(options))
        self.data = mujoco.MjData(self.model)
        self._object_bodies = np.array(
            [self.model.body(f"obj{i}").id for i in range(NUM_OBJECTS)], dtype=np.intp
        )
        self._qpos = np.zeros(self.model.nq)
        self._qvel = np.zeros(self.model.nv)

    def reset(self, positions_xy: NDArray[np.float64]) -> None:
        """Place the objects at rest at the given table positions, agent at the origin.

        Equivalent to the original's rebuild of the XML with these body positions: time 0, all
        velocities 0, identity orientations, bodies at z = table + radius.

        Args:
            positions_xy: (5, 2) object centres in the fixed colour order.
        """
        qpos = self._qpos
        qpos[:] = 0.0
        for i in range(NUM_OBJECTS):
            base = i * _FREE_QPOS
            qpos[base] = positions_xy[i, 0]
            qpos[base + 1] = positions_xy[i, 1]
            qpos[base + 2] = TABLE_HEIGHT + OBJECT_RADIUS
            qpos[base + 3] = 1.0
        self._qvel[:] = 0.0
        self._write_state(qpos, self._qvel)

    def _write_state(
        self, qpos: NDArray[np.float64], qvel: NDArray[np.float64], forward: bool = True
    ) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        if forward:
            mujoco.mj_forward(self.model, self.data)

    def teleport_agent(
        self, xy: NDArray[np.float64] | tuple[float, float], forward: bool = True
    ) -> None:
        """Move the point mass to ``xy`` with zero velocity, leaving the objects as they are.

        Args:
            xy: Where the point mass goes.
            forward: Recompute the derived quantities (positions, contacts) now. A teleport
                followed at once by :meth:`apply_force` skips it: ``mj_step`` recomputes them
                from the same state first and ``apply_force`` ends with ``mj_forward``, so the
                trajectory is the same bit for bit (tested).
        """
        qpos = self._qpos
        qvel = self._qvel
        qpos[:] = self.data.qpos
        qvel[:] = self.data.qvel
        qpos[-2] = xy[0]
        qpos[-1] = xy[1]
        qvel[-2:] = 0.0
        self._write_state(qpos, qvel, forward)

    def apply_force(self, force: NDArray[np.float64] | tuple[float, float], substeps: int) -> None:
        """Drive the agent's motors with ``force`` for ``substeps`` substeps of 0.01 s."""
        self.data.ctrl[0] = force[0]
        self.data.ctrl[1] = force[1]
        if substeps > 0:
            mujoco.mj_step(self.model, self.data, nstep=int(substeps))
        # Positions and centres of mass must be current when read after the step.
        mujoco.mj_forward(self.model, self.data)

    def object_positions(self) -> NDArray[np.float64]:
        """(5, 3) world centres of the objects (subtree centres of mass), a fresh array."""
        return self.data.subtree_com[self._object_bodies].copy()

    def object_position(self, index: int) -> NDArray[np.float64]:
        """World centre of object ``index`` as a (3,) array (a copy)."""
        return self.data.subtree_com[self._object_bodies[index]].copy()

    def agent_position(self) -> NDArray[np.float64]:
        """(2,) xy of the point mass."""
        return self.data.qpos[-2:].copy()

    def object_velocities(self) -> NDArray[np.float64]:
        """(5, 6) free-joint velocities of the objects."""
        return self.data.qvel[: NUM_OBJECTS * _FREE_QVEL].reshape(NUM_OBJECTS, _FREE_QVEL).copy()

    def get_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Copies of (qpos, qvel)."""
        return self.data.qpos.copy(), self.data.qvel.copy()

    def set_state(self, qpos: NDArray[np.float64], qvel: NDArray[np.float64]) -> None:
        """Restore a state captured by :meth:`get_state`."""
        self._write_state(np.asarray(qpos, float), np.asarray(qvel, float))
