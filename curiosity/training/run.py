"""``train()``: one PPO run with Ask & Explore, ICM, RND or no bonus, into a run directory.

The run directory holds the resolved ``config.json``, ``metadata.json`` (versions, seed, git
commit), ``metrics.csv`` (one row per rollout) and TensorBoard events (``tb/``), the latest
``policy.zip``, the curiosity module (``curiosity.pt``) and question schedule
(``questions.json``), and ``checkpoint/`` (policy + optimiser, env snapshots, every RNG state)
from which ``resume=True`` continues exactly: the resumed curve equals the uninterrupted one.
"""

from __future__ import annotations

import contextlib
import logging
import random
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import torch

from curiosity.errors import InputError
from curiosity.training import rundir
from curiosity.training.checkpoint import (
    check_resume_files,
    checkpoint_timesteps,
    restore_checkpoint,
    save_checkpoint,
)
from curiosity.training.config import TrainConfig, json_config
from curiosity.training.parts import Parts
from curiosity.training.torch_scope import restored_globals

if TYPE_CHECKING:
    from curiosity.stopping import StopRequest
    from curiosity.training.callbacks import RolloutMetrics
    from curiosity.training.vec_env import ClevrVecEnv

log = logging.getLogger(__name__)


def _save_outputs(parts: Parts, run_dir: Path) -> None:
    parts.model.save(run_dir / rundir.POLICY)
    if parts.module is not None:
        torch.save(parts.module.state_dict(), run_dir / rundir.CURIOSITY)
    if parts.schedule is not None:
        rundir.write_json(run_dir / rundir.QUESTIONS, parts.schedule.state_dict())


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

    SIGINT and SIGTERM stop it at the start of the next rollout with a checkpoint (within
    :func:`curiosity.stopping.grace_s`; a second signal stops it at once) and raise
    :class:`curiosity.stopping.Interrupted`; ``status.json`` is rewritten however it ends.
    Torch's threads, denormal flushing and distribution validation and the global generators,
    which the run sets, are restored when it returns or raises
    (:func:`curiosity.training.torch_scope.restored_globals`).

    Raises:
        FileExistsError, FileNotFoundError, ValueError: With one-line messages.
        LockedError: Another process is writing the run directory.
    """
    from curiosity.runs import writer_lock
    from curiosity.stopping import deferred_stop

    called = time.perf_counter()
    run_dir = Path(run_dir)
    # One writer per run directory: a second `ane train` (or --force) on it is refused at once.
    # SIGINT and SIGTERM stop the run at its next rollout, with a checkpoint (curiosity.stopping).
    # The process-wide torch settings and global seeds the run sets are given back afterwards.
    with writer_lock(run_dir), deferred_stop() as stop, restored_globals():
        return _train(config, run_dir, resume, force, progress, called, stop)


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
    parts: Parts,
    *,
    write: Callable[[dict[str, Any]], None],
    save: Callable[[dict[str, Any]], None],
    bar: Any,
    threads: int,
    counters: dict[str, Any] | None,
    stop: StopRequest | None = None,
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
        stop: The run's stop request (a checkpoint and a stop at the next rollout's start).
    """
    from curiosity.training import callbacks as cb

    # resolved(): its None defaults are filled in
    assert config.bonus is not None and config.n_epochs is not None
    assert config.aux_batch_size is not None
    bonus = config.bonus if config.uses_questions else 0.0
    reward = cb.IntrinsicReward(
        parts.module, bonus, config.int_coef, parts.normalizer, add_to_buffer=parts.critic is None
    )
    training = None
    if parts.module is not None:
        training = cb.TrainModule(parts.module, reward, config.n_epochs, config.aux_batch_size)
    metrics = _rollout_metrics(config, parts, write, reward, training, counters)
    checkpoints = cb.PeriodicCheckpoint(
        config.checkpoint_every,
        save=lambda: save(metrics.state_dict()),
        rollouts=lambda: metrics.rollouts,
        saved=None if counters is None else metrics.rollouts,  # a resumed run's checkpoint
    )
    callbacks: list[Any] = [checkpoints, reward]
    if stop is not None:
        from curiosity.training.stop import StopAtRolloutStart

        callbacks.insert(1, StopAtRolloutStart(stop, checkpoints, lambda: metrics.rollouts))
    returns = _returns_callback(config, parts, reward)
    if returns is not None:
        callbacks.append(returns)
    if training is not None:
        callbacks.append(training)
    callbacks += [metrics, cb.ProgressBar(bar, metrics)]
    if _collects_in_workers(config, parts):
        # first, so the curiosity updates at the rollout's end already get every thread
        callbacks.insert(0, cb.CollectionThreads(collect=1, update=threads))
    return callbacks, metrics


