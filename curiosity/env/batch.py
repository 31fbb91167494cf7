"""Many CLEVR-Robot worlds stepped together in one process, without a wrapper per world.

:class:`WorldBatch` holds ``K`` worlds and does, for all of them at once, what ``K`` copies of
``TimeLimit(ClevrRobotEnv)`` under a ``Monitor`` do one by one: pushes, the time limit, task
reward and success (one relation computation for all worlds), auto-reset to a fresh unsolved
start state, observations, frames and episode statistics. Each world's physics, random generator
and task are those of a :class:`~curiosity.env.clevr_env.ClevrRobotEnv`, driven through the same
code, so a batch world seeded with ``s`` follows exactly the trajectory of
``gym.make("ClevrRobot-v0").reset(seed=s)`` under the same actions, frames included (tested).

Results are written into caller-given arrays (:class:`StepArrays`), which may live in shared
memory: the vector env of training (:mod:`curiosity.training.vec_env`) runs one batch per worker
process. One renderer (one GL context) serves all worlds of a batch; it is created lazily, in the
process that renders.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from curiosity.env import actions
from curiosity.env.clevr_env import ClevrRobotEnv
from curiosity.env.render import SceneRenderer
from curiosity.env.tasks import TaskBatch
from curiosity.world import NUM_OBJECTS


@dataclass
class StepArrays:
    """What a step (or reset) of ``K`` worlds produces, one row per world.

    Attributes:
        actions: (K,) or (K, 4) the actions to run (input).
        obs: Observations after the step; for a world whose episode ended, the first
            observation of its next episode.
        rewards: (K,) extrinsic rewards.
        terminated: (K,) the task was solved.
        truncated: (K,) the time limit was reached (and the task was not solved).
        positions: (K, 5, 3) object centres after the step (before any reset).
        start_positions: (K, 5, 3) object centres now (after the resets).
        terminal_obs: Observations after the step, before any reset.
        episode_return: (K,) return of the episode that ended at this step.
        episode_length: (K,) length of the episode that ended at this step.
        frames: (K, H, W, 3) frames after the step (before any reset), or None.
        start_frames: (K, H, W, 3) frames now (after the resets), or None.
    """

    actions: NDArray[Any]
    obs: NDArray[Any]
    rewards: NDArray[np.float32]
    terminated: NDArray[np.bool_]
    truncated: NDArray[np.bool_]
    positions: NDArray[np.float64]
    start_positions: NDArray[np.float64]
    terminal_obs: NDArray[Any]
    episode_return: NDArray[np.float64]
    episode_length: NDArray[np.int64]
    frames: NDArray[np.uint8] | None = None
    start_frames: NDArray[np.uint8] | None = None

    @classmethod
    def allocate(
        cls,
        n: int,
        observation_space: spaces.Box,
        action_space: spaces.Space,
        resolution: int | None,
        allocator: Any = np.zeros,
    ) -> StepArrays:
        """Arrays for ``n`` worlds (``allocator(shape, dtype)``, e.g. a shared-memory one);
        frames only when ``resolution`` is given."""
        obs_shape = (n, *observation_space.shape)
        frame_shape = None if resolution is None else (n, resolution, resolution, 3)
        shapes: dict[str, tuple[tuple[int, ...], Any] | None] = {
            "actions": ((n, *(action_space.shape or ())), action_space.dtype),
            "obs": (obs_shape, observation_space.dtype),
            "rewards": ((n,), np.float32),
            "terminated": ((n,), np.bool_),
            "truncated": ((n,), np.bool_),
            "positions": ((n, NUM_OBJECTS, 3), np.float64),
            "start_positions": ((n, NUM_OBJECTS, 3), np.float64),
            "terminal_obs": (obs_shape, observation_space.dtype),
            "episode_return": ((n,), np.float64),
            "episode_length": ((n,), np.int64),
            "frames": None if frame_shape is None else (frame_shape, np.uint8),
            "start_frames": None if frame_shape is None else (frame_shape, np.uint8),
        }
        arrays: dict[str, Any] = {
            k: None if v is None else allocator(*v) for k, v in shapes.items()
        }
        return cls(**arrays)

    def rows(self, start: int, stop: int) -> StepArrays:
        """Views of rows ``start:stop`` (a worker's share)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        views: dict[str, Any] = {k: None if v is None else v[start:stop] for k, v in values.items()}
        return StepArrays(**views)


def check_actions(action_space: spaces.Space, actions: NDArray[Any], n: int) -> NDArray[Any]:
    """``actions`` as an array of ``n`` valid actions of ``action_space``.

    Raises:
        ValueError: Wrong number or shape, or an action outside the space.
    """
    array = np.asarray(actions)
    if isinstance(action_space, spaces.Discrete):
        valid = (
            array.shape == (n,)
            and np.issubdtype(array.dtype, np.integer)
            and bool(
                np.all(
                    (array >= action_space.start) & (array < action_space.start + action_space.n)
                )
            )
        )
    else:
        assert action_space.shape is not None  # a Box
        valid = array.shape == (n, *action_space.shape) and all(
            action_space.contains(np.asarray(a, action_space.dtype)) for a in array
        )
    if not valid:
        raise ValueError(f"invalid actions {array.tolist()!r} for {n} worlds of {action_space}")
    return array


class WorldBatch:
    """``K`` worlds of ``ClevrRobot-v0`` under a time limit, stepped together.

    Args:
        n: Number of worlds.
        env_kwargs: Constructor arguments of :class:`ClevrRobotEnv` (one set for all worlds).
        max_episode_steps: The time limit.
        out: Where results go (see :class:`StepArrays`); must have frames if ``frames``.
        frames: Also render frames for state observations (pixel observations are frames).
    """

    def __init__(
        self,
        n: int,
        env_kwargs: dict[str, Any],
        max_episode_steps: int,
        out: StepArrays,
        frames: bool = False,
    ) -> None:
        if n < 1:
            raise ValueError(f"a world batch needs at least one world, got {n}")
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be positive, got {max_episode_steps}")
        kwargs = {**env_kwargs, "frame_in_info": False, "render_mode": None}
        self.envs = [ClevrRobotEnv(**kwargs) for _ in range(n)]
        first = self.envs[0]
        self.n = n
        self.max_episode_steps = int(max_episode_steps)
        self.pixels = first.obs_type == "pixels"
        self.wants_frames = bool(frames) and not self.pixels
        if self.wants_frames and (out.frames is None or out.start_frames is None):
            raise ValueError("frames=True needs StepArrays with frames")
        self.out = out
        self.tasks = TaskBatch([env.task for env in self.envs])
        self.renderer = SceneRenderer(
            first.physics.model,
            first.resolution,
            first._init_kwargs["render_quality"],
            top_down=first._init_kwargs["top_down"],
        )
        self.elapsed = np.zeros(n, np.int64)
        self.returns = np.zeros(n, np.float64)

    # -- episodes ---------------------------------------------------------------------------------

    def reset(self, seeds: list[int | None] | None = None) -> None:
        """Start a new episode in every world; ``seeds[k]`` (not None) reseeds world ``k`` as
        ``reset(seed=...)`` does. Fills ``obs``, ``start_positions`` (and ``start_frames``)."""
        seeds = seeds if seeds is not None else [None] * self.n
        for k, env in enumerate(self.envs):
            if seeds[k] is not None:  # what the env's own reset(seed=...) does first
                gym.Env.reset(env, seed=int(seeds[k]))  # type: ignore[arg-type]
            self._start(k)
        self._observe(
            np.arange(self.n), self.out.obs, self.out.start_positions, self.out.start_frames
        )

    def _start(self, k: int) -> None:
        self.envs[k].sample_start()  # an unseeded world's np_random draws fresh entropy
        self.elapsed[k] = 0
        self.returns[k] = 0.0

    def step(self) -> None:
        """Run ``out.actions`` (valid: see :func:`check_actions`) in every world and fill the
        other arrays of ``out``."""
        out = self.out
        acts = out.actions
        kind = self.envs[0].action_type
        for env, action in zip(self.envs, acts, strict=True):
            actions.execute(env.physics, kind, action)
        everyone = np.arange(self.n)
        self._observe(everyone, out.terminal_obs, out.positions, out.frames)
        rewards, success = self.tasks.evaluate(out.positions)
        self.elapsed += 1
        self.returns += rewards
        out.rewards[:] = rewards
        out.terminated[:] = success
        out.truncated[:] = (self.elapsed >= self.max_episode_steps) & ~success
        done = np.flatnonzero(success | out.truncated)
        out.episode_return[done] = self.returns[done]
        out.episode_length[done] = self.elapsed[done]
        out.obs[:] = out.terminal_obs
        out.start_positions[:] = out.positions
        if out.start_frames is not None and out.frames is not None:
            out.start_frames[:] = out.frames
        for k in done:
            self._start(int(k))
        if done.size:
            self._observe(done, out.obs, out.start_positions, out.start_frames)

    # -- observations -----------------------------------------------------------------------------

    def _observe(
        self,
        worlds: NDArray[np.intp],
        obs: NDArray[Any],
        positions: NDArray[np.float64],
        frames: NDArray[np.uint8] | None,
    ) -> None:
        for k in worlds:
            env = self.envs[k]
            positions[k] = env.physics.object_positions()
            env._positions = positions[k].copy()
            env._frame = None
        if self.pixels:
            for k in worlds:
                self.renderer.render(self.envs[k].physics.data, out=obs[k])
            if frames is not None:
                frames[worlds] = obs[worlds]
        else:
            obs[worlds] = positions[worlds, :, :2].reshape(len(worlds), -1)
            if self.wants_frames and frames is not None:
                for k in worlds:
                    self.renderer.render(self.envs[k].physics.data, out=frames[k])

    # -- state ------------------------------------------------------------------------------------

    def goals(self) -> list[str]:
        """Each world's goal text ("" when its task has none)."""
        return [env.task.description for env in self.envs]

    def get_state(self) -> list[dict[str, Any]]:
        """Per world, everything needed to continue exactly, as JSON-ready values."""
        return [
            {**env.state_dict(), "elapsed": int(self.elapsed[k]), "return": float(self.returns[k])}
            for k, env in enumerate(self.envs)
        ]

    def set_state(self, states: list[dict[str, Any]]) -> None:
        """Restore :meth:`get_state`'s output (refills ``start_positions`` and ``obs``).

        Raises:
            ValueError: If the number of worlds or a state does not fit.
        """
        if len(states) != self.n:
            raise ValueError(f"the saved state has {len(states)} worlds, this batch {self.n}")
        for k, (env, state) in enumerate(zip(self.envs, states, strict=True)):
            try:
                env.load_state_dict(state)
                self.elapsed[k] = int(state["elapsed"])
                self.returns[k] = float(state["return"])
            except (KeyError, TypeError, ValueError) as error:
                raise ValueError(f"world {k}: {error}") from None
        self._observe(
            np.arange(self.n), self.out.obs, self.out.start_positions, self.out.start_frames
        )

    def close(self) -> None:
        """Release the GL context."""
        self.renderer.close()
