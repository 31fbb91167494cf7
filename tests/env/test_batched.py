"""The batched vec env against N reference envs (DummyVecEnv of Monitor(TimeLimit(ClevrRobotEnv))):
same seeds and actions give the same observations, rewards, dones, infos and frames, bit for bit,
across auto-resets, in-process and in worker processes."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from curiosity.env.pool import WorkerError, WorldPool
from curiosity.training.config import TrainConfig
from curiosity.training.envs import env_kwargs, make_vec_env
from curiosity.training.vec_env import ClevrVecEnv

N = 3


def _pair(workers: int, frames: bool = False, **config: Any) -> tuple[Any, ClevrVecEnv]:
    c = TrainConfig(envs=N, seed=11, vec_env="dummy", **config)
    reference = make_vec_env(c, frame_in_info=frames)
    batched = ClevrVecEnv(
        N, env_kwargs(c, False), c.max_episode_steps, workers=workers, frames=frames
    )
    batched.seed(11)
    return reference, batched


def _assert_same_step(ref: tuple, got: tuple, frames: bool) -> None:
    for k in range(3):  # observations, rewards, dones
        assert np.array_equal(ref[k], got[k])
        assert ref[k].dtype == got[k].dtype
    for r, g, done in zip(ref[3], got[3], ref[2], strict=True):
        assert np.array_equal(r["object_positions"], g["object_positions"])
        assert r["TimeLimit.truncated"] == g["TimeLimit.truncated"]
        if frames:
            assert np.array_equal(r["frame"], g["frame"])
        if done:
            assert np.array_equal(r["terminal_observation"], g["terminal_observation"])
            assert r["is_success"] == g["is_success"]
            assert (r["episode"]["r"], r["episode"]["l"]) == (g["episode"]["r"], g["episode"]["l"])


def _assert_same_reset_infos(reference: Any, batched: ClevrVecEnv, frames: bool) -> None:
    for r, g in zip(reference.reset_infos, batched.reset_infos, strict=True):
        assert np.array_equal(r["object_positions"], g["object_positions"])
        if frames:
            assert np.array_equal(r["frame"], g["frame"])


def _run(reference: Any, batched: ClevrVecEnv, actions: np.ndarray, frames: bool = False) -> int:
    assert np.array_equal(reference.reset(), batched.reset())
    _assert_same_reset_infos(reference, batched, frames)
    episodes = 0
    for a in actions:
        ref, got = reference.step(a), batched.step(a)
        _assert_same_step(ref, got, frames)
        _assert_same_reset_infos(reference, batched, frames)
        episodes += int(ref[2].sum())
    return episodes


@pytest.mark.parametrize("workers", [0, 2])
def test_state_every_action_and_auto_resets(workers: int) -> None:
    """All 40 actions in every env (shifted per env), short episodes so several auto-resets
    happen, on the paper's goal task (terminates on success)."""
    reference, batched = _pair(workers, obs="state", max_episode_steps=6)
    actions = (np.arange(80)[:, None] + 13 * np.arange(N)[None]) % 40
    try:
        assert _run(reference, batched, actions) >= 3 * N
    finally:
        reference.close()
        batched.close()


def test_sampled_goals_ordering_and_none_tasks() -> None:
    rng = np.random.default_rng(3)
    for config in (
        {"task": "goal", "goal": None, "goal_family": "one_hop"},
        {"task": "ordering", "goal": None},
        {"task": "none", "goal": None},
    ):
        reference, batched = _pair(0, obs="state", max_episode_steps=5, **config)
        try:
            _run(reference, batched, rng.integers(0, 40, (30, N)))
            if config["task"] == "goal":
                assert batched.goals() == [e.unwrapped.task.description for e in reference.envs]
        finally:
            reference.close()
            batched.close()


@pytest.mark.parametrize("workers", [0, 2])
def test_pixels_identical_frames(workers: int) -> None:
    reference, batched = _pair(workers, obs="pixels", max_episode_steps=4)
    try:
        _run(reference, batched, np.random.default_rng(0).integers(0, 40, (10, N)))
    finally:
        reference.close()
        batched.close()


def test_frames_for_state_observations() -> None:
    """What a learned answerer reads when the policy observes state: the frame in each info."""
    reference, batched = _pair(1, frames=True, obs="state", max_episode_steps=3)
    try:
        _run(reference, batched, np.random.default_rng(1).integers(0, 40, (7, N)), frames=True)
    finally:
        reference.close()
        batched.close()


def test_state_round_trip_through_json_continues_exactly() -> None:
    """get_state is JSON; a fresh env restored from it continues like the original."""
    c = TrainConfig(envs=N, seed=2, obs="state", task="goal", goal=None, max_episode_steps=5)
    kwargs = env_kwargs(c, False)
    actions = np.random.default_rng(5).integers(0, 40, (24, N))
    first = ClevrVecEnv(N, kwargs, 5, workers=1)
    first.seed(2)
    first.reset()
    for a in actions[:9]:
        first.step(a)
    saved = json.loads(json.dumps(first.get_state()))
    second = ClevrVecEnv(N, kwargs, 5, workers=0)
    second.set_state(saved)
    try:
        for a in actions[9:]:
            ref, got = first.step(a), second.step(a)
            _assert_same_step(ref, got, False)
        assert first.goals() == second.goals()
    finally:
        first.close()
        second.close()


def test_bad_input_is_refused() -> None:
    c = TrainConfig(envs=2, obs="state")
    with pytest.raises(ValueError, match="workers must be between"):
        WorldPool(2, env_kwargs(c, False), 10, workers=2)
    with pytest.raises(ValueError, match="unknown obs_type"):
        WorldPool(2, {**env_kwargs(c, False), "obs_type": "depth"}, 10, workers=0)
    env = ClevrVecEnv(2, env_kwargs(c, False), 10, workers=1)
    env.reset()
    try:
        for bad in ([0, 40], [0, -1], [0.5, 1.0], [1, 2, 3]):
            with pytest.raises(ValueError, match="invalid actions"):
                env.step(np.array(bad))
        env.step(np.array([0, 39]))
        with pytest.raises(ValueError, match="1 worlds, this pool 2"):
            env.set_state({"worlds": env.get_state()["worlds"][:1]})
    finally:
        env.close()
    env.close()
    with pytest.raises(WorkerError, match="closed"):
        env.step(np.array([0, 1]))
    with pytest.raises(ValueError, match="unknown vec env"):
        TrainConfig(vec_env="threads")
