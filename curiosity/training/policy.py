"""A run's saved policy, loaded for acting outside training (evaluation, videos, datasets)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from curiosity.errors import NoSuchFileError
from curiosity.training import rundir
from curiosity.training.config import EVALUATION_SEED_OFFSET, TrainConfig


def policy_digest(run_dir: str | Path) -> str:
    """SHA-256 of the run's ``policy.zip`` (which weights a dataset or report used).

    Raises:
        FileNotFoundError: The run has no saved policy.
    """
    digest = rundir.file_sha256(Path(run_dir) / rundir.POLICY)
    if digest is None:
        raise NoSuchFileError(f"{run_dir} has no saved policy ({rundir.POLICY})")
    return digest


def read_run_config(run_dir: str | Path) -> TrainConfig:
    """The ``config.json`` of a run directory that has a saved policy.

    Raises:
        FileNotFoundError: Not a run directory, or no saved policy.
        ValueError: The config is not one of this version's.
    """
    run_dir = Path(run_dir)
    if not (run_dir / rundir.CONFIG).is_file():
        raise NoSuchFileError(f"{run_dir} is not a run directory (no {rundir.CONFIG})")
    if not (run_dir / rundir.POLICY).is_file():
        from curiosity.io.lock import holder

        training = holder(run_dir.parent / f".{run_dir.name}.lock")  # runs.writer_lock's file
        if training is not None:
            raise NoSuchFileError(
                f"{run_dir} is in progress (process {training} is training "
                f"it): it has no saved policy until that run stops"
            )
        raise NoSuchFileError(f"{run_dir} has no saved policy ({rundir.POLICY})")
    return TrainConfig.from_dict(rundir.read_json(run_dir / rundir.CONFIG))


class TrainedPolicy:
    """The policy of a run directory, rebuilt from its ``config.json`` with the weights of its
    ``policy.zip`` (nothing in the file is unpickled, so a run directory from elsewhere cannot
    run code).

    Args:
        run_dir: A run directory with ``config.json`` and ``policy.zip``.
        seed: Seed of the one evaluation env the policy is built on (``venv``: its observation
            and action spaces, and where evaluation plays); default the run's seed + 10,000.

    Raises:
        FileNotFoundError: Not a run directory or no saved policy.
        ValueError: The file is not a policy of the run's configuration.
    """

    def __init__(self, run_dir: str | Path, seed: int | None = None) -> None:
        from curiosity.training.checkpoint import load_weights
        from curiosity.training.envs import make_vec_env
        from curiosity.training.parts import build_model

        self.run_dir = Path(run_dir)
        self.config = read_run_config(self.run_dir)
        self.seed = self.config.seed + EVALUATION_SEED_OFFSET if seed is None else int(seed)
        one_env = {**self.config.__dict__, "envs": 1, "vec_env": "dummy", "workers": None}
        eval_config = TrainConfig.from_dict(one_env).resolved()
        self.venv = make_vec_env(eval_config, seed=self.seed)
        try:
            self.model = build_model(eval_config, self.venv, "cpu")
            load_weights(self.model, self.run_dir / rundir.POLICY)
        except BaseException:
            self.venv.close()
            raise

    @property
    def obs_type(self) -> str:
        """``"state"`` or ``"pixels"``: what :meth:`probabilities` takes."""
        return self.config.obs

    def probabilities(self, obs: NDArray[Any]) -> NDArray[np.float64]:
        """``(B, actions)`` probabilities of each discrete action for ``(B, ...)`` observations
        (state vectors, or ``(H, W, 3)`` uint8 frames), so a caller can sample with its own
        generator.

        Raises:
            ValueError: The run's action space is not discrete.
        """
        import torch

        policy = self.model.policy
        tensor, _ = policy.obs_to_tensor(np.asarray(obs))
        with torch.no_grad():
            distribution = policy.get_distribution(tensor).distribution
        probs = getattr(distribution, "probs", None)
        if probs is None:
            raise ValueError(f"{self.run_dir}: the policy's actions are not discrete")
        return probs.double().cpu().numpy()

    def close(self) -> None:
        """Close the evaluation env."""
        self.venv.close()
