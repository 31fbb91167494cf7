"""``ClevrVecEnv``: the batched CLEVR-Robot world as a stable-baselines3 ``VecEnv``.

It replaces ``DummyVecEnv([Monitor(TimeLimit(ClevrRobotEnv))] * N)`` (the reference path,
``--vec-env dummy``) with a :class:`~curiosity.env.pool.WorldPool`: the worlds step in worker
processes (one per core) and the results arrive in shared arrays. The SB3 step contract is the
reference's, key for key where training reads it:

* ``dones = terminated | truncated``; ``infos[i]["TimeLimit.truncated"]`` is ``truncated and not
  terminated``; a done world's info has ``terminal_observation``, ``is_success`` and Monitor's
  ``episode`` (``r``, ``l``, ``t``), and the world is reset at once (``reset_infos[i]`` describes
  its new start);
* every info has ``object_positions`` (after the step, before any reset) and, with frames on,
  ``frame``; there is no per-world ``agent_position`` or ``goal`` (``goals()`` gives the goals).

Observations, rewards, dones and terminal observations equal the reference's bit for bit for the
same seeds and actions (tested), so training on either gives the same run.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvObs, VecEnvStepReturn

from curiosity.env.pool import WorldPool
from curiosity.timing import timed


class ClevrVecEnv(VecEnv):
    """``n_envs`` CLEVR-Robot worlds stepped by ``workers`` processes.

    Args:
        n_envs: Number of worlds.
        env_kwargs: Constructor arguments of ``ClevrRobotEnv`` (one set for all).
        max_episode_steps: The time limit.
        workers: Worker processes (None: one per core; 0: in this process).
        frames: Put each world's frame in its info (a learned answerer on state observations).
    """

    def __init__(
        self,
        n_envs: int,
        env_kwargs: dict[str, Any],
        max_episode_steps: int,
        *,
        workers: int | None = None,
        frames: bool = False,
    ) -> None:
        state = env_kwargs.get("obs_type", "pixels") == "state"  # pixel observations are frames
        self.pool = WorldPool(
            n_envs, env_kwargs, max_episode_steps, workers=workers, frames=frames and state
        )
        self.render_mode = None
        super().__init__(n_envs, self.pool.observation_space, self.pool.action_space)
        self._actions: NDArray[Any] | None = None
        self._frames = self.pool.out.frames is not None
        self._t_start = time.time()

    # -- the VecEnv API ---------------------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        self.pool.reset(self._seeds)
        self._reset_seeds()
        self._reset_options()
        out = self.pool.out
        self.reset_infos = [self._start_info(i) for i in range(self.num_envs)]
        return out.obs.copy()

    def step_async(self, actions: NDArray[Any]) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        with timed("env"):
            self.pool.step(self._actions)
        self._actions = None
        out = self.pool.out
        terminated, truncated = out.terminated, out.truncated
        dones = terminated | truncated
        infos: list[dict[str, Any]] = []
        positions = out.positions.copy()
        frames = out.frames.copy() if self._frames and out.frames is not None else None
        for e in range(self.num_envs):
            info: dict[str, Any] = {
                "TimeLimit.truncated": bool(truncated[e]),
                "object_positions": positions[e],
            }
            if frames is not None:
                info["frame"] = frames[e]
            infos.append(info)
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = out.terminal_obs[i].copy()
            infos[i]["is_success"] = bool(terminated[i])
            infos[i]["episode"] = {
                "r": round(float(out.episode_return[i]), 6),
                "l": int(out.episode_length[i]),
                "t": round(time.time() - self._t_start, 6),
            }
            self.reset_infos[i] = self._start_info(int(i))
        return out.obs.copy(), out.rewards.copy(), dones, infos

    def _start_info(self, i: int) -> dict[str, Any]:
        out = self.pool.out
        info: dict[str, Any] = {
            "object_positions": out.start_positions[i].copy(),
            "is_success": False,
        }
        if self._frames and out.start_frames is not None:
            info["frame"] = out.start_frames[i].copy()
        return info

    def close(self) -> None:
        self.pool.close()

    def get_state(self) -> dict[str, Any]:
        """Every world's state and the reset infos, JSON-ready (for exact resumption)."""
        return {"worlds": self.pool.get_state()}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state`'s output."""
        self.pool.set_state(state["worlds"])
        self.reset_infos = [self._start_info(i) for i in range(self.num_envs)]

    def goals(self) -> list[str]:
        """Each world's current goal text."""
        return self.pool.goals()

    # -- the parts of the VecEnv API that address single envs -------------------------------------

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        if attr_name == "render_mode":
            # SB3 annotates _get_indices as Iterable[int]: a range, a list or the indices given
            return [None] * len(cast("Sequence[int]", self._get_indices(indices)))
        raise AttributeError(f"ClevrVecEnv has no per-world attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise AttributeError(f"ClevrVecEnv cannot set per-world attribute {attr_name!r}")

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        raise AttributeError(f"ClevrVecEnv has no per-world method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        # SB3 annotates _get_indices as Iterable[int]: a range, a list or the indices given
        return [False] * len(cast("Sequence[int]", self._get_indices(indices)))
