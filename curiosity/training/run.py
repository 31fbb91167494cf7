"""``train()``: one PPO run with Ask & Explore, ICM, RND or no bonus, into a run directory.

The run directory holds the resolved ``config.json``, ``metadata.json`` (versions, seed, git
commit), ``metrics.csv`` (one row per rollout) and TensorBoard events (``tb/``), the latest
``policy.zip``, the curiosity module (``curiosity.pt``) and question schedule
(``questions.json``), and ``checkpoint/`` (policy + optimiser, env snapshots, every RNG state)
from which ``resume=True`` continues exactly: the resumed curve equals the uninterrupted one.
"""

from __future__ import annotations

import logging
import os
import random
import shutil
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import torch

from curiosity.training import rundir
from curiosity.training.config import TrainConfig

if TYPE_CHECKING:
    from curiosity.training.vec_env import ClevrVecEnv

log = logging.getLogger(__name__)


def resolve_device(name: str) -> str:
    """``auto`` -> ``cuda`` where a GPU is visible, else ``cpu``; ``cuda`` needs a GPU.

    Raises:
        ValueError: ``cuda`` (or ``cuda:N``) without a usable GPU, or an unknown name.
    """
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cpu":
        return name
    if name == "cuda" or name.startswith("cuda:"):
        if not torch.cuda.is_available():
            raise ValueError(f"--device {name}: no CUDA GPU is visible here; use --device cpu "
                             "or auto")  # fmt: skip
        return name
    raise ValueError(f"unknown device {name!r}; expected cpu, cuda, cuda:N or auto")


def build_model(config: TrainConfig, venv: Any, device: str) -> Any:
    """The run's PPO (policy, optimiser, schedules) from its config, on ``venv``."""
    from stable_baselines3 import PPO

    # a resolved() config: its None defaults are filled in
    batch_size, n_epochs = cast(int, config.batch_size), cast(int, config.n_epochs)
    return PPO(
        "CnnPolicy" if config.obs == "pixels" else "MlpPolicy", venv,
        n_steps=config.n_steps, batch_size=batch_size, n_epochs=n_epochs,
        learning_rate=config.learning_rate, gamma=config.gamma,
        gae_lambda=config.gae_lambda, clip_range=config.clip_range,
        ent_coef=config.ent_coef, vf_coef=config.vf_coef,
        max_grad_norm=config.max_grad_norm,
        policy_kwargs={"net_arch": {"pi": [config.hidden], "vf": [config.hidden]},
                       "optimizer_kwargs": {"fused": True}},  # fused Adam: much faster on CPU
        seed=config.seed, device=device, verbose=0,
    )  # fmt: skip


def load_weights(model: Any, path: Path) -> None:
    """Load a ``policy.zip``'s policy and optimiser weights into ``model`` without unpickling
    anything (SB3's ``set_parameters`` reads only its tensors, with ``weights_only=True``).

    Raises:
        FileNotFoundError: No such file.
        ValueError: The file is not a policy of this run's shape.
    """
    if not path.is_file():
        raise FileNotFoundError(f"no saved policy at {path}")
    try:
        model.set_parameters(str(path), exact_match=True, device=model.device)
    except (RuntimeError, ValueError, KeyError, OSError) as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ValueError(f"{path} is not a policy of this run's configuration: {first}") from None
    except Exception as error:  # noqa: BLE001 - e.g. a zip error or a refused unpickle
        raise ValueError(f"{path} cannot be read as a policy: {type(error).__name__}: "
                         f"{error}") from None  # fmt: skip


