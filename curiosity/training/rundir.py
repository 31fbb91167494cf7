"""The run directory of ``ane train``: what it holds, and how it is created and checked
(importable without torch, so ``ane report`` and ``ane sweep`` read runs without it).

How run directories are written and read is :mod:`curiosity.runs`, shared with ``ane
train-vqa``; ``write_json``, ``read_json`` and ``read_metrics`` are re-exported here.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
from typing import Any

from curiosity import runs
from curiosity.errors import InputError, NoSuchFileError
from curiosity.runs import CsvLog, compact, read_json, read_metrics, write_json

__all__ = [
    "METRIC_FIELDS",
    "metrics_log",
    "prepare",
    "read_json",
    "read_metrics",
    "rule_change",
    "write_json",
]

CONFIG = "config.json"
METADATA = "metadata.json"
METRICS = "metrics.csv"
STATUS = "status.json"
POLICY = "policy.zip"
CHECKPOINT = "checkpoint"
CHECKPOINT_MARKER = "state.json"
"""The file of ``checkpoint/`` written last: its presence marks a complete checkpoint."""
QUESTIONS = "questions.json"
"""The Ask & Explore question schedule (its pool and counts) of a run that asks questions."""
CURIOSITY = "curiosity.pt"
"""The weights of the ICM or RND module of a run that has one."""
TENSORBOARD = "tb"
"""The folder of the run's TensorBoard events."""
EVALUATION = "eval.json"
"""What ``ane evaluate`` measured of the run's policy."""

METRIC_FIELDS: tuple[str, ...] = (
    "timesteps",
    "rollout",
    "episodes",
    "ext_return_mean",
    "success_rate",
    "episode_length_mean",
    "int_reward_raw_mean",
    "int_reward_mean",
    "flips_per_step",
    "flips_per_question",
    "questions_retired",
    "questions_left",
    "pool_exhausted",
    "answer_accuracy",
    "flip_precision",
    "flip_recall",
    "module_loss",
    "x_span",
    "pair_distance",
    "ordered_pairs",
    "steps_per_s",
    "wall_s",
)
"""The columns of ``metrics.csv``, one row per rollout (see
:class:`curiosity.training.callbacks.RolloutMetrics`)."""

COUNTERS: tuple[str, ...] = ("timesteps", "rollout", "episodes")
"""The columns of :data:`METRIC_FIELDS` that count where the run is; the others are what it
measured (logged to TensorBoard as ``curiosity/NAME``)."""


def prepare(run_dir: Path, *, resume: bool, force: bool) -> None:
    """Create ``run_dir`` for a new run, or check it can be resumed.

    Raises:
        FileExistsError: A new run into a non-empty directory without ``force``.
        FileNotFoundError: ``resume`` without a resumable checkpoint.
        ValueError: ``resume`` of a run whose checkpoint is an older version's pickle.
    """
    runs.prepare(run_dir, resume=resume, force=force, check_resumable=_check_resumable)


def _check_resumable(run_dir: Path) -> None:
    if not (run_dir / CONFIG).is_file():
        raise NoSuchFileError(f"{run_dir} is not a run directory (no {CONFIG}); cannot resume")
    checkpoint = run_dir / CHECKPOINT
    if (checkpoint / "state.pkl").is_file() and not (checkpoint / CHECKPOINT_MARKER).is_file():
        raise InputError(
            f"{run_dir} was written by an older version (a pickled checkpoint, which is not "
            "loaded because unpickling a file can run code); start a new run"
        )
    if not (checkpoint / CHECKPOINT_MARKER).is_file():
        raise NoSuchFileError(f"{run_dir} has no checkpoint yet; cannot resume")


def metrics_log(run_dir: Path, truncate_after: int | None = None) -> CsvLog:
    """The run's ``metrics.csv`` (values to six significant digits, NaN as an empty cell).

    Args:
        run_dir: The run directory.
        truncate_after: Resuming from this many timesteps: later rows are dropped first.
    """
    return CsvLog(
        run_dir / METRICS,
        METRIC_FIELDS,
        step="timesteps",
        truncate_after=truncate_after,
        format=compact,
        reaches=True,  # one row per rollout: the rows must reach the checkpoint's step
    )


TASK_RULE = "task_rule"
"""The key of ``metadata.json`` holding :func:`curiosity.env.tasks.task_rule` of the run."""

VQA_SHA256 = "vqa_checkpoint_sha256"
"""The key of ``metadata.json`` holding the SHA-256 of the run's VQA checkpoint (learned
answers): the checkpoint's identity wherever the file lies (a sweep matches stored runs by it,
not by the path, which differs between clones)."""

DIGEST_CACHE_SIZE = 64
"""Files whose SHA-256 :func:`file_sha256` keeps (a sweep asks for its one VQA checkpoint's
once per run; the oldest are dropped first)."""


def file_sha256(path: str | Path | None) -> str | None:
    """SHA-256 (hex) of a file, None where there is no such file (cached by path, size and
    modification time: :data:`DIGEST_CACHE_SIZE` files at most)."""
    if not path:
        return None
    path = Path(path)
    try:
        stat = path.stat()
    except OSError:
        return None
    if not path.is_file():
        return None
    return _sha256(str(path.resolve()), stat.st_size, stat.st_mtime_ns)


@functools.lru_cache(maxsize=DIGEST_CACHE_SIZE)
def _sha256(path: str, size: int, mtime_ns: int) -> str:
    """The digest of the file at ``path``; ``size`` and ``mtime_ns`` only key the cache."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def vqa_digest(meta: Any, config: Any) -> str | None:
    """The VQA checkpoint digest a run recorded (its ``metadata.json``, ``meta``), else that of
    the file its ``config`` names if it is still there; None for neither (or oracle answers)."""
    recorded = meta.get(VQA_SHA256) if isinstance(meta, dict) else None
    if isinstance(recorded, str) and recorded:
        return recorded
    return file_sha256(config.get("vqa_checkpoint")) if isinstance(config, dict) else None


def vqa_sha256(run_dir: Path, config: dict[str, Any]) -> str | None:
    """:func:`vqa_digest` of the run in ``run_dir``, whose ``config.json`` the caller has read."""
    try:
        meta = read_json(run_dir / METADATA)
    except (FileNotFoundError, ValueError):
        meta = None
    return vqa_digest(meta, config)


def rule_change(run_dir: Path, task: str, rung: str) -> str | None:
    """How the task rule a run was trained under differs from this version's rule for its
    task and rung (None: the same, or a run that recorded none).

    Raises:
        ValueError: An unknown rung.
    """
    from curiosity.env.tasks import task_rule_change

    try:
        meta = read_json(run_dir / METADATA)
    except (FileNotFoundError, ValueError):
        return None
    return task_rule_change(meta.get(TASK_RULE) if isinstance(meta, dict) else None, task, rung)
