"""Training the CNN+LSTM VQA model on a dataset file (``ane train-vqa``).

Adam on cross-entropy, batches of whole frames (every row of the chosen frames), evaluation on
the validation split every ``eval_every`` steps (or once per epoch), the best checkpoint kept,
early stopping on validation accuracy, and a run folder::

    NAME/config.json    the TrainConfig
    NAME/best.pt        the best-validation checkpoint (see vqa.checkpoint)
    NAME/last.pt        the latest state, with optimizer and position, for --resume
    NAME/metrics.csv    one line per evaluation
    NAME/tb/            TensorBoard events
    NAME/metadata.json  the summary, written at the end

Reproducibility: the one seed fixes the weight initialisation (torch's global generator) and
the frame order (epoch e is a permutation drawn from a generator seeded by ``(seed, e)``), and
DataLoader workers only read, so two CPU runs with the same config and thread count give
identical weights; a run resumed from ``last.pt`` continues exactly where it stopped.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader

from vqa.checkpoint import (
    dataset_identity,
    load_checkpoint,
    model_from_checkpoint,
    save_checkpoint,
)
from vqa.config import RECIPES, TrainConfig
from vqa.dataset.torch_data import FrameQADataset, collate_frames
from vqa.model import CnnLstm, count_parameters
from vqa.vocab import Vocabulary

__all__ = ["RECIPES", "TrainConfig", "train"]

log = logging.getLogger("vqa.train")

RUN_FILES = ("best.pt", "last.pt", "config.json", "metrics.csv", "metadata.json")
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


def epoch_batches(frames: int, batch_frames: int, seed: int, epoch: int) -> list[list[int]]:
    """The frame order of one epoch, in batches: a permutation seeded by ``(seed, epoch)``."""
    generator = torch.Generator().manual_seed((seed * 1_000_003 + epoch * 7919) % 2**63)
    order = torch.randperm(frames, generator=generator).tolist()
    return [order[i : i + batch_frames] for i in range(0, frames, batch_frames)]


def _seed_worker(worker_id: int) -> None:  # DataLoader workers only read; seed them anyway
    import random

    import numpy as np

    seed = torch.initial_seed() % 2**32
    np.random.seed(seed)
    random.seed(seed)


def _autocast(config: TrainConfig, device: torch.device) -> Any:
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=config.amp == "bf16")


def _prepare_run_dir(out: Path, resume: bool, force: bool) -> None:
    existing = [name for name in RUN_FILES if (out / name).exists()]
    if resume:
        if not (out / "last.pt").exists():
            raise FileNotFoundError(f"cannot resume: {out / 'last.pt'} does not exist")
        return
    if existing and not force:
        raise FileExistsError(
            f"{out} already holds a training run ({', '.join(existing)}); pass --force to "
            "replace it or --resume to continue it"
        )
    for name in existing:
        (out / name).unlink()
    shutil.rmtree(out / "tb", ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)


def _write_text(path: Path, text: str) -> None:
    from curiosity.io.atomic import atomic_output

    with atomic_output(path) as tmp:
        tmp.write_text(text)


def _write_csv(path: Path, history: list[dict[str, Any]]) -> None:
    buffer = io.StringIO()
    if history:
        writer = csv.DictWriter(buffer, fieldnames=list(history[0]))
        writer.writeheader()
        writer.writerows(history)
    _write_text(path, buffer.getvalue())


class _Board:
    """TensorBoard writer, or nothing when tensorboard is not installed."""

    def __init__(self, folder: Path, purge_step: int | None) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.writer: Any = SummaryWriter(str(folder), purge_step=purge_step)
        except ImportError:  # pragma: no cover - tensorboard is a dependency
            log.warning("tensorboard is not installed; no TensorBoard logs")
            self.writer = None

    def scalar(self, tag: str, value: float, step: int) -> None:
        if self.writer is not None:
            self.writer.add_scalar(tag, value, step)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def _check_resume(config: TrainConfig, stored: dict[str, Any]) -> None:
    stored_config = TrainConfig.from_dict(stored["train_config"]).to_dict()
    changed = [k for k, v in config.to_dict().items()
               if k not in RESUME_MAY_CHANGE and stored_config.get(k) != v]  # fmt: skip
    if changed:
        raise ValueError(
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
        ValueError: Bad config, a dataset without the split or families, a resume mismatch.
    """
    out = Path(config.out)
    created = not out.exists()
    _prepare_run_dir(out, resume, force)
    try:
        return _train(config, out, resume, show_progress, on_eval)
    except BaseException:
        # A run that failed before its first checkpoint leaves no folder it created behind.
        if created and not any((out / name).exists() for name in ("last.pt", "best.pt")):
            shutil.rmtree(out, ignore_errors=True)
        raise


