"""Creating a run directory for a new run, checking that one can be resumed, and its lock."""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from curiosity.errors import AlreadyExistsError
from curiosity.io.lock import exclusive


def prepare(
    run_dir: Path,
    *,
    resume: bool,
    force: bool,
    check_resumable: Callable[[Path], None],
    files: Sequence[str] | None = None,
    folders: Sequence[str] = (),
) -> None:
    """Create ``run_dir`` for a new run, or check that it can be resumed.

    Args:
        run_dir: The run directory.
        resume: Continue the run in ``run_dir``: only ``check_resumable(run_dir)`` is called,
            which raises when the directory holds nothing to resume.
        force: Replace an existing run (new runs only).
        check_resumable: Raises (with a one-line message) when ``run_dir`` cannot be resumed.
        files: The files of a run. None: the whole directory is the run, so a new run refuses
            any non-empty directory and ``force`` empties it. Names: a new run refuses when one
            of them exists, and ``force`` removes just them (and ``folders``).
        folders: With ``files``, folders of a run (such as ``tb/``), removed for every new run.

    Raises:
        FileExistsError: A new run into a directory that holds a run, without ``force``.
        FileNotFoundError, ValueError: From ``check_resumable``.

    Example:
        >>> import tempfile
        >>> run = Path(tempfile.mkdtemp()) / "run"
        >>> prepare(run, resume=False, force=False, check_resumable=lambda _: None)
        >>> run.is_dir()
        True
    """
    if resume:
        check_resumable(run_dir)
        return
    if files is None:
        if run_dir.exists() and any(run_dir.iterdir()):
            if not force:
                raise AlreadyExistsError(
                    f"run directory {run_dir} already exists; pass --force to overwrite it or "
                    "--resume to continue it"
                )
            shutil.rmtree(run_dir)
    else:
        existing = [name for name in files if (run_dir / name).exists()]
        if existing and not force:
            raise AlreadyExistsError(
                f"{run_dir} already holds a training run ({', '.join(existing)}); pass --force "
                "to replace it or --resume to continue it"
            )
        for name in existing:
            (run_dir / name).unlink()
        for name in folders:
            shutil.rmtree(run_dir / name, ignore_errors=True)
    run_dir.mkdir(parents=True, exist_ok=True)


@contextlib.contextmanager
def writer_lock(run_dir: Path) -> Iterator[None]:
    """Hold the run directory's lock (``.NAME.lock`` beside it) for the ``with`` block: one
    writer per run, so a second process training into it (or ``--force`` on it) is refused.

    Raises:
        LockedError: Another live process holds it.
    """
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    with exclusive(run_dir.parent / f".{run_dir.name}.lock", f"run directory {run_dir}"):
        yield
