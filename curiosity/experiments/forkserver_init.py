"""The first module the sweep's fork server imports (:data:`curiosity.experiments.local.PRELOAD`):
in that process, and only there, SIGTERM is ignored.

A SIGTERM to the sweep's process group (a scheduler stopping the job) would otherwise kill the
fork server, and with it every worker's link to the pool: the pool would report each running
run as crashed while the runs are still saving their checkpoints. The workers it forks take
SIGTERM back (:func:`curiosity.experiments.local.worker_init`), and the fork server still
exits when the sweep does (it reads the end of a pipe from the sweep, however the sweep ends).
"""

from __future__ import annotations

import signal
import sys
from types import FrameType


def _in_fork_server() -> bool:
    """Whether this import runs inside ``multiprocessing.forkserver.main`` (its preloads)."""
    from multiprocessing import forkserver

    frame: FrameType | None = sys._getframe()
    while frame is not None:
        if frame.f_code is forkserver.main.__code__:
            return True
        frame = frame.f_back
    return False


if _in_fork_server():
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