class _Parts:
    """What a run is made of (built fresh, then possibly restored from a checkpoint)."""

    def __init__(self, config: TrainConfig, run_dir: Path) -> None:
        from stable_baselines3.common.logger import configure

        from curiosity.lang.answerer import GroundTruthAnswerer
        from curiosity.rewards.flips import AnswerFlipVecEnv
        from curiosity.rewards.normalize import IntrinsicNormalizer
        from curiosity.rewards.questions import QuestionSchedule, ScheduleConfig
        from curiosity.training.answerers import make_answerer
        from curiosity.training.envs import VecZeroReward, make_vec_env

        self.config = config
        self.device = resolve_device(config.device)
        self.schedule = None
        self.flip_env = None
        answerer = None
        if config.uses_questions:
            family = ("one_hop", "two_hop", "three_hop")[config.hops - 1]
            self.schedule = QuestionSchedule(
                ScheduleConfig(family=family, questions_per_step=config.questions_per_step,
                               rollout_length=config.n_steps, pool_size=config.pool_size,
                               alpha=config.alpha, rate=config.retire_rate,
                               dedup=config.pool_dedup),
                n_envs=config.envs, seed=config.seed,
            )  # fmt: skip
            # A learned answerer keeps the image features of the last steps' frames: the state
            # after step t is asked about again before step t + 1.
            options = ({} if config.answers == "oracle"
                       else {"device": self.device, "frame_cache": 4 * config.envs})  # fmt: skip
            answerer = make_answerer(config.answers, config.vqa_checkpoint,
                                     cache_size=2 * config.n_steps, **options)  # fmt: skip
            check = getattr(answerer, "check_questions", None)
            if check is not None:  # e.g. a VQA vocabulary that cannot encode a question
                check(self.schedule.all_questions())
        needs_frames = answerer is not None and "frames" in answerer.requires
        venv = make_vec_env(config, frame_in_info=needs_frames and config.obs == "state")
        if answerer is not None:
            assert self.schedule is not None  # made with the answerer
            reference = None if config.answers == "oracle" else GroundTruthAnswerer(
                cache_size=2 * config.n_steps)  # fmt: skip
            venv = self.flip_env = AnswerFlipVecEnv(venv, self.schedule, answerer, reference)
        if config.intrinsic_only:
            venv = VecZeroReward(venv)
        self.venv = venv
        self.model = build_model(config, venv, self.device)
        self.model.set_logger(configure(str(run_dir / "tb"), ["tensorboard"]))
        self.module = _curiosity_module(config, self.model)
        if self.module is not None:
            self.module.to(self.device)
        self.normalizer = (
            IntrinsicNormalizer(config.envs, config.gamma) if config.normalize_intrinsic else None
        )


def _curiosity_module(config: TrainConfig, model: Any) -> Any:
    shape = tuple(model.observation_space.shape)
    if config.method in ("icm", "ane-icm"):
        from curiosity.rewards.icm import ICM

        torch.manual_seed(config.seed + 1)
        return ICM(shape, int(model.action_space.n))
    if config.method == "rnd":
        from curiosity.rewards.rnd import RND

        torch.manual_seed(config.seed + 1)
        return RND(shape)
    return None


STATE = "state"
"""Stem of the checkpoint's state files: ``state.json`` (written last: it marks a complete
checkpoint) and ``state.npz``; no pickles (see :mod:`curiosity.io.tree`)."""


def _save_checkpoint(parts: _Parts, callback: Any, run_dir: Path) -> None:
    """Everything needed to continue exactly, written to ``checkpoint/`` atomically: the
    policy's weights (``policy.zip``) and the rest as JSON and arrays."""
    from curiosity.io.tree import save_tree
    from curiosity.training.envs import snapshot_envs

    tmp = run_dir / f".{rundir.CHECKPOINT}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    model = parts.model
    model.save(tmp / "policy.zip")
    state = {
        "format": CHECKPOINT_FORMAT,
        "timesteps": model.num_timesteps,
        "ppo": {"n_updates": model._n_updates, "last_obs": model._last_obs,
                "last_episode_starts": model._last_episode_starts,
                "progress_remaining": model._current_progress_remaining,
                "episode_num": model._episode_num,
                "ep_info_buffer": [dict(e) for e in model.ep_info_buffer or []],
                "ep_success_buffer": [bool(e) for e in model.ep_success_buffer or []]},
        "callback": callback.state_dict(),
        "module": None if parts.module is None else parts.module.state_dict(),
        "module_extra": None if parts.module is None else parts.module.extra_state(),
        "normalizer": None if parts.normalizer is None else parts.normalizer.state_dict(),
        "schedule": None if parts.schedule is None else parts.schedule.state_dict(),
        "flip_env": None if parts.flip_env is None else {"before": parts.flip_env._before},
        "envs": snapshot_envs(parts.venv),
        "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),
                "python": random.getstate()},
    }  # fmt: skip
    save_tree(tmp / STATE, state)
    final = run_dir / rundir.CHECKPOINT
    old = run_dir / f".{rundir.CHECKPOINT}.old"
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)


