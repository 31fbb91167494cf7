"""The vectorised environment stack of a training run, and its snapshots for exact resumption.

By default (``vec_env="batched"``) the worlds are one
:class:`~curiosity.training.vec_env.ClevrVecEnv`. The reference paths (``dummy``, ``subproc``)
wrap each env as ``Snapshot(Monitor(TimeLimit(ClevrRobotEnv)))`` (Monitor innermost after the
time limit, so ``ep_rew_mean`` is the extrinsic return). Around the vec env: ``AnswerFlipVecEnv`` for
the Ask & Explore methods, then ``VecZeroReward`` in pure-exploration mode; SB3 adds
``VecTransposeImage`` itself for pixel observations.
"""

from __future__ import annotations

import pickle
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper

from curiosity.training.config import TrainConfig


class Snapshot(gym.Wrapper):
    """Outermost per-env wrapper that can pickle and restore everything inside it."""

    def snapshot(self) -> bytes:
        """The wrapped env (with its wrappers' state) as bytes."""
        return pickle.dumps(self.env)

    def restore(self, blob: bytes) -> None:
        """Replace the wrapped env by a snapshot."""
        self.env = pickle.loads(blob)


class VecZeroReward(VecEnvWrapper):
    """Hide the extrinsic reward from the learner (pure exploration); Monitor still logs it."""

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, np.zeros_like(rewards), dones, infos


def env_kwargs(config: TrainConfig, frame_in_info: bool) -> dict[str, Any]:
    """Constructor arguments of each ClevrRobotEnv."""
    kwargs: dict[str, Any] = {
        "obs_type": config.obs,
        "resolution": config.resolution,
        "multisamples": config.multisamples,
        "task": config.task,
        "frame_in_info": frame_in_info,
    }
    if config.task == "goal":
        if config.goal is not None:
            kwargs["goal"] = config.goal
        else:
            kwargs["goal_family"] = config.goal_family
    return kwargs


def _make_env(kwargs: dict[str, Any], max_steps: int) -> Any:
    def thunk() -> gym.Env:
        import curiosity

        env = gym.make(curiosity.ENV_ID, max_episode_steps=max_steps, disable_env_checker=True,
                       **kwargs)  # fmt: skip
        return Snapshot(Monitor(env))

    return thunk


def make_vec_env(config: TrainConfig, *, frame_in_info: bool = False, seed: int | None = None) -> VecEnv:
    """``config.envs`` seeded envs (env i gets seed + i at its first reset)."""
    kwargs = env_kwargs(config, frame_in_info)
    venv: VecEnv
    if config.vec_env == "batched":
        from curiosity.training.vec_env import ClevrVecEnv

        venv = ClevrVecEnv(config.envs, {**kwargs, "frame_in_info": False},
                           config.max_episode_steps, workers=config.workers,
                           frames=frame_in_info)  # fmt: skip
    else:
        thunks = [_make_env(kwargs, config.max_episode_steps) for _ in range(config.envs)]
        venv = (
            SubprocVecEnv(thunks, start_method="spawn") if config.vec_env == "subproc"
            else DummyVecEnv(thunks)
        )  # fmt: skip
    venv.seed(config.seed if seed is None else seed)
    return venv


def base_vec_env(venv: VecEnv) -> VecEnv:
    """The innermost VecEnv (DummyVecEnv / SubprocVecEnv) under any wrappers."""
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    return venv


def snapshot_envs(venv: VecEnv) -> dict[str, Any]:
    """State of every env: JSON-ready for the batched vec env; for the reference paths pickled
    envs plus the reset infos the wrappers read."""
    from curiosity.training.vec_env import ClevrVecEnv

    base = base_vec_env(venv)
    if isinstance(base, ClevrVecEnv):
        return {"batched": base.get_state()}
    return {"envs": base.env_method("snapshot"), "reset_infos": list(base.reset_infos)}


def restore_envs(venv: VecEnv, state: dict[str, Any]) -> None:
    """Inverse of :func:`snapshot_envs`.

    Raises:
        ValueError: If the snapshot was made with another vec env or number of envs.
    """
    from curiosity.training.vec_env import ClevrVecEnv

    base = base_vec_env(venv)
    if isinstance(base, ClevrVecEnv) != ("batched" in state):
        raise ValueError("the checkpoint was written with another --vec-env than the run's")
    if isinstance(base, ClevrVecEnv):
        base.set_state(state["batched"])
        return
    if len(state["envs"]) != base.num_envs:
        raise ValueError(f"the snapshot has {len(state['envs'])} envs, the run {base.num_envs}")
    for i, blob in enumerate(state["envs"]):
        base.env_method("restore", blob, indices=[i])
    base.reset_infos = list(state["reset_infos"])