def _train(config: TrainConfig, out: Path, resume: bool, show_progress: bool,
           on_eval: Callable[[dict[str, Any]], None] | None) -> dict[str, Any]:  # fmt: skip
    from curiosity.provenance import provenance

    device = torch.device(config.device)
    torch.set_num_threads(config.threads or os.cpu_count() or 1)
    stored = load_checkpoint(out / "last.pt") if resume else None
    if stored is not None:
        _check_resume(config, stored)

    train_set = FrameQADataset(
        config.data, split="train", families=config.families, preload=config.preload
    )
    val_set = FrameQADataset(
        config.data, split="val", families=config.families, preload=config.preload
    )
    for name, subset in (("train", train_set), ("validation", val_set)):
        if len(subset) == 0:
            raise ValueError(f"{config.data} has no {name} frames with rows of "
                             f"{config.families or 'any family'}")  # fmt: skip
    vocab = Vocabulary.from_json(train_set.vocab_json)
    identity = dataset_identity(config.data)
    if stored is not None and stored["dataset"]["config"] != identity["config"]:
        raise ValueError(f"cannot resume: {config.data} is not the dataset the run was trained on")
    val_rows = val_set
    if config.val_frames is not None and config.val_frames < len(val_set):
        val_rows = torch.utils.data.Subset(val_set, range(config.val_frames))  # type: ignore[assignment]

    torch.manual_seed(config.seed)
    kwargs = config.model_kwargs(len(vocab), train_set.resolution, train_set.objects)
    if stored is not None:
        model = model_from_checkpoint(stored, device)
        kwargs = dict(stored["model_kwargs"])
    else:
        model = CnnLstm(**kwargs).to(device)
    # fused: PyTorch's default (foreach) Adam is many times slower on CPU here
    optimizer = torch.optim.Adam(
        model.parameters(), lr=config.lr, weight_decay=config.weight_decay, fused=True
    )
    state: dict[str, Any] = {"epoch": 0, "batch": 0, "step": 0, "best_val_acc": -1.0,
                             "best_step": -1, "best_epoch": -1, "evals_since_best": 0,
                             "train_time_s": 0.0, "rows_seen": 0, "frames_seen": 0,
                             "history": []}  # fmt: skip
    if stored is not None:
        resume_state = stored["resume"]
        optimizer.load_state_dict(resume_state["optimizer"])
        torch.set_rng_state(resume_state["rng_torch"])
        state.update({k: resume_state[k] for k in state})
    else:
        _write_text(out / "config.json", json.dumps(config.to_dict(), indent=2) + "\n")

    common = {"model_kwargs": kwargs, "vocab": json.loads(vocab.to_json()),
              "train_config": config.to_dict(), "dataset": identity}  # fmt: skip
    board = _Board(out / "tb", purge_step=state["step"] if stored is not None else None)
    loop = _Loop(config, model, optimizer, device, train_set, val_rows, state, board, common,
                 out, show_progress, on_eval)  # fmt: skip
    start = time.perf_counter()
    try:
        stop_reason = loop.run(start)
    except KeyboardInterrupt:
        loop.save_last()
        board.close()
        raise
    board.close()
    best = state["best_val_acc"]
    summary = {
        "run": str(out), "stop_reason": stop_reason, "epochs_done": state["epoch"],
        "steps": state["step"], "best_val_acc": best, "best_epoch": state["best_epoch"],
        "best_step": state["best_step"], "train_time_s": round(state["train_time_s"], 2),
        "wall_time_s": round(time.perf_counter() - start, 2),
        "train_rows_per_s": round(state["rows_seen"] / max(state["train_time_s"], 1e-9), 1),
        "train_frames_per_s": round(state["frames_seen"] / max(state["train_time_s"], 1e-9), 2),
        "rows_seen": state["rows_seen"], "frames_seen": state["frames_seen"],
        "train_frames": len(train_set), "train_rows": train_set.num_rows,
        "val_frames": len(val_rows), "parameters": count_parameters(model),
        "threads": torch.get_num_threads(), "model_kwargs": kwargs,
        "train_config": config.to_dict(), "dataset": identity, "provenance": provenance(),
    }  # fmt: skip
    _write_text(out / "metadata.json", json.dumps(summary, indent=2) + "\n")
    return summary