CHECKPOINT_FORMAT = 2
"""Version of the checkpoint's layout (1: the pickled ``state.pkl`` of earlier versions)."""


def _restore_checkpoint(parts: _Parts, callback: Any, run_dir: Path) -> None:
    from collections import deque

    from curiosity.io.tree import TreeError, load_tree
    from curiosity.rewards.questions import QuestionSchedule
    from curiosity.training.envs import restore_envs

    folder = run_dir / rundir.CHECKPOINT
    try:
        state = load_tree(folder / STATE)
    except TreeError as error:
        raise ValueError(f"the checkpoint of {run_dir} cannot be read: {error}") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"the checkpoint of {run_dir} has another format than this version's "
                         f"({CHECKPOINT_FORMAT}); start a new run")  # fmt: skip
    model = parts.model
    load_weights(model, folder / "policy.zip")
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
    if parts.schedule is not None:
        assert parts.flip_env is not None  # made with the schedule
        parts.schedule = QuestionSchedule.from_state_dict(state["schedule"])
        parts.flip_env.schedule = parts.schedule
        parts.flip_env._before = state["flip_env"]["before"]
    callback.load_state_dict(state["callback"])
    rng = state["rng"]
    torch.set_rng_state(rng["torch"])
    np.random.set_state(rng["numpy"])
    random.setstate(rng["python"])


def _save_outputs(parts: _Parts, run_dir: Path) -> None:
    parts.model.save(run_dir / rundir.POLICY)
    if parts.module is not None:
        torch.save(parts.module.state_dict(), run_dir / "curiosity.pt")
    if parts.schedule is not None:
        rundir.write_json(run_dir / "questions.json", parts.schedule.state_dict())


def train(config: TrainConfig, run_dir: str | Path, *, resume: bool = False,
          force: bool = False, progress: bool = True) -> dict[str, Any]:  # fmt: skip
    """Train (or continue) a run; returns its final status.

    Args:
        config: The run's configuration (with ``resume``, the stored one is used; only
            ``steps`` may be raised to train longer).
        run_dir: The run directory.
        resume: Continue from the directory's checkpoint.
        force: Overwrite an existing directory (new runs only).
        progress: Show a progress bar.

    Raises:
        FileExistsError, FileNotFoundError, ValueError: With one-line messages.
        LockedError: Another process is writing the run directory.
    """
    from curiosity.io.lock import exclusive

    called = time.perf_counter()
    run_dir = Path(run_dir)
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    # One writer per run directory: a second `ane train` (or --force) on it is refused at once.
    with exclusive(run_dir.parent / f".{run_dir.name}.lock", f"run directory {run_dir}"):
        return _train(config, run_dir, resume, force, progress, called)


