"""TensorBoard scalars of a run; tensorboard (and torch) are imported only when a board is
opened."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)


class Board:
    """A TensorBoard writer into ``folder``, or nothing when tensorboard is not installed.

    Args:
        folder: The events folder (a run's ``tb/``).
        purge_step: Resuming from this step: events at later steps, written after the
            checkpoint the run continues from, are hidden (TensorBoard's ``purge_step``).
    """

    def __init__(self, folder: Path, *, purge_step: int | None = None) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.writer: Any = SummaryWriter(str(folder), purge_step=purge_step)
        except ImportError:  # pragma: no cover - tensorboard is a dependency
            log.warning("tensorboard is not installed; no TensorBoard logs")
            self.writer = None

    def scalar(self, tag: str, value: float, step: int) -> None:
        """Record ``value`` under ``tag`` at ``step``."""
        if self.writer is not None:
            self.writer.add_scalar(tag, value, step)

    def close(self) -> None:
        """Flush and close the events file."""
        if self.writer is not None:
            self.writer.close()
