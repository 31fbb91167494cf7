"""Evaluating a trained policy on fresh seeds."""

from __future__ import annotations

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
    venv, model, seed = trained.venv, trained.model, trained.seed
    returns: list[float] = []
    lengths: list[int] = []
    successes: list[float] = []
    displacement: list[NDArray[np.float64]] = []  # per step: each sphere's distance moved
    obs = venv.reset()
    before = np.asarray(venv.reset_infos[0]["object_positions"], float)
    ep_return, ep_length = 0.0, 0
    while len(returns) < episodes:
        action, _ = model.predict(obs, deterministic=deterministic)
        obs, reward, done, info = venv.step(action)
        after = np.asarray(info[0]["object_positions"], float)  # after the step, before a reset
        displacement.append(np.linalg.norm((after - before)[:, :2], axis=1))
        before = np.asarray(venv.reset_infos[0]["object_positions"], float) if done[0] else after
        ep_return += float(reward[0])
        ep_length += 1
        if done[0]:
            returns.append(ep_return)
            lengths.append(ep_length)
            successes.append(float(info[0].get("is_success", False)))
            ep_return, ep_length = 0.0, 0
    venv.close()
    moved = np.stack(displacement)
    result = {
        "run_dir": str(run_dir),
        "episodes": episodes,
        "seed": seed,
        "deterministic": deterministic,
        "success_rate": float(np.mean(successes)),
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "length_mean": float(np.mean(lengths)),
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