def _train(config: TrainConfig, run_dir: Path, resume: bool, force: bool, progress: bool,
           called: float) -> dict[str, Any]:  # fmt: skip
    from stable_baselines3.common.callbacks import CallbackList
    from tqdm import tqdm

    from curiosity.provenance import provenance
    from curiosity.training.callback import CollectionThreads, CuriosityCallback
    from curiosity.training.envs import base_vec_env

    rundir.prepare(run_dir, resume=resume, force=force)
    if resume:
        stored = TrainConfig.from_dict(rundir.read_json(run_dir / rundir.CONFIG))
        config = TrainConfig.from_dict(
            {**stored.__dict__, "steps": max(stored.steps, config.steps)}
        )
    config = config.resolved()
    threads = config.threads or os.cpu_count() or 1
    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)  # tiny Adam moments otherwise slow CPU training 10x
    # SB3 builds a Categorical per forward pass; checking its arguments each time costs about a
    # fifth of a small policy's forward pass and never fails on logits the policy computed.
    torch.distributions.Distribution.set_default_validate_args(False)
    random.seed(config.seed)
    np.random.seed(config.seed)
    torch.manual_seed(config.seed)
    try:  # everything that can refuse the run (e.g. a VQA vocabulary) before anything is saved
        parts = _Parts(config, run_dir)
    except BaseException:
        if not resume:
            shutil.rmtree(run_dir, ignore_errors=True)
        raise
    rundir.write_json(run_dir / rundir.CONFIG, json_config(config))
    if not resume:
        rundir.write_json(run_dir / rundir.METADATA, provenance(seed=config.seed))
    bar = tqdm(total=config.steps, unit="step", disable=not progress, dynamic_ncols=True,
               desc=f"{config.method} {config.task}")  # fmt: skip
    # resolved(): its None defaults are filled in
    assert (
        config.bonus is not None and config.n_epochs is not None and config.batch_size is not None
    )
    callback = CuriosityCallback(
        parts.module, config.bonus if config.uses_questions else 0.0, config.int_coef,
        parts.normalizer, config.n_epochs, config.batch_size, metrics=None,
        flip_env=parts.flip_env, progress=bar, episodic=config.gae == "episodic",
    )  # fmt: skip
    start_steps = 0
    if resume:
        _restore_checkpoint(parts, callback, run_dir)
        start_steps = parts.model.num_timesteps
        bar.update(start_steps)
    callback.metrics = rundir.MetricsWriter(
        run_dir / rundir.METRICS, truncate_after=start_steps if resume else None
    )

    saved = [callback.rollouts if resume else None]  # the rollout of the last checkpoint

    def checkpoint() -> None:
        # Also before the first rollout, so a run stopped at any time (Ctrl-C) can resume.
        if callback.rollouts % config.checkpoint_every == 0 and callback.rollouts != saved[0]:
            _save_checkpoint(parts, callback, run_dir)
            saved[0] = callback.rollouts

    callback.on_checkpoint = checkpoint
    status: dict[str, Any] = {"state": "running"}
    try:
        remaining = config.steps - parts.model.num_timesteps
        if remaining > 0:
            callbacks: list[Any] = [callback]
            if (
                config.vec_env == "batched"
                and cast("ClevrVecEnv", base_vec_env(parts.venv)).pool.shares[1:]
            ):
                # first, so the curiosity updates at the rollout's end already get every thread
                callbacks.insert(0, CollectionThreads(collect=1, update=threads))
            parts.model.learn(total_timesteps=remaining, callback=CallbackList(callbacks),
                              reset_num_timesteps=not resume)  # fmt: skip
        _save_checkpoint(parts, callback, run_dir)
        status = {"state": "finished"}
    except KeyboardInterrupt:
        status = {"state": "interrupted",
                  "note": "resume with --resume from the last checkpoint"}  # fmt: skip
        raise
    except Exception as error:
        status = {"state": "failed", "error": f"{type(error).__name__}: {error}"}
        raise
    finally:
        bar.close()
        _save_outputs(parts, run_dir)
        status.update(timesteps=int(parts.model.num_timesteps),
                      rollouts=callback.rollouts, wall_s=round(callback.wall, 2))  # fmt: skip
        if callback.started_at is not None:  # set-up before the first environment step
            status["startup_s"] = round(callback.started_at - called, 2)
        rundir.write_json(run_dir / rundir.STATUS, status)
        parts.venv.close()
    return status


def json_config(config: TrainConfig) -> dict[str, Any]:
    """The config as a JSON-ready dict."""
    import json

    return json.loads(config.to_json())
