"""Stopping on a signal the way a scheduler sends it: SIGINT (Ctrl-C) and SIGTERM (Slurm, Ray,
Kubernetes, ``timeout``), to the process or to its whole group.

Every ``ane`` command turns SIGTERM into the same :class:`Interrupted` (a ``KeyboardInterrupt``)
that SIGINT raises, so its clean-up runs and it exits with 128 + the signal's number (130, 143).
``ane train`` asks for a stop instead (:func:`deferred_stop`): it saves a checkpoint at the
next rollout's start and then stops; a second signal, or :data:`GRACE_ENV` seconds without a
safe point, stops it at once (it then resumes from its previous checkpoint). ``ane sweep``
forwards the signal to every run it started and stops what is still running after the grace
(:func:`descendants`, :func:`kill_all`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from types import FrameType

log = logging.getLogger(__name__)

SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals that stop a command cleanly."""

GRACE_ENV = "ANE_STOP_GRACE_S"
"""Environment variable: seconds ``ane train`` may take from a stop signal to its checkpoint
(default :data:`DEFAULT_GRACE_S`); a sweep waits this long plus :data:`SWEEP_MARGIN_S` for its
runs before it kills them."""

DEFAULT_GRACE_S = 20.0
"""Below the usual 30 s between a scheduler's SIGTERM and its SIGKILL (Slurm's KillWait,
Kubernetes' terminationGracePeriodSeconds)."""

SWEEP_MARGIN_S = 15.0
"""What a sweep adds to the grace for its runs to write their outputs and exit."""

DUPLICATE_S = 1.0
"""A second signal this soon after the first is the same stop (a signal to the process group
reaches a run both directly and forwarded by its sweep), not a request to stop at once."""


class Interrupted(KeyboardInterrupt):
    """Stopped by a signal.

    Args:
        signum: The signal (SIGINT or SIGTERM).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


def signal_of(error: BaseException) -> int:
    """The signal an interrupt came from (a plain ``KeyboardInterrupt``: SIGINT)."""
    return error.signum if isinstance(error, Interrupted) else int(signal.SIGINT)


def grace_s() -> float:
    """:data:`GRACE_ENV` seconds (a missing, unreadable or negative value: the default)."""
    try:
        value = float(os.environ.get(GRACE_ENV, DEFAULT_GRACE_S))
    except ValueError:
        return DEFAULT_GRACE_S
    return value if value >= 0 else DEFAULT_GRACE_S


def _can_handle() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def _handlers(handler: Callable[[int, FrameType | None], None]) -> Iterator[None]:
    """Install ``handler`` for :data:`SIGNALS` for the block (only in the main thread, and not
    for a signal the process was started with ignored), then restore the previous ones."""
    if not _can_handle():
        yield
        return
    previous = {}
    for signum in SIGNALS:
        before = signal.getsignal(signum)
        if before is not signal.SIG_IGN:
            previous[signum] = before
            signal.signal(signum, handler)
    try:
        yield
    finally:
        for signum, before in previous.items():
            signal.signal(signum, before)


def _raise(signum: int, _frame: FrameType | None) -> None:
    raise Interrupted(signum)


@contextlib.contextmanager
def interrupts() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` in the block."""
    with _handlers(_raise):
        yield


@contextlib.contextmanager
def interrupts_forwarded(pids: list[int]) -> Iterator[None]:
    """SIGINT and SIGTERM are sent on to ``pids`` in the block (and do not raise here)."""
    with _handlers(lambda signum, _frame: send(pids, signum)):
        yield


class StopRequest:
    """A stop asked for by a signal, honoured at the next safe point (:meth:`check`)."""

    def __init__(self, grace: float) -> None:
        self.grace = grace
        self.signum: int | None = None
        self._at = 0.0
        self._timer: threading.Timer | None = None

    @property
    def requested(self) -> bool:
        """Whether a stop was asked for."""
        return self.signum is not None

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        now = time.monotonic()
        if self.signum is None:
            self.signum, self._at = signum, now
            log.warning(
                "%s: stopping at the next checkpoint (at most %.0f s; send it again to "
                "stop at once)",
                signal.Signals(signum).name,
                self.grace,
            )
            if _can_handle():
                self._arm()
            return
        if now - self._at < DUPLICATE_S:
            return
        raise Interrupted(self.signum)

    def _arm(self) -> None:
        """After the grace, stop at once: SIGALRM raises in the main thread."""
        signal.signal(signal.SIGALRM, self._expired)
        signal.setitimer(signal.ITIMER_REAL, max(self.grace, 0.001))

    def _expired(self, _signum: int, _frame: FrameType | None) -> None:
        assert self.signum is not None  # armed by a signal
        log.warning("no checkpoint within %.0f s of the stop signal; stopping at once", self.grace)
        raise Interrupted(self.signum)

    def check(self) -> None:
        """Raise :class:`Interrupted` if a stop was asked for."""
        if self.signum is not None:
            self.disarm()  # the stop is being honoured: no alarm while it writes its outputs
            raise Interrupted(self.signum)

    def disarm(self) -> None:
        """Cancel the grace timer."""
        if self.signum is not None and _can_handle():
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, signal.SIG_DFL)


@contextlib.contextmanager
def deferred_stop(grace: float | None = None) -> Iterator[StopRequest]:
    """SIGINT and SIGTERM ask for a stop (:class:`StopRequest`) in the block instead of raising.

    Args:
        grace: Seconds from the signal to the stop at the latest (None: :func:`grace_s`).
    """
    request = StopRequest(grace_s() if grace is None else grace)
    try:
        with _handlers(request._on_signal):
            yield request
    finally:
        request.disarm()


# -- processes ---------------------------------------------------------------------------------


def _parents() -> dict[int, int]:
    """Parent of every live process (Linux ``/proc``; empty elsewhere)."""
    parents = {}
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rfind(")") + 2 :].split()  # after "pid (name) "
        if fields and fields[0] != "Z":  # zombies hold nothing
            parents[int(entry.name)] = int(fields[1])
    return parents


def descendants(pid: int) -> list[int]:
    """The live processes below ``pid`` (children first)."""
    children: dict[int, list[int]] = {}
    for child, parent in _parents().items():
        children.setdefault(parent, []).append(child)
    found, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(0), []):
            found.append(child)
            todo.append(child)
    return found


def send(pids: list[int], signum: int) -> None:
    """Send ``signum`` to each of ``pids`` that still exists."""
    for pid in pids:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, signum)


def kill_all(pids: list[int]) -> None:
    """SIGKILL ``pids`` and every process below them."""
    for pid in pids:
        send([pid, *descendants(pid)], signal.SIGKILL)
