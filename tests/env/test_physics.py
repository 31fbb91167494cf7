"""Push semantics and reset placement, against the original's measured numbers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import curiosity
from curiosity.env.actions import DIRECTIONS
from curiosity.world import ARENA_X, ARENA_Y

# Four spheres near the corners, green alone in the middle: every push of green is isolated.
CORNERS = np.array([[-0.45, -0.15], [0.45, -0.15], [0.0, 0.2], [-0.45, 0.55], [0.45, 0.55]])


def _env() -> gym.Env:
    return gym.make(curiosity.ENV_ID, obs_type="state", disable_env_checker=True)


@pytest.mark.parametrize("direction", range(8))
def test_isolated_push_moves_one_sphere(direction: int) -> None:
    env = _env()
    _, info = env.reset(options={"object_positions": CORNERS})
    before = info["object_positions"]
    obj = 2  # green, alone in the middle
    _, _, _, _, info = env.step(8 * obj + direction)
    moved = info["object_positions"] - before
    d = DIRECTIONS[direction]
    along = moved[obj, :2] @ (d / np.linalg.norm(d))
    across = abs(moved[obj, 0] * d[1] - moved[obj, 1] * d[0]) / np.linalg.norm(d)
    if direction < 4:
        assert along == pytest.approx(0.2467, abs=0.004)  # original: 0.2467 on the first push
    else:
        assert abs(moved[obj, 0]) == pytest.approx(0.1961, abs=0.004)  # 0.1961 per axis
        assert abs(moved[obj, 1]) == pytest.approx(0.1961, abs=0.004)
    assert across < 0.005
    others = np.delete(np.arange(5), obj)
    assert np.abs(moved[others, :2]).max() < 1e-3
    env.close()


def test_velocity_carries_over_between_pushes(spread_positions: np.ndarray) -> None:
    env = _env()
    env.reset(options={"object_positions": spread_positions})
    env.step(8 * 2 + 1)  # push green to +y
    physics = env.unwrapped.physics
    speed = np.linalg.norm(physics.object_velocities()[2, :2])
    assert speed == pytest.approx(0.76, abs=0.05)  # original: 0.76 m/s left after the push
    before = physics.object_position(2)
    env.step(8 * 0 + 0)  # push red; green keeps drifting
    assert physics.object_position(2)[1] - before[1] > 0.03
    env.close()


def test_reset_samples_inside_walls_without_overlap() -> None:
    env = _env()
    for seed in range(300):
        _, info = env.reset(seed=seed)
        xy = info["object_positions"][:, :2]
        assert np.all((xy[:, 0] >= ARENA_X[0]) & (xy[:, 0] <= ARENA_X[1]))
        assert np.all((xy[:, 1] >= ARENA_Y[0]) & (xy[:, 1] <= ARENA_Y[1]))
        dist = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(5)
        assert dist.min() >= 0.36 - 1e-12  # the original's 0.1 gap between surfaces
        np.testing.assert_array_equal(info["agent_position"], [0.0, 0.0])
    env.close()


def test_reset_object_positions_places_exactly(spread_positions: np.ndarray) -> None:
    env = _env()
    obs, info = env.reset(seed=0, options={"object_positions": spread_positions.tolist()})
    np.testing.assert_allclose(info["object_positions"][:, :2], spread_positions, atol=1e-12)
    np.testing.assert_allclose(info["object_positions"][:, 2], -0.195, atol=1e-12)
    assert np.all(env.unwrapped.physics.data.qvel == 0)
    with3 = np.concatenate([spread_positions, np.ones((5, 1))], axis=1)
    _, info = env.reset(options={"object_positions": with3})
    np.testing.assert_allclose(info["object_positions"][:, :2], spread_positions, atol=1e-12)
    env.close()


@pytest.mark.parametrize(
    "positions, message",
    [
        ([[0, 0]] * 4, "5"),
        ([[0.0, 0.0], [0.5, 0.0], [0, 0.4], [-0.4, 0.4], [0.4, 0.4]], "outside the arena"),
        ([[0.0, -0.2], [0.4, 0.0], [0, 0.4], [-0.4, 0.4], [0.4, 0.4]], "outside the arena"),
        ([[0.0, 0.0], [0.2, 0.0], [0, 0.4], [-0.4, 0.4], [0.4, 0.4]], "overlap"),
        ([[0.0, float("nan")], [0.4, 0.0], [0, 0.4], [-0.4, 0.4], [0.4, 0.4]], "non-finite"),
        ("abc", "numbers|5"),
    ],
)
def test_reset_rejects_bad_positions(positions: object, message: str) -> None:
    env = _env()
    with pytest.raises(ValueError, match=message):
        env.reset(options={"object_positions": positions})
    env.close()


def test_unknown_reset_option_rejected() -> None:
    env = _env()
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"positions": []})
    env.close()


def test_push_without_forward_after_teleport_is_bit_identical() -> None:
    """The pushes skip the teleport's mj_forward (mj_step recomputes it): same states exactly."""
    from curiosity.env.actions import DIRECTIONS, PUSH_OFFSET, PUSH_SUBSTEPS
    from curiosity.env.physics import ClevrPhysics
    from curiosity.env.placement import sample_positions

    rng = np.random.default_rng(0)
    a, b = ClevrPhysics(), ClevrPhysics()
    start = sample_positions(rng)
    a.reset(start)
    b.reset(start)
    for action in rng.integers(0, 40, 60):
        obj, direction = divmod(int(action), 8)
        d = DIRECTIONS[direction]
        for physics, forward in ((a, True), (b, False)):
            com = physics.object_position(obj)
            physics.teleport_agent(
                (com[0] - PUSH_OFFSET * d[0], com[1] - PUSH_OFFSET * d[1]), forward=forward
            )
            physics.apply_force(d, PUSH_SUBSTEPS)
        for x, y in zip(a.get_state(), b.get_state(), strict=True):
            assert np.array_equal(x, y)
        assert np.array_equal(a.object_positions(), b.object_positions())
