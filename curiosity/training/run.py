"""``train()``: one PPO run with Ask & Explore, ICM, RND or no bonus, into a run directory.

The run directory holds the resolved ``config.json``, ``metadata.json`` (versions, seed, git
commit), ``metrics.csv`` (one row per rollout) and TensorBoard events (``tb/``), the latest
``policy.zip``, the curiosity module (``curiosity.pt``) and question schedule
(``questions.json``), and ``checkpoint/`` (policy + optimiser, env snapshots, every RNG state)
from which ``resume=True`` continues exactly: the resumed curve equals the uninterrupted one.
"""

from __future__ import annotations

import logging
import random
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import torch

from curiosity.training import rundir
from curiosity.training.checkpoint import load_weights as load_weights
from curiosity.training.checkpoint import restore_checkpoint, save_checkpoint
from curiosity.training.config import TrainConfig

if TYPE_CHECKING:
    from curiosity.training.callbacks import RolloutMetrics
    from curiosity.training.critic import IntrinsicCritic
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
            if config.answer_noise != "none":  # errors added to the ground truth
                from curiosity.rewards.noise import NoisyAnswerer

                answerer = NoisyAnswerer(
                    answerer,
                    config.answer_noise,
                    rate=config.noise_rate,
                    band=config.noise_band,
                    seed=config.seed,
                )
            check = getattr(answerer, "check_questions", None)
            if check is not None:  # e.g. a VQA vocabulary that cannot encode a question
                check(self.schedule.all_questions())
        needs_frames = answerer is not None and "frames" in answerer.requires
        venv = make_vec_env(config, frame_in_info=needs_frames and config.obs == "state")
        if answerer is not None:
            assert self.schedule is not None  # made with the answerer
            exact = config.answers == "oracle" and config.answer_noise == "none"
            reference = None if exact else GroundTruthAnswerer(cache_size=2 * config.n_steps)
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
        self.critic = _intrinsic_critic(config, self.model, self.module is not None, self.device)


def _has_intrinsic_reward(config: TrainConfig, module: bool) -> bool:
    """Whether a run of the (resolved) config has an intrinsic reward: a curiosity module, or
    a positive bonus per answer flip."""
    return module or (config.uses_questions and (config.bonus or 0.0) > 0)


def _intrinsic_critic(
    config: TrainConfig, model: Any, module: bool, device: str
) -> IntrinsicCritic | None:
    """V_int of two-stream GAE, or None (another mode; or no intrinsic reward, where two-stream
    is episodic GAE and no critic is built)."""
    if config.gae != "two-stream" or not _has_intrinsic_reward(config, module):
        return None
    from curiosity.training.critic import IntrinsicCritic

    return IntrinsicCritic(model.observation_space, config.hidden, lr=config.learning_rate,
                           max_grad_norm=config.max_grad_norm, device=device,
                           seed=config.seed + 2)  # fmt: skip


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


def _save_outputs(parts: _Parts, run_dir: Path) -> None:
    parts.model.save(run_dir / rundir.POLICY)
    if parts.module is not None:
        torch.save(parts.module.state_dict(), run_dir / "curiosity.pt")
    if parts.schedule is not None:
        rundir.write_json(run_dir / "questions.json", parts.schedule.state_dict())


def train(
    config: TrainConfig,
    run_dir: str | Path,
    *,
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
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
    from curiosity.runs import writer_lock

    called = time.perf_counter()
    run_dir = Path(run_dir)
    # One writer per run directory: a second `ane train` (or --force) on it is refused at once.
    with writer_lock(run_dir):
        return _train(config, run_dir, resume, force, progress, called)


def _resolve(config: TrainConfig, run_dir: Path, resume: bool) -> TrainConfig:
    """The config to run: a resumed run's own (with ``steps`` raised if asked), resolved."""
    if resume:
        stored = TrainConfig.from_dict(rundir.read_json(run_dir / rundir.CONFIG))
        config = TrainConfig.from_dict(
            {**stored.__dict__, "steps": max(stored.steps, config.steps)}
        )
    return config.resolved()


def _set_up_torch(config: TrainConfig) -> int:
    """Threads, numerics and every global seed of a run; returns the number of threads."""
    from curiosity.provenance import usable_cpus

    threads = config.threads or usable_cpus()
    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)  # tiny Adam moments otherwise slow CPU training 10x
    # SB3 builds a Categorical per forward pass; checking its arguments each time costs about a
    # fifth of a small policy's forward pass and never fails on logits the policy computed.
    torch.distributions.Distribution.set_default_validate_args(False)
    random.seed(config.seed)
    np.random.seed(config.seed)
    torch.manual_seed(config.seed)
    return threads