def _rollout_metrics(
    config: TrainConfig,
    parts: Parts,
    write: Callable[[dict[str, Any]], None],
    reward: Any,
    training: Any,
    counters: dict[str, Any] | None,
) -> RolloutMetrics:
    """The metrics callback, with a resumed run's ``counters``."""
    from curiosity.env.tasks import rung_rule
    from curiosity.training.callbacks import RolloutMetrics

    metrics = RolloutMetrics(
        write,
        reward,
        training,
        flip_env=parts.flip_env,
        min_cosine=rung_rule(config.rung)["ordering_min_cosine"],
    )
    if counters is not None:
        metrics.load_state_dict(counters)
    return metrics


def _returns_callback(config: TrainConfig, parts: Parts, reward: Any) -> Any:
    """What recomputes the returns after a rollout (None: SB3's own GAE stands)."""
    from curiosity.training import callbacks as cb

    assert config.n_epochs is not None and config.aux_batch_size is not None  # resolved()
    episodic = config.gae in ("episodic", "two-stream")  # two-stream's extrinsic stream
    if parts.critic is not None:  # two-stream GAE with an intrinsic reward
        return cb.TwoStreamReturns(parts.critic, reward, config.n_epochs, config.aux_batch_size)
    if reward.adds_reward or not episodic:
        return cb.RecomputeReturns(episodic)
    return None


def _collects_in_workers(config: TrainConfig, parts: Parts) -> bool:
    """Whether worker processes step some of the run's worlds (the batched env's pool)."""
    from curiosity.training.envs import base_vec_env

    if config.vec_env != "batched":
        return False
    return bool(cast("ClevrVecEnv", base_vec_env(parts.venv)).pool.shares[1:])


def _train(
    config: TrainConfig,
    run_dir: Path,
    resume: bool,
    force: bool,
    progress: bool,
    called: float,
    stop: StopRequest | None = None,
) -> dict[str, Any]:
    config, threads = _prepare(config, run_dir, resume, force)
    try:  # everything that can refuse the run (e.g. a VQA vocabulary) before anything is saved
        parts = Parts(config, run_dir)
    except BaseException:
        if not resume:
            shutil.rmtree(run_dir, ignore_errors=True)
        raise
    # From here the run directory changes: status.json is rewritten however this ends.
    status: dict[str, Any] = {"state": "running"}
    run = _Progress(checkpoint_timesteps(run_dir) if resume else 0)
    try:
        _write_run_files(config, run_dir, resume)
        _learn(config, parts, run, run_dir, resume, progress, threads, stop)
        status = {"state": "finished"}
    except KeyboardInterrupt:
        status = {"state": "interrupted", "note": "resume with --resume from the last checkpoint"}
        raise
    except Exception as error:
        status = {"state": "failed", "error": f"{type(error).__name__}: {error}"}
        raise
    finally:
        run.finish(parts, run_dir, status, called)
    return status


def _prepare(
    config: TrainConfig, run_dir: Path, resume: bool, force: bool
) -> tuple[TrainConfig, int]:
    """Check the run before anything is changed, set up torch, and prepare the directory;
    returns the resolved config and the number of torch threads."""
    if resume:
        rundir.prepare(run_dir, resume=resume, force=force)
    config = _resolve(config, run_dir, resume)
    change = rundir.rule_change(run_dir, config.task, config.rung) if resume else None
    if change:
        raise InputError(f"{run_dir} cannot be resumed: {change}; start a new run")
    if resume:  # before anything is changed: every file the run goes on from is readable
        check_resume_files(run_dir)
    threads = _set_up_torch(config)  # e.g. refuses a seed numpy cannot take
    if not resume:  # once the config is known to be valid: a refused run leaves no directory
        rundir.prepare(run_dir, resume=resume, force=force)
    return config, threads


