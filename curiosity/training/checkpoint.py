"""The checkpoint of a training run (``checkpoint/``), from which ``--resume`` continues
exactly: the policy and its optimiser (``policy.zip``), the PPO's position, the curiosity
module, the intrinsic normaliser, the intrinsic critic and its optimiser (``--gae
two-stream``), the question schedule, snapshots of every env and every RNG state, as JSON and
plain arrays (no pickles: :mod:`curiosity.io.tree`).
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from curiosity.errors import InputError, NoSuchFileError
from curiosity.training import rundir

if TYPE_CHECKING:
    from curiosity.training.parts import Parts


def load_weights(model: Any, path: Path) -> None:
    """Load a ``policy.zip``'s policy and optimiser weights into ``model`` without unpickling
    anything (SB3's ``set_parameters`` reads only its tensors, with ``weights_only=True``).

    Raises:
        FileNotFoundError: No such file.
        ValueError: The file is not a policy of this run's shape.
    """
    if not path.is_file():
        raise NoSuchFileError(f"no saved policy at {path}")
    try:
        model.set_parameters(str(path), exact_match=True, device=model.device)
    except (RuntimeError, ValueError, KeyError, OSError) as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise InputError(f"{path} is not a policy of this run's configuration: {first}") from None
    except Exception as error:  # noqa: BLE001 - e.g. a zip error or a refused unpickle
        raise InputError(
            f"{path} cannot be read as a policy: {type(error).__name__}: {error}"
        ) from None


CHECKPOINT_FORMAT = 2
"""Version of the checkpoint's layout (1: the pickled ``state.pkl`` of earlier versions)."""


STATE = "state"
"""Stem of the checkpoint's state files: ``state.json`` (written last: it marks a complete
checkpoint) and ``state.npz``; no pickles (see :mod:`curiosity.io.tree`)."""


def save_checkpoint(parts: Parts, counters: dict[str, Any], run_dir: Path) -> None:
    """Everything needed to continue exactly, written to ``checkpoint/`` atomically: the
    policy's weights (``policy.zip``) and the rest (``counters``: the metrics callback's state)
    as JSON and arrays."""
    from curiosity.io.tree import save_tree
    from curiosity.runs import replace_folder
    from curiosity.training.envs import snapshot_envs

    model = parts.model
    with replace_folder(run_dir / rundir.CHECKPOINT) as tmp:
        model.save(tmp / rundir.POLICY)
        state = {
            "format": CHECKPOINT_FORMAT,
            "timesteps": model.num_timesteps,
            "ppo": {
                "n_updates": model._n_updates,
                "last_obs": model._last_obs,
                "last_episode_starts": model._last_episode_starts,
                "progress_remaining": model._current_progress_remaining,
                "episode_num": model._episode_num,
                "ep_info_buffer": [dict(e) for e in model.ep_info_buffer or []],
                "ep_success_buffer": [bool(e) for e in model.ep_success_buffer or []],
            },
            "callback": counters,
            "module": None if parts.module is None else parts.module.state_dict(),
            "module_extra": None if parts.module is None else parts.module.extra_state(),
            "normalizer": None if parts.normalizer is None else parts.normalizer.state_dict(),
            "schedule": None if parts.schedule is None else parts.schedule.state_dict(),
            "flip_env": None if parts.flip_env is None else {"before": parts.flip_env._before},
            "envs": snapshot_envs(parts.venv),
            "rng": {
                "torch": torch.get_rng_state(),
                "numpy": np.random.get_state(),
                "python": random.getstate(),
            },
        }
        if parts.critic is not None:  # two-stream GAE's V_int (no key otherwise, as before)
            state["int_critic"] = parts.critic.checkpoint_state()
        save_tree(tmp / STATE, state)


def restore_checkpoint(parts: Parts, run_dir: Path) -> dict[str, Any]:
    """Restore ``parts`` and every RNG from the run's checkpoint; returns the counters of the
    metrics callback it saved.

    Raises:
        ValueError: A checkpoint that cannot be read or is not one of this run (one line that
            names the file).
    """
    from curiosity.io.tree import TreeError, load_tree

    folder = run_dir / rundir.CHECKPOINT
    try:
        state = load_tree(folder / STATE)
    except TreeError as error:
        raise InputError(f"the checkpoint of {run_dir} cannot be read: {error}") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise InputError(
            f"the checkpoint of {run_dir} has another format than this version's "
            f"({CHECKPOINT_FORMAT}); start a new run"
        )
    try:
        return _restore(parts, state, folder)
    except (KeyError, TypeError, IndexError, AttributeError) as error:
        raise InputError(
            f"{folder / STATE}.json is not a complete checkpoint of this run "
            f"({type(error).__name__}: {error}); start a new run"
        ) from None


def _restore(parts: Parts, state: dict[str, Any], folder: Path) -> dict[str, Any]:
    from collections import deque

    from curiosity.rewards.questions import QuestionSchedule
    from curiosity.training.envs import restore_envs

    run_dir = folder.parent
    model = parts.model
    load_weights(model, folder / rundir.POLICY)
    ppo = state["ppo"]
    model.num_timesteps = int(state["timesteps"])
    model._n_updates = int(ppo["n_updates"])
    model._last_obs = ppo["last_obs"]  # keep the saved last observation: no reset
    model._last_episode_starts = ppo["last_episode_starts"]
    model._current_progress_remaining = float(ppo["progress_remaining"])
    model._episode_num = int(ppo["episode_num"])
    window = model._stats_window_size
    model.ep_info_buffer = deque(ppo["ep_info_buffer"], maxlen=window)
    model.ep_success_buffer = deque(ppo["ep_success_buffer"], maxlen=window)
    restore_envs(parts.venv, state["envs"])
    if parts.module is not None:
        parts.module.load_state_dict(state["module"])
        parts.module.load_extra_state(state["module_extra"])
    if parts.normalizer is not None:
        parts.normalizer.load_state_dict(state["normalizer"])
    if parts.critic is not None:  # two-stream GAE's V_int
        if state.get("int_critic") is None:
            raise InputError(f"the checkpoint of {run_dir} holds no intrinsic critic")
        parts.critic.load_checkpoint_state(state["int_critic"])
    if parts.schedule is not None:
        assert parts.flip_env is not None  # made with the schedule
        parts.schedule = QuestionSchedule.from_state_dict(state["schedule"])
        parts.flip_env.schedule = parts.schedule
        parts.flip_env._before = state["flip_env"]["before"]
    rng = state["rng"]
    torch.set_rng_state(rng["torch"])
    np.random.set_state(rng["numpy"])
    random.setstate(rng["python"])
    return dict(state["callback"])


def checkpoint_timesteps(run_dir: Path) -> int:
    """Timesteps of the run's checkpoint as its ``state.json`` records them (0: none readable)."""
    import json

    try:
        document = json.loads((run_dir / rundir.CHECKPOINT / f"{STATE}.json").read_text())
        return int(document["tree"]["timesteps"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0


def check_resume_files(run_dir: Path) -> None:
    """Check the JSON files of a run that ``--resume`` keeps (``metadata.json``,
    ``questions.json``) before anything is changed: each that is there must be a JSON object.

    Raises:
        ValueError: One is not (the message names the file).
    """
    for name in (rundir.METADATA, rundir.QUESTIONS):
        path = run_dir / name
        if not path.exists():
            continue
        if not isinstance(rundir.read_json(path), dict):
            raise InputError(f"{path} is not a JSON object; it is corrupt")
