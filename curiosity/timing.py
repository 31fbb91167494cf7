"""Where a training run's time goes: named stopwatches, off unless a benchmark turns them on.

``ane bench --suite training`` calls :func:`start`, trains, and reads :func:`totals`: seconds
spent in each named phase (the env's step, answering, the PPO update, ...). While off (always,
outside a benchmark) :func:`timed` does nothing but test one global. Phases may nest (the
collection of a rollout holds the env's steps); a reader subtracts the inner ones.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

_totals: dict[str, float] | None = None


def start() -> None:
    """Turn the stopwatches on, from zero."""
    global _totals
    _totals = {}


def stop() -> dict[str, float]:
    """Turn them off; returns the totals."""
    global _totals
    out, _totals = (_totals or {}), None
    return out


def totals() -> dict[str, float]:
    """Seconds per phase since :func:`start` (empty while off)."""
    return dict(_totals or {})


@contextmanager
def timed(name: str) -> Iterator[None]:
    """Add the time of the ``with`` block to the phase ``name`` (while the stopwatches are on)."""
    if _totals is None:
        yield
        return
    began = time.perf_counter()
    try:
        yield
    finally:
        if _totals is not None:
            _totals[name] = _totals.get(name, 0.0) + time.perf_counter() - began
