"""Evaluating a trained policy on fresh seeds."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from curiosity.training import rundir
from curiosity.world import OBJECT_COLORS

MOVED = 0.01
"""A push moves a sphere when its centre travels farther than this (world units, metres)."""


def evaluate(
    run_dir: str | Path, episodes: int = 20, seed: int | None = None, deterministic: bool = False
) -> dict[str, Any]:
    """Success rate and return of the run's saved policy on ``episodes`` fresh episodes, and
    how it moves the spheres: the mean displacement of each sphere per step (by colour, world
    units) and the fraction of pushes that move any sphere farther than :data:`MOVED`
    (``moving_pushes``).
    Which spheres a policy pushes tells apart policies that succeed equally often by chance
    (e.g. those trained on an intrinsic reward alone).

    Args:
        run_dir: A run directory with ``config.json`` and ``policy.zip``.
        episodes: Episodes to play.
        seed: Seed of the evaluation envs (default: the run's seed + 10_000, never a training
            seed).
        deterministic: Take the most likely action instead of sampling.

    Raises:
        FileNotFoundError: Not a run directory or no saved policy.
    """
    from curiosity.training.policy import TrainedPolicy

    run_dir = Path(run_dir)
    trained = TrainedPolicy(run_dir, seed)
    played = play_episodes(trained.venv, trained.model, episodes, deterministic)
    trained.venv.close()
    moved = np.stack(played.displacement)
    result = {
        "run_dir": str(run_dir),
        "episodes": episodes,
        "seed": trained.seed,
        "deterministic": deterministic,
        "success_rate": float(np.mean(played.successes)),
        "return_mean": float(np.mean(played.returns)),
        "return_std": float(np.std(played.returns)),
        "length_mean": float(np.mean(played.lengths)),
        "sphere_displacement": dict(
            zip(OBJECT_COLORS, np.mean(moved, axis=0).round(5).tolist(), strict=True)
        ),
        "moving_pushes": float(np.mean((moved > MOVED).any(axis=1))),
        "trained_steps": rundir.read_json(run_dir / rundir.STATUS).get("timesteps")
        if (run_dir / rundir.STATUS).exists()
        else None,
    }
    rundir.write_json(run_dir / rundir.EVALUATION, result)
    return result


@dataclass
class Episodes:
    """What :func:`play_episodes` saw: per episode its return, length and success (1.0 or
    0.0); per step each sphere's distance moved in the table plane."""

    returns: list[float] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    successes: list[float] = field(default_factory=list)
    displacement: list[NDArray[np.float64]] = field(default_factory=list)


def play_episodes(venv: Any, model: Any, episodes: int, deterministic: bool) -> Episodes:
    """Play ``episodes`` episodes of ``model`` in the one env of ``venv`` (an SB3 ``VecEnv``
    whose infos hold ``object_positions``)."""
    played = Episodes()
    obs = venv.reset()
    before = np.asarray(venv.reset_infos[0]["object_positions"], float)
    ep_return, ep_length = 0.0, 0
    while len(played.returns) < episodes:
        action, _ = model.predict(obs, deterministic=deterministic)
        obs, reward, done, info = venv.step(action)
        after = np.asarray(info[0]["object_positions"], float)  # after the step, before a reset
        played.displacement.append(np.linalg.norm((after - before)[:, :2], axis=1))
        before = np.asarray(venv.reset_infos[0]["object_positions"], float) if done[0] else after
        ep_return += float(reward[0])
        ep_length += 1
        if done[0]:
            played.returns.append(ep_return)
            played.lengths.append(ep_length)
            played.successes.append(float(info[0].get("is_success", False)))
            ep_return, ep_length = 0.0, 0
    return played
