"""The vectorised environment stack of a training run, and its snapshots for exact resumption.

By default (``vec_env="batched"``) the worlds are one
:class:`~curiosity.training.vec_env.ClevrVecEnv`. The reference paths (``dummy``, ``subproc``)
wrap each env as ``Snapshot(Monitor(TimeLimit(ClevrRobotEnv)))`` (Monitor innermost after the
time limit, so ``ep_rew_mean`` is the extrinsic return). Around the vec env:
``AnswerFlipVecEnv`` for the Ask & Explore methods, then ``VecZeroReward`` in pure-exploration
mode; SB3 adds ``VecTransposeImage`` itself for pixel observations.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import OrderEnforcing, TimeLimit
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper

from curiosity.training.config import TrainConfig


class Snapshot(gym.Wrapper):
    """Outermost per-env wrapper of the reference paths that can save and restore everything
    inside it (``Monitor(TimeLimit(OrderEnforcing(ClevrRobotEnv)))``) as JSON-ready values."""

    def _layers(self) -> dict[str, Any]:
        layers: dict[str, Any] = {}
        env: Any = self.env
        while isinstance(env, gym.Wrapper):
            for name, kind in (
                ("monitor", Monitor),
                ("limit", TimeLimit),
                ("order", OrderEnforcing),
            ):
                if isinstance(env, kind):
                    layers[name] = env
            env = env.env
        return layers

    def snapshot(self) -> dict[str, Any]:
        """The state of the env and of its wrappers."""
        layers = self._layers()
        monitor, limit, order = layers["monitor"], layers["limit"], layers.get("order")
        return {
            "env": self.unwrapped.state_dict(),  # type: ignore[attr-defined]
            "elapsed": limit._elapsed_steps,
            "has_reset": None if order is None else bool(order._has_reset),
            "monitor": {key: getattr(monitor, key) for key in MONITOR_STATE},
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`snapshot`."""
        layers = self._layers()
        self.unwrapped.load_state_dict(state["env"])  # type: ignore[attr-defined]
        layers["limit"]._elapsed_steps = state["elapsed"]
        if layers.get("order") is not None and state["has_reset"] is not None:
            layers["order"]._has_reset = bool(state["has_reset"])
        for key in MONITOR_STATE:
            setattr(layers["monitor"], key, state["monitor"][key])


MONITOR_STATE = (
    "rewards",
    "needs_reset",
    "t_start",
    "episode_returns",
    "episode_lengths",
    "episode_times",
    "total_steps",
)
"""The attributes of SB3's ``Monitor`` that a resumed run continues from."""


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
    if config.task == "ordering" and config.rung != "full":
        from curiosity.env.tasks import rung_rule

        kwargs.update(rung_rule(config.rung))
    return kwargs


def _make_env(kwargs: dict[str, Any], max_steps: int) -> Any:
    def thunk() -> gym.Env:
        import curiosity

        env = gym.make(
            curiosity.ENV_ID, max_episode_steps=max_steps, disable_env_checker=True, **kwargs
        )
        return Snapshot(Monitor(env))

    return thunk


def make_vec_env(
    config: TrainConfig, *, frame_in_info: bool = False, seed: int | None = None
) -> VecEnv:
    """``config.envs`` seeded envs (env i gets seed + i at its first reset)."""
    kwargs = env_kwargs(config, frame_in_info)
    venv: VecEnv
    if config.vec_env == "batched":
        from curiosity.training.vec_env import ClevrVecEnv

        venv = ClevrVecEnv(
            config.envs,
            kwargs,
            config.max_episode_steps,
            workers=config.workers,
            frames=frame_in_info,
        )
    else:
        thunks = [_make_env(kwargs, config.max_episode_steps) for _ in range(config.envs)]
        venv = (
            SubprocVecEnv(thunks, start_method="spawn")
            if config.vec_env == "subproc"
            else DummyVecEnv(thunks)
        )
    venv.seed(config.seed if seed is None else seed)
    return venv


def base_vec_env(venv: VecEnv) -> VecEnv:
    """The innermost VecEnv (DummyVecEnv / SubprocVecEnv) under any wrappers."""
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    return venv


def snapshot_envs(venv: VecEnv) -> dict[str, Any]:
    """State of every env (values for :func:`curiosity.io.tree.save_tree`: no pickles); for the
    reference paths also the reset infos the wrappers read."""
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