def _write_run_files(config: TrainConfig, run_dir: Path, resume: bool) -> None:
    """``config.json``, and a new run's ``metadata.json`` (provenance, the task's rule, the
    digest of a learned answerer's checkpoint)."""
    from curiosity.env.tasks import task_rule
    from curiosity.provenance import provenance

    rundir.write_json(run_dir / rundir.CONFIG, json_config(config))
    if resume:
        return
    rule = task_rule(config.task, config.rung)
    meta = {**provenance(seed=config.seed), rundir.TASK_RULE: rule}
    if config.vqa_checkpoint and config.answers != "oracle":
        meta[rundir.VQA_SHA256] = rundir.file_sha256(config.vqa_checkpoint)
    rundir.write_json(run_dir / rundir.METADATA, meta)


def _learn(
    config: TrainConfig,
    parts: Parts,
    run: _Progress,
    run_dir: Path,
    resume: bool,
    progress: bool,
    threads: int,
    stop: StopRequest | None,
) -> None:
    """Restore a resumed run's checkpoint, train up to ``config.steps`` and save the last
    checkpoint (``run`` follows where it is)."""
    from stable_baselines3.common.callbacks import CallbackList
    from tqdm import tqdm

    run.bar = tqdm(
        total=config.steps,
        unit="step",
        disable=not progress,
        dynamic_ncols=True,
        desc=f"{config.method} {config.task}",
    )
    counters = restore_checkpoint(parts, run_dir) if resume else None
    run.restored, run.saved = True, int(parts.model.num_timesteps)
    run.bar.update(parts.model.num_timesteps)
    log_file = rundir.metrics_log(run_dir, truncate_after=run.saved if resume else None)
    callbacks, run.metrics = _callbacks(
        config,
        parts,
        write=log_file.append,
        save=lambda state: run.save(parts, state, run_dir),
        bar=run.bar,
        threads=threads,
        counters=counters,
        stop=stop,
    )
    remaining = config.steps - parts.model.num_timesteps
    if remaining > 0:
        parts.model.learn(
            total_timesteps=remaining,
            callback=CallbackList(callbacks),
            reset_num_timesteps=not resume,
        )
    run.save(parts, run.metrics.state_dict(), run_dir)


class _Progress:
    """Where a run is, for the ``status.json`` that every way out of :func:`_train` writes.

    Args:
        saved: Timesteps of the checkpoint the run continues from (0: a new run).
    """

    def __init__(self, saved: int) -> None:
        self.saved = saved
        self.restored = False  # the parts hold the run (a new one's, or the restored checkpoint)
        self.bar: Any = None
        self.metrics: RolloutMetrics | None = None

    def save(self, parts: Parts, counters: dict[str, Any], run_dir: Path) -> None:
        save_checkpoint(parts, counters, run_dir)
        self.saved = int(parts.model.num_timesteps)

    def finish(self, parts: Parts, run_dir: Path, status: dict[str, Any], called: float) -> None:
        """Write the outputs (a run that got going) and ``status.json``, close the envs."""
        if self.bar is not None:
            self.bar.close()
        try:
            if self.restored:  # else the policy in run_dir is still the checkpoint's
                _save_outputs(parts, run_dir)
        except Exception as error:
            if status["state"] in ("finished", "running"):
                status.clear()
                status.update(state="failed", error=f"{type(error).__name__}: {error}")
            raise
        finally:
            steps = int(parts.model.num_timesteps) if self.restored else self.saved
            status.update(timesteps=steps, checkpoint_timesteps=self.saved)
            if self.metrics is not None:
                status.update(rollouts=self.metrics.rollouts, wall_s=round(self.metrics.wall, 2))
                if self.metrics.started_at is not None:  # set-up before the first env step
                    status["startup_s"] = round(self.metrics.started_at - called, 2)
            try:
                rundir.write_json(run_dir / rundir.STATUS, status)
            except OSError:  # e.g. a full disk: no status.json rather than a stale one
                with contextlib.suppress(OSError):
                    (run_dir / rundir.STATUS).unlink()
                raise
            finally:
                parts.venv.close()
