"""The Gymnasium / SB3 contract of ClevrRobot-v0: spaces, checkers, seeding, memory."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import curiosity


@pytest.mark.parametrize("obs_type", ["pixels", "state"])
def test_checkers_pass(obs_type: str) -> None:
    env = gym.make(curiosity.ENV_ID, obs_type=obs_type, task="goal", render_mode="rgb_array")
    gym_check_env(env.unwrapped, skip_render_check=False)
    sb3_check_env(env.unwrapped, warn=False)
    env.close()


def test_spaces_and_defaults() -> None:
    env = gym.make(curiosity.ENV_ID)
    assert env.spec is not None and env.spec.max_episode_steps == 100
    assert env.action_space == gym.spaces.Discrete(40)
    assert env.observation_space.shape == (64, 64, 3)
    assert env.observation_space.dtype == np.uint8
    obs, info = env.reset(seed=0)
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8
    assert set(info) >= {"is_success", "object_positions", "goal"}
    assert info["object_positions"].shape == (5, 3)
    env.close()


def test_state_observation_is_object_centres() -> None:
    env = gym.make(curiosity.ENV_ID, obs_type="state")
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == (10,)
    np.testing.assert_allclose(obs, info["object_positions"][:, :2].reshape(-1), atol=1e-6)
    obs, *_, info = env.step(5)
    np.testing.assert_allclose(obs, info["object_positions"][:, :2].reshape(-1), atol=1e-6)
    assert env.observation_space.contains(obs)
    env.close()


def _rollout(env: gym.Env, seed: int, actions: np.ndarray) -> list[tuple]:
    out = []
    obs, info = env.reset(seed=seed)
    out.append((obs.copy(), info["object_positions"].copy(), info["goal"]))
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(int(a))
        out.append((obs.copy(), info["object_positions"].copy(), reward, terminated, truncated))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((obs.copy(), info["object_positions"].copy(), info["goal"]))
    return out


@pytest.mark.parametrize("obs_type", ["pixels", "state"])
def test_same_seed_same_rollout_exactly(obs_type: str) -> None:
    actions = np.random.default_rng(1).integers(0, 40, size=30)
    a = gym.make(curiosity.ENV_ID, obs_type=obs_type, task="goal", max_episode_steps=12)
    b = gym.make(curiosity.ENV_ID, obs_type=obs_type, task="goal", max_episode_steps=12)
    ra, rb = _rollout(a, 7, actions), _rollout(b, 7, actions)
    assert len(ra) == len(rb)
    for xa, xb in zip(ra, rb, strict=True):
        for ya, yb in zip(xa, xb, strict=True):
            np.testing.assert_array_equal(ya, yb)
    rc = _rollout(a, 8, actions)
    assert not np.array_equal(ra[0][1], rc[0][1])
    a.close()
    b.close()


def test_observations_do_not_share_memory() -> None:
    env = gym.make(curiosity.ENV_ID, obs_type="pixels", render_mode="rgb_array")
    obs0, info0 = env.reset(seed=0)
    obs1, *_, info1 = env.step(0)
    frame = env.render()
    assert not np.shares_memory(obs0, obs1)
    assert not np.shares_memory(obs1, frame)
    np.testing.assert_array_equal(obs1, frame)
    assert not np.shares_memory(info0["object_positions"], info1["object_positions"])
    env.close()


@pytest.mark.parametrize("bad", [-1, 40, 3.5, "a", np.array([1, 2])])
def test_invalid_action_raises(bad: object) -> None:
    env = gym.make(curiosity.ENV_ID, obs_type="state", disable_env_checker=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="invalid action"):
        env.step(bad)
    env.close()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"obs_type": "rgb"}, "obs_type"),
        ({"task": "sorting"}, "task"),
        ({"action_type": "joystick"}, "action_type"),
        ({"resolution": 2}, "resolution"),
        ({"render_quality": "ultra"}, "render_quality"),
        ({"render_mode": "depth"}, "render_mode"),
    ],
)
def test_bad_arguments_raise(kwargs: dict, message: str) -> None:
    from curiosity.env import ClevrRobotEnv

    with pytest.raises(ValueError, match=message):
        ClevrRobotEnv(**kwargs)


@pytest.mark.parametrize(
    "action_type, action", [("discrete", 455), ("continuous", [0.1, -0.2, 0.5, 0.0])]
)
def test_other_action_types_step(action_type: str, action: object) -> None:
    env = gym.make(curiosity.ENV_ID, obs_type="state", action_type=action_type)
    obs, _ = env.reset(seed=2)
    action = np.asarray(action, np.float32) if action_type == "continuous" else action
    obs2, *_ = env.step(action)
    assert obs2.shape == obs.shape
    env.close()
