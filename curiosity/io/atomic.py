"""Write files so that an interrupted command never leaves one that looks complete."""

from __future__ import annotations

import contextlib
import glob
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from curiosity.errors import (
    AlreadyExistsError,
    NoDirectoryError,
    NoRoomError,
    NoSuchFileError,
    NotAFileError,
)
from curiosity.io.lock import LockedError, exclusive

__all__ = ["LockedError", "atomic_output", "make_parent"]


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str], *, overwrite: bool = True) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it into place only on success.

    The temporary file is named ``.<name>.partial-XXXX`` in the same directory, so the rename is
    atomic and a crash leaves only an obviously partial file, removed on error (or, after a
    kill -9, by the next write of the same output). While the block runs, ``.<name>.lock``
    holds an exclusive lock: a second process writing the same output is refused at once.

    Args:
        path: The final destination.
        overwrite: If False, refuse (FileExistsError) when ``path`` already exists.

    Raises:
        FileExistsError: ``path`` exists and ``overwrite`` is False.
        FileNotFoundError: The parent directory does not exist.
        IsADirectoryError: ``path`` is a directory.
        LockedError: Another process is writing ``path``.
    """
    final = Path(path)
    if final.is_dir():
        raise NotAFileError(f"{final} is a directory; name a file to write")
    parent = final.parent if str(final.parent) else Path(".")
    if not parent.is_dir():
        raise NoSuchFileError(f"directory {parent} does not exist")
    with exclusive(parent / f".{final.name}.lock", str(final)):
        if not overwrite and final.exists():
            raise AlreadyExistsError(f"{final} already exists (pass --overwrite to replace it)")
        # Holding the lock, no live process writes this output: partial files of it are left
        # from a killed writer.
        for stale in parent.glob(f".{glob.escape(final.name)}.partial-*"):
            with contextlib.suppress(OSError):
                stale.unlink()
        fd, tmp_name = tempfile.mkstemp(prefix=f".{final.name}.partial-", dir=parent)
        os.close(fd)
        tmp = Path(tmp_name)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it 0600; outputs get the usual mode
        try:
            yield tmp
            os.replace(tmp, final)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
            raise


def make_parent(path: str | os.PathLike[str]) -> None:
    """Create the directory that will hold ``path`` (and its parents) if it is missing.

    Commands call this before writing an output such as ``data/datasets/NAME.h5``, so the
    documented default locations work in a fresh clone.

    Raises:
        NotADirectoryError: Something on the way is a file, or the directory cannot be created
            (the message names the path and the reason, in one line).
    """
    parent = Path(path).parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        message = f"cannot create directory {parent}: a file is in the way"
        raise NoDirectoryError(message) from None
    except OSError as error:
        raise NoDirectoryError(f"cannot create directory {parent}: {error.strerror}") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


SPACE_MARGIN = 16 * 2**20
"""Bytes kept free beyond what a write needs."""


def ensure_room(path: str | os.PathLike[str], needed: int) -> None:
    """Raise a clear ``OSError`` before a write of about ``needed`` bytes to ``path`` that the
    disk (or the process's file-size limit) cannot take.

    Libraries such as HDF5 handle a failing write badly (they can crash while closing), so
    writers check before each large write instead.

    Raises:
        OSError: ENOSPC when the file system has less than ``needed`` + 16 MiB free; EFBIG when
            the file would exceed ``RLIMIT_FSIZE``.
    """
    import errno
    import resource
    import shutil

    target = Path(path)
    free = shutil.disk_usage(target.parent if str(target.parent) else ".").free
    if free < needed + SPACE_MARGIN:
        raise NoRoomError(
            errno.ENOSPC,
            f"no space left on the device of {target.name}: {free / 2**20:.0f} MiB free, the "
            f"next write needs about {needed / 2**20:.0f} MiB",
        )
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    size = target.stat().st_size if target.exists() else 0
    if soft != resource.RLIM_INFINITY and size + needed > soft:
        raise NoRoomError(
            errno.EFBIG, f"writing {target.name} would pass the file size limit of {soft} bytes"
        )
