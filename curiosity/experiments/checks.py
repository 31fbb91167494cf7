"""Checks of the files ``ane report`` reads from a results directory (``runs.csv``,
``curves.csv``, ``study.json``): a file that lacks what a report needs is a one-line error
naming it, not a report with a column of dashes."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from curiosity.errors import CommandError

STUDY_TYPES: dict[str, tuple[type, ...]] = {
    "study": (dict,),
    "preset": (str,),
    "fields": (list,),
    "seeds": (list,),
    "steps": (int,),
    "runs": (int,),
}
"""The type of each key of ``study.json`` that a report reads (null allowed)."""

RUN_COLUMNS = ("run", "config", "final_success", "auc_success", "final_return")
"""Columns of ``runs.csv`` a report cannot do without."""


def check_study(path: Path, study: Any) -> None:
    """``study.json`` (``path``) holds an object whose keys have their types.

    Raises:
        CommandError: It does not.
    """
    if not isinstance(study, dict):
        raise CommandError(f"{path} is not a JSON object")
    for key, types in STUDY_TYPES.items():
        value = study.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, types)):
            names = " or ".join("an object" if t is dict else t.__name__ for t in types)
            raise CommandError(f"{path}: {key!r} must be {names}, got {value!r:.60}")


def check_runs_header(path: Path, header: Sequence[str] | None) -> None:
    """``runs.csv`` (``path``) has the columns a report needs.

    Raises:
        CommandError: A column is missing.
    """
    missing = [c for c in RUN_COLUMNS if c not in (header or ())]
    if missing:
        raise CommandError(
            f"{path} has no column {', '.join(missing)}; it is not a runs.csv "
            "that ane report --export wrote"
        )


def check_run_row(path: Path, row: dict[str, Any], config: Any) -> None:
    """A row of ``runs.csv``: its config is an object whose seed and steps are integers (and
    its ``seed`` and ``steps`` cells, if any, agree in type).

    Raises:
        CommandError: They are not.
    """
    name = row.get("run")
    if not isinstance(config, dict):
        raise CommandError(f"{path}: the config of run {name} is not a JSON object")
    for key in ("seed", "steps"):
        value = config.get(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise CommandError(f"{path}: run {name} has a non-integer {key} {value!r:.40}")
        cell = row.get(key)
        if cell not in (None, "") and not str(cell).lstrip("-").isdigit():
            raise CommandError(f"{path}: run {name} has a non-integer {key} {cell!r:.40}")


def check_curve(path: Path, name: str, values: Sequence[float], metric: str) -> None:
    """A run's curve in ``curves.csv`` has at least one number of ``metric``.

    Raises:
        CommandError: Every point is empty (NaN).
    """
    if values and all(math.isnan(v) for v in values):
        raise CommandError(f"{path}: the {metric} curve of run {name} has no number (all empty)")
