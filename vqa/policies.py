"""Behaviour policies that drive the environment while a dataset is recorded.

The learned answerer must see the states an exploring agent reaches: objects pushed around,
clustered together and against the walls. ``random`` pushes uniformly; ``cluster`` pushes a
random object towards another one (the push direction closest to the line between them);
``wall`` pushes a random object towards its nearest wall; ``mixed`` (default) picks one of those
per push with probabilities 0.5 / 0.35 / 0.15.

A trained agent can drive it too (``ane generate --policy RUN_DIR``, :class:`RunPolicy`): its
saved policy's action probabilities on the state it sees, sampled with the episode's generator,
so the dataset holds the states that agent visits (and is the same whatever ``--workers``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from curiosity.env.actions import DIRECTIONS
from curiosity.errors import InputError
from curiosity.world import NUM_OBJECTS, WALL_X, WALL_Y_FAR, WALL_Y_NEAR

Policy = Callable[[NDArray[np.float64], np.random.Generator], int]
_UNIT = DIRECTIONS / np.linalg.norm(DIRECTIONS, axis=1, keepdims=True)


def _closest_direction(vector: NDArray[np.float64]) -> int:
    return int(np.argmax(_UNIT @ vector))


def random_push(positions: NDArray[np.float64], rng: np.random.Generator) -> int:
    """A uniformly random one of the 40 pushes."""
    return int(rng.integers(NUM_OBJECTS * len(DIRECTIONS)))


def cluster_push(positions: NDArray[np.float64], rng: np.random.Generator) -> int:
    """Push a random object towards another random object."""
    obj, other = rng.choice(NUM_OBJECTS, size=2, replace=False)
    direction = _closest_direction(positions[other, :2] - positions[obj, :2])
    return int(obj) * len(DIRECTIONS) + direction


def wall_push(positions: NDArray[np.float64], rng: np.random.Generator) -> int:
    """Push a random object towards its nearest wall."""
    obj = int(rng.integers(NUM_OBJECTS))
    x, y = positions[obj, :2]
    gaps = {0: WALL_X - x, 1: WALL_Y_FAR - y, 2: x + WALL_X, 3: y - WALL_Y_NEAR}
    return obj * len(DIRECTIONS) + min(gaps, key=gaps.__getitem__)


_MIX = ((random_push, 0.5), (cluster_push, 0.35), (wall_push, 0.15))


def mixed_push(positions: NDArray[np.float64], rng: np.random.Generator) -> int:
    """One of random / cluster / wall pushes, with probabilities 0.5 / 0.35 / 0.15."""
    pick = rng.choice(len(_MIX), p=[p for _, p in _MIX])
    return _MIX[int(pick)][0](positions, rng)


POLICIES: dict[str, Policy] = {
    "random": random_push,
    "cluster": cluster_push,
    "wall": wall_push,
    "mixed": mixed_push,
}


def get_policy(name: str, digest: str = "") -> Policy:
    """The policy called ``name``, or (with the SHA-256 ``digest`` of its ``policy.zip``) the
    :class:`RunPolicy` of the run directory ``name``.

    Raises:
        InputError: An unknown name, or a run whose policy is not the one of ``digest``.
    """
    if name in POLICIES:
        return POLICIES[name]
    if not digest:
        raise InputError(
            f"unknown policy {name!r}; expected one of {tuple(POLICIES)} or a run directory"
        )
    return RunPolicy(name, digest)


def run_policy_digest(run_dir: str | Path, *, resolution: int, render_quality: str) -> str:
    """Check that the run directory ``run_dir`` can drive a generator of frames of
    ``resolution`` pixels rendered at ``render_quality``, and return its policy's SHA-256.

    A state-observation run can drive any generator; a pixel-observation run needs the frames
    it was trained on (its resolution, ``fast`` rendering, MSAA 4).

    Raises:
        FileNotFoundError: Not a run directory, or no saved policy.
        InputError: A pixel run whose frames are not the generator's.
    """
    from curiosity.training.policy import policy_digest, read_run_config

    config = read_run_config(run_dir)
    if config.obs == "pixels" and (
        config.resolution != resolution or render_quality != "fast" or config.multisamples != 4
    ):
        raise InputError(
            f"{run_dir} was trained on {config.resolution}x{config.resolution} frames "
            f"(fast rendering, MSAA {config.multisamples}); generate at --resolution "
            f"{config.resolution} --render-quality fast, or use a state-observation run"
        )
    return policy_digest(run_dir)


def check_run_policy(run_dir: str | Path, digest: str) -> None:
    """Check that ``run_dir``'s ``policy.zip`` is the one of SHA-256 ``digest``.

    Raises:
        FileNotFoundError: Not a run directory, or no saved policy.
        InputError: Another policy (the run was retrained or resumed since).
    """
    from curiosity.training.policy import policy_digest

    found = policy_digest(run_dir)
    if found != digest:
        raise InputError(
            f"the policy of {run_dir} changed since the dataset's config was made "
            f"(sha256 {found[:12]}, expected {digest[:12]})"
        )


class RunPolicy:
    """A trained agent as a behaviour policy: the action probabilities of a run's saved policy
    on the current state (object positions, or the frame for pixel runs), sampled with the
    episode's generator.

    Args:
        run_dir: The run directory (``config.json`` and ``policy.zip``).
        digest: The SHA-256 of its ``policy.zip`` the dataset's config records.

    Raises:
        ValueError: ``policy.zip`` is not the one of ``digest`` (the run changed).
    """

    def __init__(self, run_dir: str | Path, digest: str) -> None:
        from curiosity.training.policy import TrainedPolicy

        check_run_policy(run_dir, digest)
        self.policy = TrainedPolicy(run_dir)
        self.needs_frame = self.policy.obs_type == "pixels"

    def __call__(
        self,
        positions: NDArray[np.float64],
        rng: np.random.Generator,
        frame: NDArray[np.uint8] | None = None,
    ) -> int:
        """One push drawn from the policy's probabilities on ``positions`` (or ``frame``)."""
        obs: Any
        if self.needs_frame:
            if frame is None:
                raise ValueError("this run's policy acts on frames; pass the current frame")
            obs = frame[None]
        else:  # the env's state observation: the objects' (x, y), float32
            obs = np.asarray(positions)[:, :2].astype(np.float32).reshape(1, -1)
        probs = self.policy.probabilities(obs)[0]
        return int(rng.choice(probs.shape[0], p=probs / probs.sum()))

    def close(self) -> None:
        """Close the policy's evaluation env."""
        self.policy.close()
