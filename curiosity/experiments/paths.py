"""Paths as committed results may hold them: nothing of the machine that wrote them.

A results directory (``docs/results/STUDY/``) travels with every clone, so the paths it records
(the sweep it was exported from, a learned-answer run's VQA checkpoint) are written relative to
the results directory where both lie inside the working directory (the checkout ``ane`` runs
in), and as the bare name otherwise (a sweep in ``/scratch/studies/vqa`` is recorded as
``vqa``). A path given relative stays as given. The same rule keeps a report's text free of
absolute paths.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


def _inside(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


def portable_path(path: str | Path, base: str | Path, *, cwd: str | Path | None = None) -> str:
    """``path`` as a committed file may record it (POSIX separators).

    Args:
        path: The path to record.
        base: The directory the record lives in (a results or report directory).
        cwd: The working directory (default: the process's).

    Returns:
        ``path`` itself when relative; else its path relative to ``base`` when both lie inside
        ``cwd``; else its last component.
    """
    given = Path(path)
    if not given.is_absolute():
        return given.as_posix()
    root = Path(cwd if cwd is not None else Path.cwd()).resolve()
    target = given.resolve()
    where = Path(base).resolve()
    if _inside(target, root) and _inside(where, root):
        return Path(os.path.relpath(target, where)).as_posix()
    return target.name


def shown_path(path: str | Path, *, cwd: str | Path | None = None) -> str:
    """``path`` as a report shows it: relative to the working directory when inside it, else
    its last component when absolute, else as given."""
    given = Path(path)
    if not given.is_absolute():
        return given.as_posix()
    root = Path(cwd if cwd is not None else Path.cwd()).resolve()
    target = given.resolve()
    return target.relative_to(root).as_posix() if _inside(target, root) else target.name


PATH_FIELDS = ("vqa_checkpoint",)
"""The config fields of a run that hold a path."""


def portable_config(config: dict[str, Any], base: str | Path) -> dict[str, Any]:
    """A run's config with its path fields (:data:`PATH_FIELDS`) made portable
    (:func:`portable_path`, relative to ``base``)."""
    out = dict(config)
    for key in PATH_FIELDS:
        if isinstance(out.get(key), str) and out[key]:
            out[key] = portable_path(out[key], base)
    return out
