"""The records a report works on: a run (config, state, metrics, scores) and a group of runs
of one configuration, whether read from a run directory (:mod:`curiosity.experiments.reading`)
or from a results directory (:mod:`curiosity.experiments.results`)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from curiosity.training.config import OPERATIONAL, TrainConfig, json_config

LAST = 10
"""Rollouts averaged into the final success rate and return."""

IGNORED = ("seed", *OPERATIONAL)
"""Config fields that do not tell one configuration from another (the seed, operational
fields)."""


def completed(config: dict[str, Any]) -> dict[str, Any]:
    """A run's config with the training fields it does not record filled in as this version
    resolves them.

    A field added to the training config after a run was trained defaults to the value that
    reproduces the code the run was trained with (``aux_batch_size``: PPO's minibatch;
    ``answer_noise``: none), so an older run and a newer one of the same configuration group
    as one. Fields the run records keep their stored values; a config this version cannot read
    is returned as it is.
    """
    names = {f.name for f in fields(TrainConfig)}
    missing = names - set(config)
    if not missing:
        return config
    try:
        known = TrainConfig.from_dict({k: v for k, v in config.items() if k in names})
        resolved = json_config(known.resolved())
    except (TypeError, ValueError):
        return config
    return {**config, **{k: resolved[k] for k in sorted(missing)}}


def setting_of(config: dict[str, Any]) -> str:
    """The panel (and stratum) of a run: its task, with the rung of the ordering ladder
    (``goal``, ``ordering``, ``ordering/r3``)."""
    task = str(config.get("task"))
    rung = config.get("rung", "full")
    return f"{task}/{rung}" if task == "ordering" and rung not in (None, "full") else task


@dataclass
class Run:
    """A readable run: its config, state and metrics (one array per column)."""

    name: str
    config: dict[str, Any]
    state: str
    metrics: dict[str, np.ndarray]
    scores: dict[str, float] = field(default_factory=dict)
    commit: str | None = None
    task_rule: dict[str, float] | None = None
    """The task rule the run recorded (``metadata.json``; None: a run that recorded none)."""
    vqa_sha256: str | None = None
    """SHA-256 of the VQA checkpoint of a run with learned answers (None: oracle answers, or
    neither recorded nor still on disk)."""


@dataclass
class Group:
    """The runs of one configuration (all seeds)."""

    key: str
    config: dict[str, Any]
    runs: list[Run]
    label: str = ""
    params: dict[str, Any] = field(default_factory=dict)
