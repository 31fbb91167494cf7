"""Exclusive locks on outputs (a run directory, a dataset file) while a process writes them.

The lock is an ``flock`` on a small lock file that records the holder's pid. The kernel drops
it when the holder exits, however it exits (kill -9 included), so a lock file left behind by a
dead process never blocks anyone: it is simply taken again.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from curiosity.errors import CommandError


class LockedError(CommandError, RuntimeError):
    """Another live process holds the lock (a user's error: one line, exit status 2)."""


@contextlib.contextmanager
def exclusive(lock_file: str | os.PathLike[str], what: str) -> Iterator[None]:
    """Hold an exclusive lock on ``lock_file`` (created if needed) for the ``with`` block; the
    file is removed when the block ends.

    Args:
        lock_file: The lock file (its directory must exist).
        what: What the lock protects, for the error message.

    Raises:
        LockedError: Another process holds it (nothing was touched).
    """
    path = Path(lock_file)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            raise LockedError(
                f"{what} is being written by process {holder}; wait for it to finish or stop it"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        try:
            yield
        finally:
            with contextlib.suppress(OSError):  # removed while still held: nobody can take
                path.unlink()  # this file's lock in between
    finally:
        os.close(fd)  # releases the lock


def holder(lock_file: str | os.PathLike[str]) -> str | None:
    """The process holding the lock of :func:`exclusive` on ``lock_file`` (its pid as it
    recorded it), or None when no live process holds it (the file is left untouched: a
    missing one is not created).
    """
    try:
        fd = os.open(lock_file, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)
