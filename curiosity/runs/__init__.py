"""The run-directory layer shared by ``ane train`` (RL) and ``ane train-vqa`` (VQA), importable
without torch.

A run directory holds the resolved config and metadata (JSON, written atomically), a metrics CSV
that grows by one row per rollout or evaluation, TensorBoard events and checkpoints written so
that an interrupted run never leaves one that looks complete. Each kind of run names its own
files (:mod:`curiosity.training.rundir`, :mod:`vqa.training.train`); this package holds how they are
created, written and read:

* :mod:`~curiosity.runs.folder`: creating a directory for a new run (refusing to overwrite one
  without ``force``) or checking that a run can be resumed, and the one-writer lock;
* :mod:`~curiosity.runs.jsonfile`: JSON written atomically, read with one-line errors;
* :mod:`~curiosity.runs.csvlog`: the append-only metrics CSV (cut back to a step on resume);
* :mod:`~curiosity.runs.board`: TensorBoard scalars (tensorboard imported on first use);
* :mod:`~curiosity.runs.checkpoint`: checkpoint folders replaced atomically (single files:
  :func:`curiosity.io.atomic_output`).
"""

from curiosity.runs.board import Board
from curiosity.runs.checkpoint import replace_folder
from curiosity.runs.csvlog import CsvLog, compact, read_metrics
from curiosity.runs.folder import prepare, writer_lock
from curiosity.runs.jsonfile import read_json, write_json

__all__ = [
    "Board",
    "CsvLog",
    "compact",
    "prepare",
    "read_json",
    "read_metrics",
    "replace_folder",
    "write_json",
    "writer_lock",
]
