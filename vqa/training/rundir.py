"""The names of the files in an ``ane train-vqa`` run folder (no torch), used wherever one is
read or written::

    NAME/config.json    CONFIG: the TrainConfig
    NAME/best.pt        BEST: the best-validation checkpoint (vqa.training.checkpoint)
    NAME/last.pt        LAST: the latest state, with optimizer and position, for --resume
    NAME/metrics.csv    METRICS: one line per evaluation
    NAME/tb/            BOARD: TensorBoard events
    NAME/metadata.json  METADATA: the summary, written at the end
    NAME/eval-*.json    the reports of ``ane eval-vqa`` (:func:`evaluation_prefix`)
"""

from __future__ import annotations

from pathlib import Path

CONFIG = "config.json"
BEST = "best.pt"
LAST = "last.pt"
METRICS = "metrics.csv"
METADATA = "metadata.json"
BOARD = "tb"

RUN_FILES: tuple[str, ...] = (BEST, LAST, CONFIG, METRICS, METADATA)
"""The files of a run (what ``--force`` replaces, besides the :data:`BOARD` folder)."""

CHECKPOINTS: tuple[str, ...] = (LAST, BEST)
"""The checkpoints of a run; a folder with neither holds no trained state."""


def evaluation_prefix(checkpoint: str | Path, data: str | Path, split: str, executor: str) -> Path:
    """Where ``ane eval-vqa`` writes its report by default: beside the checkpoint (in the run
    folder), ``eval-DATA-SPLIT`` with ``-EXECUTOR`` for an executor other than the model.

    Example:
        >>> evaluation_prefix("runs/a/best.pt", "data/d.h5", "test", "positions").as_posix()
        'runs/a/eval-d-test-positions'
    """
    path = Path(checkpoint)
    folder = path if path.is_dir() else path.parent
    suffix = "" if executor == "model" else f"-{executor}"
    return folder / f"eval-{Path(data).stem}-{split}{suffix}"
