"""What ``ane eval-vqa`` sets besides the checkpoint and the dataset file: the split, the
question families, the executor and how the evaluation runs. Importable without torch: the
command's flags are generated from :class:`EvaluationConfig`
(:mod:`curiosity.commands.config_args`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

Split = Literal["train", "val", "test", "all"]
"""A split of a dataset file (:data:`vqa.dataset.config.SPLITS`), or all of them."""

Executor = Literal["model", "positions"]
"""How the checkpoint answers (:data:`EXECUTORS`)."""

EXECUTORS: tuple[str, ...] = get_args(Executor)
"""How ``evaluate`` answers: ``model`` (the network's answer head) or ``positions`` (the exact
question executor on the positions its position head predicts, as
:class:`vqa.answerer.PositionAnswerer`)."""


@dataclass(frozen=True)
class EvaluationConfig:
    """The options of an evaluation (:func:`vqa.evaluation.evaluate.evaluate`'s keywords)."""

    split: Split = "test"
    """Which split of the file."""
    families: tuple[str, ...] | None = None
    """Only these question families, by hops or name (e.g. 1,2; None: all the file has)."""
    executor: Executor = "model"
    """``model`` (the network answers) or ``positions`` (the exact question executor on the
    positions the model's position head predicts)."""
    batch_frames: int = 256
    """Frames per batch."""
    threads: int | None = None
    """torch threads (None: torch's own)."""
    device: str = "cpu"
    """``cpu`` or ``cuda`` (``cuda:N``)."""
