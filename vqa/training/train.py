"""Training the CNN+LSTM VQA model on a dataset file (``ane train-vqa``).

Adam on cross-entropy, batches of whole frames (every row of the chosen frames), evaluation on
the validation split every ``eval_every`` steps (or once per epoch), the best checkpoint kept,
early stopping on validation accuracy, and a run folder::

    NAME/config.json    the TrainConfig
    NAME/best.pt        the best-validation checkpoint (see vqa.training.checkpoint)
    NAME/last.pt        the latest state, with optimizer and position, for --resume
    NAME/metrics.csv    one line per evaluation
    NAME/tb/            TensorBoard events
    NAME/metadata.json  the summary, written at the end

(their names: :mod:`vqa.training.rundir`).

Reproducibility: the one seed fixes the weight initialisation (torch's global generator) and
the frame order (epoch e is a permutation drawn from a generator seeded by ``(seed, e)``), and
DataLoader workers only read, so two CPU runs with the same config and thread count give
identical weights; a run resumed from ``last.pt`` continues exactly where it stopped.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from curiosity import runs
from curiosity.errors import InputError, NoSuchFileError
from curiosity.io import make_parent
from vqa.dataset.torch_data import FrameQADataset
from vqa.model import CnnLstm, count_parameters
from vqa.training.checkpoint import dataset_identity, load_checkpoint, model_from_checkpoint
from vqa.training.config import RECIPES, TrainConfig
from vqa.training.loop import METRIC_FIELDS, Frames, RunOutput, Trainee, TrainLoop, epoch_batches
from vqa.training.rundir import BOARD, CHECKPOINTS, CONFIG, LAST, METADATA, METRICS, RUN_FILES
from vqa.training.state import RunState
from vqa.vocab import Vocabulary

__all__ = ["RECIPES", "RESUME_MAY_CHANGE", "TrainConfig", "epoch_batches", "train"]

RESUME_MAY_CHANGE = frozenset(
    {
        "epochs",
        "time_limit_s",
        "patience",
        "threads",
        "workers",
        "preload",
        "device",
        "log_every",
        "out",
    }
)
"""Config fields a resumed run may change; the others must equal the stored run's."""


def _check_resumable(out: Path) -> None:
    if not (out / LAST).exists():
        raise NoSuchFileError(f"cannot resume: {out / LAST} does not exist")


def _check_resume(config: TrainConfig, stored: dict[str, Any]) -> None:
    stored_config = TrainConfig.from_dict(stored["train_config"]).to_dict()
    changed = [
        k
        for k, v in config.to_dict().items()
        if k not in RESUME_MAY_CHANGE and stored_config.get(k) != v
    ]
    if changed:
        raise InputError(
            "cannot resume with a different "
            + ", ".join(f"{k} ({stored_config[k]!r} -> {config.to_dict()[k]!r})" for k in changed)
        )


