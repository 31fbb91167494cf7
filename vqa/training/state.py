"""Where an ``ane train-vqa`` run is: its counters and the best evaluation so far, updated in
place by the loop (:mod:`vqa.training.loop`) and saved in ``last.pt``'s ``resume`` (no torch)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any


@dataclass
class RunState:
    """Where a run is."""

    epoch: int = 0
    """Epochs finished."""
    batch: int = 0
    """Batches done of the current epoch."""
    step: int = 0
    """Training steps done."""
    best_val_acc: float = -1.0
    """The best validation accuracy so far (-1: no evaluation yet)."""
    best_step: int = -1
    """The step of the best evaluation."""
    best_epoch: int = -1
    """The epoch of the best evaluation."""
    evals_since_best: int = 0
    """Evaluations since the best one (early stopping's counter)."""
    train_time_s: float = 0.0
    """Seconds spent in training steps, over every invocation."""
    rows_seen: int = 0
    """Question rows trained on."""
    frames_seen: int = 0
    """Frames trained on."""
    history: list[dict[str, Any]] = field(default_factory=list)
    """Every evaluation's metrics row (``metrics.csv``)."""

    def improve(self, val_acc: float) -> bool:
        """Count an evaluation of validation accuracy ``val_acc``; True when it is the best."""
        if val_acc > self.best_val_acc:
            self.best_val_acc, self.best_step, self.best_epoch = val_acc, self.step, self.epoch
            self.evals_since_best = 0
            return True
        self.evals_since_best += 1
        return False

    def to_dict(self) -> dict[str, Any]:
        """The fields by name (``history`` shared, not copied): ``last.pt``'s ``resume`` keys."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunState:
        """The state saved by :meth:`to_dict` (other keys of ``data`` are ignored)."""
        return cls(**{f.name: data[f.name] for f in fields(cls)})
