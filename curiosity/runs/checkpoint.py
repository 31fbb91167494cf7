"""Checkpoint folders written so that an interrupted run never leaves one that looks complete:
a folder swapped in once every file of it is written (single files:
:func:`curiosity.io.atomic_output`)."""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def replace_folder(path: Path) -> Iterator[Path]:
    """Yield an empty folder ``.NAME.partial`` beside ``path`` to write a checkpoint into; when
    the block succeeds it replaces ``path``.

    The previous ``path`` is renamed to ``.NAME.old`` until the new one is in place, so at every
    moment ``path`` is either the old complete checkpoint or the new one (or, between the two
    renames, missing: never a partial one). A failed block leaves ``path`` as it was; what it
    wrote is removed by the next call.
    """
    tmp = path.with_name(f".{path.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    yield tmp
    old = path.with_name(f".{path.name}.old")
    shutil.rmtree(old, ignore_errors=True)
    if path.exists():
        path.rename(old)
    tmp.rename(path)
    shutil.rmtree(old, ignore_errors=True)