def _callbacks(
    config: TrainConfig,
    parts: _Parts,
    *,
    write: Callable[[dict[str, Any]], None],
    save: Callable[[dict[str, Any]], None],
    bar: Any,
    threads: int,
    counters: dict[str, Any] | None,
) -> tuple[list[Any], RolloutMetrics]:
    """The run's callbacks in the order they run (:mod:`curiosity.training.callbacks`), and
    the metrics callback among them, which holds the run's counters.

    Args:
        config: The resolved config.
        parts: The run's parts.
        write: Receives each row of metrics.
        save: Writes a checkpoint holding the counters it is given.
        bar: The progress bar.
        threads: Torch threads of the updates.
        counters: The counters of the checkpoint a resumed run continues from (None: new run).
    """
    from curiosity.training import callbacks as cb
    from curiosity.training.envs import base_vec_env

    # resolved(): its None defaults are filled in
    assert config.bonus is not None and config.n_epochs is not None
    assert config.batch_size is not None
    episodic = config.gae in ("episodic", "two-stream")  # two-stream's extrinsic stream
    bonus = config.bonus if config.uses_questions else 0.0
    reward = cb.IntrinsicReward(parts.module, bonus, config.int_coef, parts.normalizer,
                                add_to_buffer=parts.critic is None)  # fmt: skip
    training = None
    if parts.module is not None:
        training = cb.TrainModule(parts.module, reward, config.n_epochs, config.batch_size)
    from curiosity.env.tasks import rung_rule

    metrics = cb.RolloutMetrics(
        write,
        reward,
        training,
        flip_env=parts.flip_env,
        min_cosine=rung_rule(config.rung)["ordering_min_cosine"],
    )
    if counters is not None:
        metrics.load_state_dict(counters)
    checkpoints = cb.PeriodicCheckpoint(
        config.checkpoint_every,
        save=lambda: save(metrics.state_dict()),
        rollouts=lambda: metrics.rollouts,
        saved=None if counters is None else metrics.rollouts,  # a resumed run's checkpoint
    )
    callbacks: list[Any] = [checkpoints, reward]
    if parts.critic is not None:  # two-stream GAE with an intrinsic reward
        callbacks.append(cb.TwoStreamReturns(parts.critic, reward, config.n_epochs,
                                             config.batch_size))  # fmt: skip
    elif reward.adds_reward or not episodic:
        callbacks.append(cb.RecomputeReturns(episodic))
    if training is not None:
        callbacks.append(training)
    callbacks += [metrics, cb.ProgressBar(bar, metrics)]
    batched = config.vec_env == "batched"
    if batched and cast("ClevrVecEnv", base_vec_env(parts.venv)).pool.shares[1:]:
        # first, so the curiosity updates at the rollout's end already get every thread
        callbacks.insert(0, cb.CollectionThreads(collect=1, update=threads))
    return callbacks, metrics


def _train(
    config: TrainConfig, run_dir: Path, resume: bool, force: bool, progress: bool, called: float
) -> dict[str, Any]:
    from stable_baselines3.common.callbacks import CallbackList
    from tqdm import tqdm

    from curiosity.env.tasks import task_rule
    from curiosity.provenance import provenance

    rundir.prepare(run_dir, resume=resume, force=force)
    config = _resolve(config, run_dir, resume)
    change = rundir.rule_change(run_dir, config.task, config.rung) if resume else None
    if change:
        raise ValueError(f"{run_dir} cannot be resumed: {change}; start a new run")
    threads = _set_up_torch(config)
    try:  # everything that can refuse the run (e.g. a VQA vocabulary) before anything is saved
        parts = _Parts(config, run_dir)
    except BaseException:
        if not resume:
            shutil.rmtree(run_dir, ignore_errors=True)
        raise
    rundir.write_json(run_dir / rundir.CONFIG, json_config(config))
    if not resume:
        rule = task_rule(config.task, config.rung)
        meta = {**provenance(seed=config.seed), rundir.TASK_RULE: rule}
        if config.vqa_checkpoint and config.answers != "oracle":
            meta[rundir.VQA_SHA256] = rundir.file_sha256(config.vqa_checkpoint)
        rundir.write_json(run_dir / rundir.METADATA, meta)
    bar = tqdm(total=config.steps, unit="step", disable=not progress, dynamic_ncols=True,
               desc=f"{config.method} {config.task}")  # fmt: skip
    counters = None
    start_steps = 0
    if resume:
        counters = restore_checkpoint(parts, run_dir)
        start_steps = parts.model.num_timesteps
        bar.update(start_steps)
    log_file = rundir.metrics_log(run_dir, truncate_after=start_steps if resume else None)
    callbacks, metrics = _callbacks(
        config,
        parts,
        write=log_file.append,
        save=lambda state: save_checkpoint(parts, state, run_dir),
        bar=bar,
        threads=threads,
        counters=counters,
    )
    status: dict[str, Any] = {"state": "running"}
    try:
        remaining = config.steps - parts.model.num_timesteps
        if remaining > 0:
            parts.model.learn(total_timesteps=remaining, callback=CallbackList(callbacks),
                              reset_num_timesteps=not resume)  # fmt: skip
        save_checkpoint(parts, metrics.state_dict(), run_dir)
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
                      rollouts=metrics.rollouts, wall_s=round(metrics.wall, 2))  # fmt: skip
        if metrics.started_at is not None:  # set-up before the first environment step
            status["startup_s"] = round(metrics.started_at - called, 2)
        rundir.write_json(run_dir / rundir.STATUS, status)
        parts.venv.close()
    return status


def json_config(config: TrainConfig) -> dict[str, Any]:
    """The config as a JSON-ready dict."""
    import json

    return json.loads(config.to_json())