def train(
    config: TrainConfig,
    *,
    resume: bool = False,
    force: bool = False,
    show_progress: bool = True,
    on_eval: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Train, keep the best checkpoint and return the run summary (also in metadata.json).

    Args:
        config: The run.
        resume: Continue from ``out/last.pt`` (the config must match the stored one except for
            :data:`RESUME_MAY_CHANGE`).
        force: Replace an existing run in ``out``.
        show_progress: Show a progress bar.
        on_eval: Called with each evaluation's metrics row.

    Raises:
        FileExistsError: ``out`` holds a run and neither ``resume`` nor ``force`` is set.
        CommandError: Bad config, a dataset without the split or families, a resume mismatch
            (the :mod:`curiosity.errors` family; a ``ValueError`` or ``OSError`` as well).
    """
    out = Path(config.out)
    created = not out.exists()
    if not resume:
        make_parent(out)  # a file in the way: one line naming it
    runs.prepare(
        out,
        resume=resume,
        force=force,
        check_resumable=_check_resumable,
        files=RUN_FILES,
        folders=(BOARD,),
    )
    try:
        return _train(config, out, resume, show_progress, on_eval)
    except BaseException:
        # A run that failed before its first checkpoint leaves no folder it created behind.
        if created and not any((out / name).exists() for name in CHECKPOINTS):
            shutil.rmtree(out, ignore_errors=True)
        raise


def _datasets(config: TrainConfig) -> tuple[FrameQADataset, Any]:
    """The training split and the validation frames evaluated (the first ``val_frames`` of the
    validation split, or all of it).

    Raises:
        InputError: A split has no frames with rows of the chosen families.
    """
    train_set = FrameQADataset(
        config.data, split="train", families=config.families, preload=config.preload
    )
    val_set = FrameQADataset(
        config.data, split="val", families=config.families, preload=config.preload
    )
    for name, subset in (("train", train_set), ("validation", val_set)):
        if len(subset) == 0:
            raise InputError(
                f"{config.data} has no {name} frames with rows of {config.families or 'any family'}"
            )
    val_rows: Any = val_set
    if config.val_frames is not None and config.val_frames < len(val_set):
        val_rows = torch.utils.data.Subset(val_set, range(config.val_frames))
    return train_set, val_rows


def _train(
    config: TrainConfig,
    out: Path,
    resume: bool,
    show_progress: bool,
    on_eval: Callable[[dict[str, Any]], None] | None,
) -> dict[str, Any]:
    from curiosity.provenance import provenance, usable_cpus

    device = torch.device(config.device)
    torch.set_num_threads(config.threads or usable_cpus())
    stored = load_checkpoint(out / LAST) if resume else None
    if stored is not None:
        _check_resume(config, stored)

    train_set, val_rows = _datasets(config)
    vocab = Vocabulary.from_json(train_set.vocab_json)
    identity = dataset_identity(config.data)
    if stored is not None and stored["dataset"]["config"] != identity["config"]:
        raise InputError(f"cannot resume: {config.data} is not the dataset the run was trained on")

    trainee, kwargs = _trainee(config, stored, len(vocab), train_set, device)
    state = _state(stored, trainee.optimizer)
    if stored is None:
        runs.write_json(out / CONFIG, config.to_dict(), sort_keys=False)
    common = {
        "model_kwargs": kwargs,
        "vocab": json.loads(vocab.to_json()),
        "train_config": config.to_dict(),
        "dataset": identity,
    }
    resumed_at = state.step if stored is not None else None
    board = runs.Board(out / BOARD, purge_step=resumed_at)
    # one row per evaluation, appended; a resumed run first drops the rows after its last.pt
    log_file = runs.CsvLog(out / METRICS, METRIC_FIELDS, step="step", truncate_after=resumed_at)
    output = RunOutput(out, board, log_file.append, common, show_progress, on_eval)
    frames = Frames(train_set, val_rows)
    loop = TrainLoop(config, trainee, frames, state, output)
    start = time.perf_counter()
    try:
        stop_reason = loop.run(start)
    except KeyboardInterrupt:
        loop.save_last()
        board.close()
        raise
    board.close()
    wall_time_s = round(time.perf_counter() - start, 2)
    summary = _summary(out, stop_reason, state, wall_time_s, frames, trainee.model, common)
    summary["provenance"] = provenance()
    runs.write_json(out / METADATA, summary, sort_keys=False)
    return summary


def _summary(
    out: Path,
    stop_reason: str,
    state: RunState,
    wall_time_s: float,
    frames: Frames,
    model: torch.nn.Module,
    common: dict[str, Any],
) -> dict[str, Any]:
    """The run's summary (``metadata.json``) but its provenance: why and where it stopped, how
    fast it trained, its frames and model, and the checkpoints' ``model_kwargs``,
    ``train_config`` and ``dataset`` (of ``common``)."""
    return {
        "run": str(out),
        "stop_reason": stop_reason,
        **_progress(state, wall_time_s),
        "train_frames": len(frames.train),
        "train_rows": frames.train.num_rows,
        "val_frames": len(frames.val),
        "parameters": count_parameters(model),
        "threads": torch.get_num_threads(),
        "model_kwargs": common["model_kwargs"],
        "train_config": common["train_config"],
        "dataset": common["dataset"],
    }


def _trainee(
    config: TrainConfig,
    stored: dict[str, Any] | None,
    vocab_size: int,
    train_set: FrameQADataset,
    device: torch.device,
) -> tuple[Trainee, dict[str, Any]]:
    """The model (seeded, or the stored one of a resumed run), its Adam and its flat arguments
    (what the checkpoints store)."""
    torch.manual_seed(config.seed)
    kwargs = config.model_kwargs(vocab_size, train_set.resolution, train_set.objects)
    if stored is not None:
        model = model_from_checkpoint(stored, device)
        kwargs = dict(stored["model_kwargs"])
    else:
        model = CnnLstm(**kwargs).to(device)
    # fused: PyTorch's default (foreach) Adam is many times slower on CPU here
    optimizer = torch.optim.Adam(
        model.parameters(), lr=config.lr, weight_decay=config.weight_decay, fused=True
    )
    return Trainee(model, optimizer, device), kwargs


def _state(stored: dict[str, Any] | None, optimizer: torch.optim.Optimizer) -> RunState:
    """A new run's state, or a resumed one's (with its optimizer state and torch RNG)."""
    if stored is None:
        return RunState()
    resume_state = stored["resume"]
    optimizer.load_state_dict(resume_state["optimizer"])
    torch.set_rng_state(resume_state["rng_torch"])
    return RunState.from_dict(resume_state)


def _progress(state: RunState, wall_time_s: float) -> dict[str, Any]:
    """The summary's account of where the run ended and how fast it trained."""
    seconds = max(state.train_time_s, 1e-9)
    return {
        "epochs_done": state.epoch,
        "steps": state.step,
        "best_val_acc": state.best_val_acc,
        "best_epoch": state.best_epoch,
        "best_step": state.best_step,
        "train_time_s": round(state.train_time_s, 2),
        "wall_time_s": wall_time_s,
        "train_rows_per_s": round(state.rows_seen / seconds, 1),
        "train_frames_per_s": round(state.frames_seen / seconds, 2),
        "rows_seen": state.rows_seen,
        "frames_seen": state.frames_seen,
    }
