"""The training loop of ``ane train-vqa``: batches of whole frames in a seeded order per epoch,
the learning-rate schedule, the training step, and the evaluation on the validation split that
logs a metrics row, keeps the best checkpoint and decides early stopping.

The run's set-up (datasets, model, optimizer, the run folder, resuming) is
:mod:`vqa.training.train`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader

from curiosity.runs import Board
from vqa.dataset.torch_data import FrameQADataset, collate_frames
from vqa.model import CnnLstm
from vqa.model.relational import RelationalHead
from vqa.training.checkpoint import save_checkpoint
from vqa.training.config import TrainConfig
from vqa.training.rundir import BEST, LAST
from vqa.training.state import RunState

log = logging.getLogger("vqa.train")

METRIC_FIELDS: tuple[str, ...] = (
    "epoch",
    "step",
    "frames_seen",
    "rows_seen",
    "train_time_s",
    "train_loss",
    "train_acc",
    "val_loss",
    "val_acc",
    "lr",
    "train_rows_per_s",
    "eval_time_s",
    "best_val_acc",
)
"""The columns of ``metrics.csv`` (one row per evaluation; also the checkpoints' ``history``)."""

BOARD_FIELDS: tuple[str, ...] = (
    "train_loss",
    "train_acc",
    "val_loss",
    "val_acc",
    "train_rows_per_s",
)
"""The columns of a row logged to TensorBoard (``train_loss`` as ``train/loss``, ...)."""


def epoch_batches(frames: int, batch_frames: int, seed: int, epoch: int) -> list[list[int]]:
    """The frame order of one epoch, in batches: a permutation seeded by ``(seed, epoch)``."""
    generator = torch.Generator().manual_seed((seed * 1_000_003 + epoch * 7919) % 2**63)
    order = torch.randperm(frames, generator=generator).tolist()
    return [order[i : i + batch_frames] for i in range(0, frames, batch_frames)]


def learning_rate(config: TrainConfig, step: int, total_steps: int) -> float:
    """The learning rate of training step ``step`` (0-based) of ``total_steps``.

    Example:
        >>> config = TrainConfig(data="d.h5", out="run", lr=1e-3, lr_schedule="cosine")
        >>> learning_rate(config, 0, 10), learning_rate(config, 5, 10)
        (0.001, 0.0005)
    """
    if config.lr_schedule == "constant":
        return config.lr
    return config.lr * 0.5 * (1.0 + math.cos(math.pi * min(step / total_steps, 1.0)))


def _seed_worker(worker_id: int) -> None:  # DataLoader workers only read; seed them anyway
    import random

    import numpy as np

    seed = torch.initial_seed() % 2**32
    np.random.seed(seed)
    random.seed(seed)


def _autocast(config: TrainConfig, device: torch.device) -> Any:
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=config.amp == "bf16")


@dataclass(frozen=True)
class Trainee:
    """What a run trains: the model, its optimizer and where they are."""

    model: CnnLstm
    """The model being trained."""
    optimizer: torch.optim.Optimizer
    """Its optimizer."""
    device: torch.device
    """Where the model is."""


@dataclass(frozen=True)
class Frames:
    """The frames a run reads."""

    train: FrameQADataset
    """The training frames."""
    val: Any
    """The validation frames evaluated (all or the first ``val_frames``; a dataset of frames)."""


@dataclass(frozen=True)
class RunOutput:
    """Where a run's results go."""

    out: Path
    """The run folder (``best.pt``, ``last.pt``)."""
    board: Board
    """The TensorBoard scalars."""
    write: Callable[[dict[str, Any]], None]
    """Receives each evaluation's metrics row (the ``metrics.csv`` log's ``append``)."""
    common: dict[str, Any]
    """What every checkpoint holds besides weights, metrics and provenance."""
    show_progress: bool = True
    """Show a progress bar."""
    on_eval: Callable[[dict[str, Any]], None] | None = None
    """Called with each evaluation's metrics row."""