class _Loop:
    """The training loop's state and steps (split out of :func:`train` for readability)."""

    def __init__(
        self,
        config: TrainConfig,
        model: CnnLstm,
        optimizer: torch.optim.Optimizer,
        device: torch.device,
        train_set: FrameQADataset,
        val_set: Any,
        state: dict[str, Any],
        board: _Board,
        common: dict[str, Any],
        out: Path,
        show_progress: bool,
        on_eval: Callable[[dict[str, Any]], None] | None,
    ) -> None:
        self.config, self.model, self.optimizer, self.device = config, model, optimizer, device
        self.train_set, self.val_set, self.state, self.board = train_set, val_set, state, board
        self.common, self.out, self.show_progress, self.on_eval = (
            common,
            out,
            show_progress,
            on_eval,
        )
        self.running = {"loss": 0.0, "correct": 0, "rows": 0}
        batches = (len(train_set) + config.batch_frames - 1) // config.batch_frames
        self.total_steps = config.epochs * batches

    def learning_rate(self, step: int) -> float:
        """The learning rate of training step ``step`` (0-based)."""
        c = self.config
        if c.lr_schedule == "constant":
            return c.lr
        return c.lr * 0.5 * (1.0 + math.cos(math.pi * min(step / self.total_steps, 1.0)))

    def run(self, start: float) -> str:
        from tqdm import tqdm

        c, s = self.config, self.state
        total = c.epochs * ((len(self.train_set) + c.batch_frames - 1) // c.batch_frames)
        bar = tqdm(total=total, initial=s["step"], unit="batch", disable=not self.show_progress,
                   dynamic_ncols=True, desc="train-vqa")  # fmt: skip
        try:
            while s["epoch"] < c.epochs:
                batches = epoch_batches(len(self.train_set), c.batch_frames, c.seed, s["epoch"])
                loader = DataLoader(
                    self.train_set, batch_sampler=batches[s["batch"]:], num_workers=c.workers,
                    collate_fn=collate_frames, worker_init_fn=_seed_worker,
                )  # fmt: skip
                for batch in loader:
                    self._step(batch)
                    s["batch"] += 1
                    bar.update(1)
                    if s["step"] % 10 == 0:
                        bar.set_postfix(loss=f"{self._avg('loss'):.3f}",
                                        acc=f"{self._avg('correct'):.3f}",
                                        best=f"{max(s['best_val_acc'], 0):.4f}")  # fmt: skip
                    if c.eval_every and s["step"] % c.eval_every == 0 and self._evaluate():
                        return "early_stopping"
                    if c.time_limit_s is not None and time.perf_counter() - start > c.time_limit_s:
                        if self.running["rows"] and self._evaluate():
                            return "early_stopping"
                        self.save_last()
                        return "time_limit"
                s["epoch"] += 1
                s["batch"] = 0
                if not c.eval_every and self._evaluate():
                    return "early_stopping"
            if self.running["rows"] and self._evaluate():
                return "early_stopping"
            return "epochs"
        finally:
            bar.close()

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
            logits = model.classify(
                features, model.encode_questions(tokens), batch["row_image"].to(device)
            )
        for group in self.optimizer.param_groups:
            group["lr"] = self.learning_rate(self.state["step"])
        loss = F.cross_entropy(logits.float(), answers)
        if self.config.aux_positions:
            predicted = model.predict_positions(features.float())
            target = batch["positions"].to(device).flatten(1)
            loss = loss + self.config.aux_positions * F.mse_loss(predicted.float(), target)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        rows = int(answers.numel())
        self.running["loss"] += float(loss.detach()) * rows
        self.running["correct"] += int((logits.argmax(1) == answers).sum())
        self.running["rows"] += rows
        s = self.state
        s["step"] += 1
        s["rows_seen"] += rows
        s["frames_seen"] += int(images.shape[0])
        s["train_time_s"] += time.perf_counter() - t0
        if s["step"] % self.config.log_every == 0:
            self.board.scalar("train/loss", float(loss.detach()), s["step"])

    def _evaluate(self) -> bool:
        """Validate, log, keep the best; True when early stopping says stop."""
        from vqa.evaluate import predict_rows

        c, s = self.config, self.state
        t0 = time.perf_counter()
        result = predict_rows(self.model, self.val_set, batch_frames=256, device=self.device)
        val_acc = float((result["pred"] == result["answer"]).mean())
        row = {
            "epoch": s["epoch"], "step": s["step"], "frames_seen": s["frames_seen"],
            "rows_seen": s["rows_seen"], "train_time_s": round(s["train_time_s"], 2),
            "train_loss": round(self._avg("loss"), 5), "train_acc": round(self._avg("correct"), 5),
            "val_loss": round(result["loss"], 5), "val_acc": round(val_acc, 5),
            "lr": self.learning_rate(max(s["step"] - 1, 0)),
            "train_rows_per_s": round(s["rows_seen"] / max(s["train_time_s"], 1e-9), 1),
            "eval_time_s": round(time.perf_counter() - t0, 2),
        }  # fmt: skip
        self.running = {"loss": 0.0, "correct": 0, "rows": 0}
        for key in ("train_loss", "train_acc", "val_loss", "val_acc", "train_rows_per_s"):
            self.board.scalar(key.replace("_", "/", 1), row[key], s["step"])
        improved = val_acc > s["best_val_acc"]
        if improved:
            s.update(best_val_acc=val_acc, best_step=s["step"], best_epoch=s["epoch"],
                     evals_since_best=0)  # fmt: skip
        else:
            s["evals_since_best"] += 1
        row["best_val_acc"] = round(s["best_val_acc"], 5)
        s["history"].append(row)
        if improved:
            save_checkpoint(self.out / "best.pt", self._payload())
        self.save_last()
        _write_csv(self.out / "metrics.csv", s["history"])
        log.debug("eval %s", row)
        if self.on_eval is not None:
            self.on_eval(row)
        return bool(c.patience and s["evals_since_best"] >= c.patience)

    def _payload(self) -> dict[str, Any]:
        from curiosity.provenance import provenance

        s = self.state
        metrics = {"best_val_acc": s["best_val_acc"], "best_epoch": s["best_epoch"],
                   "best_step": s["best_step"], "history": list(s["history"])}  # fmt: skip
        return {**self.common, "state_dict": self.model.state_dict(), "metrics": metrics,
                "provenance": provenance()}  # fmt: skip

    def save_last(self) -> None:
        payload = self._payload()
        payload["resume"] = {**{k: v for k, v in self.state.items()},
                             "optimizer": self.optimizer.state_dict(),
                             "rng_torch": torch.get_rng_state()}  # fmt: skip
        save_checkpoint(self.out / "last.pt", payload)