class TrainLoop:
    """The training loop's state and steps.

    Args:
        config: The run.
        trainee: The model, its optimizer and device.
        frames: The training and validation frames.
        state: Where the run is; updated in place and saved in ``last.pt``.
        output: The run folder, the logs and the checkpoints' common part.
    """

    def __init__(
        self,
        config: TrainConfig,
        trainee: Trainee,
        frames: Frames,
        state: RunState,
        output: RunOutput,
    ) -> None:
        self.config, self.state, self.output = config, state, output
        self.model, self.optimizer, self.device = trainee.model, trainee.optimizer, trainee.device
        self.train_set, self.val_set = frames.train, frames.val
        self.running = {"loss": 0.0, "correct": 0, "rows": 0}
        batches = (len(self.train_set) + config.batch_frames - 1) // config.batch_frames
        self.total_steps = config.epochs * batches
        self.parse_targets: torch.Tensor | None = None
        if config.aux_parse:
            from vqa.model.relational import parse_targets

            programs = self.train_set.question_programs()
            self.parse_targets = torch.from_numpy(np.stack([parse_targets(p) for p in programs]))

    def learning_rate(self, step: int) -> float:
        """The learning rate of training step ``step`` (0-based)."""
        return learning_rate(self.config, step, self.total_steps)

    def run(self, start: float) -> str:
        """Train until the epochs, the time limit or early stopping end the run (``start``:
        ``perf_counter()`` when this invocation started); returns which of them did."""
        from tqdm import tqdm

        bar = tqdm(
            total=self.total_steps,
            initial=self.state.step,
            unit="batch",
            disable=not self.output.show_progress,
            dynamic_ncols=True,
            desc="train-vqa",
        )
        try:
            return self._epochs(start, bar)
        finally:
            bar.close()

    def _epochs(self, start: float, bar: Any) -> str:
        c, s = self.config, self.state
        while s.epoch < c.epochs:
            batches = epoch_batches(len(self.train_set), c.batch_frames, c.seed, s.epoch)
            loader = DataLoader(
                self.train_set,
                batch_sampler=batches[s.batch :],
                num_workers=c.workers,
                collate_fn=collate_frames,
                worker_init_fn=_seed_worker,
            )
            for batch in loader:
                self._step(batch)
                s.batch += 1
                bar.update(1)
                if s.step % 10 == 0:
                    bar.set_postfix(
                        loss=f"{self._avg('loss'):.3f}",
                        acc=f"{self._avg('correct'):.3f}",
                        best=f"{max(s.best_val_acc, 0):.4f}",
                    )
                if c.eval_every and s.step % c.eval_every == 0 and self._evaluate():
                    return "early_stopping"
                if c.time_limit_s is not None and time.perf_counter() - start > c.time_limit_s:
                    if self.running["rows"] and self._evaluate():
                        return "early_stopping"
                    self.save_last()
                    return "time_limit"
            s.epoch += 1
            s.batch = 0
            if not c.eval_every and self._evaluate():
                return "early_stopping"
        if self.running["rows"] and self._evaluate():
            return "early_stopping"
        return "epochs"

    def _avg(self, key: str) -> float:
        return self.running[key] / max(self.running["rows"], 1)

    def _step(self, batch: dict[str, torch.Tensor]) -> None:
        t0 = time.perf_counter()
        model, device = self.model, self.device
        model.train()
        images = batch["image"].to(device, non_blocking=True)
        tokens = batch["tokens"].to(device, non_blocking=True)
        answers = batch["answer"].to(device, non_blocking=True)
        with _autocast(self.config, device):
            features = model.encode_images(images)
            questions = model.encode_questions(tokens)
            logits = model.classify(features, questions, batch["row_image"].to(device))
        for group in self.optimizer.param_groups:
            group["lr"] = self.learning_rate(self.state.step)
        loss = F.cross_entropy(logits.float(), answers)
        if self.config.aux_positions:
            predicted = model.predict_positions(features.float())
            target = batch["positions"].to(device).flatten(1)
            loss = loss + self.config.aux_positions * F.mse_loss(predicted.float(), target)
            if model.refiner is not None:  # the refined positions, under the same loss
                refined = model.classifier_positions(features.float())
                loss = loss + self.config.aux_positions * F.mse_loss(refined.float(), target)
        if self.parse_targets is not None:
            assert isinstance(model.classifier, RelationalHead)  # checked by the config
            targets = self.parse_targets[batch["question"]].to(device)
            loss = loss + self.config.aux_parse * model.classifier.parse_loss(questions, targets)
        if self.config.aux_relations:  # needs fusion relational, so aux_positions: target is set
            assert isinstance(model.classifier, RelationalHead)  # checked by the config
            loss = loss + self.config.aux_relations * model.classifier.relation_loss(target)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        rows = int(answers.numel())
        self.running["loss"] += float(loss.detach()) * rows
        self.running["correct"] += int((logits.argmax(1) == answers).sum())
        self.running["rows"] += rows
        s = self.state
        s.step += 1
        s.rows_seen += rows
        s.frames_seen += int(images.shape[0])
        s.train_time_s += time.perf_counter() - t0
        if s.step % self.config.log_every == 0:
            self.output.board.scalar("train/loss", float(loss.detach()), s.step)

    def _evaluate(self) -> bool:
        """Validate, log, keep the best; True when early stopping says stop."""
        from vqa.evaluation.evaluate import predict_rows

        c, s = self.config, self.state
        t0 = time.perf_counter()
        result = predict_rows(self.model, self.val_set, batch_frames=256, device=self.device)
        val_acc = float((result["pred"] == result["answer"]).mean())
        row = {
            "epoch": s.epoch,
            "step": s.step,
            "frames_seen": s.frames_seen,
            "rows_seen": s.rows_seen,
            "train_time_s": round(s.train_time_s, 2),
            "train_loss": round(self._avg("loss"), 5),
            "train_acc": round(self._avg("correct"), 5),
            "val_loss": round(result["loss"], 5),
            "val_acc": round(val_acc, 5),
            "lr": self.learning_rate(max(s.step - 1, 0)),
            "train_rows_per_s": round(s.rows_seen / max(s.train_time_s, 1e-9), 1),
            "eval_time_s": round(time.perf_counter() - t0, 2),
        }
        self.running = {"loss": 0.0, "correct": 0, "rows": 0}
        for key in BOARD_FIELDS:
            self.output.board.scalar(key.replace("_", "/", 1), row[key], s.step)
        improved = s.improve(val_acc)
        row["best_val_acc"] = round(s.best_val_acc, 5)
        s.history.append(row)
        if improved:
            save_checkpoint(self.output.out / BEST, self._payload())
        self.save_last()
        self.output.write(row)
        log.debug("eval %s", row)
        if self.output.on_eval is not None:
            self.output.on_eval(row)
        return bool(c.patience and s.evals_since_best >= c.patience)

    def _payload(self) -> dict[str, Any]:
        from curiosity.provenance import provenance

        s = self.state
        metrics = {
            "best_val_acc": s.best_val_acc,
            "best_epoch": s.best_epoch,
            "best_step": s.best_step,
            "history": list(s.history),
        }
        return {
            **self.output.common,
            "state_dict": self.model.state_dict(),
            "metrics": metrics,
            "provenance": provenance(),
        }

    def save_last(self) -> None:
        """Write ``last.pt``: the weights, the optimizer, the torch RNG and where the run is,
        from which ``--resume`` continues exactly."""
        payload = self._payload()
        payload["resume"] = {
            **self.state.to_dict(),
            "optimizer": self.optimizer.state_dict(),
            "rng_torch": torch.get_rng_state(),
        }
        save_checkpoint(self.output.out / LAST, payload)
