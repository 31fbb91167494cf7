"""The process-wide settings a training run changes, restored when it ends.

A run sets torch's threads, flushes denormal numbers to zero, turns off the argument checks of
``torch.distributions`` and seeds Python's, NumPy's and torch's global generators
(:func:`curiosity.training.run.train`). :func:`restored_globals` gives all of them back as they
were, so a run inside a larger program (a test, a notebook, ``ane demo``) leaves it unchanged.
"""

from __future__ import annotations

import contextlib
import random
from collections.abc import Iterator

import numpy as np
import torch


def flushes_denormals() -> bool:
    """Whether torch flushes denormal floats to zero on this thread (``set_flush_denormal``
    has no getter: a denormal double is multiplied by one and looked at)."""
    tiny = torch.tensor([1e-310], dtype=torch.float64)
    return bool((tiny * 1.0).item() == 0.0)


@contextlib.contextmanager
def restored_globals() -> Iterator[None]:
    """Restore torch's threads, denormal flushing and default distribution validation, and
    the state of Python's, NumPy's and torch's global generators (CUDA's too where CUDA is
    initialised), when the block ends, however it ends."""
    threads = torch.get_num_threads()
    flush = flushes_denormals()
    validate = bool(torch.distributions.Distribution._validate_args)  # the default's store
    python_rng = random.getstate()
    numpy_rng = np.random.get_state()
    torch_rng = torch.get_rng_state()
    cuda_rng = torch.cuda.get_rng_state_all() if torch.cuda.is_initialized() else None
    try:
        yield
    finally:
        torch.set_num_threads(threads)
        torch.set_flush_denormal(flush)
        torch.distributions.Distribution.set_default_validate_args(validate)
        random.setstate(python_rng)
        np.random.set_state(numpy_rng)
        torch.set_rng_state(torch_rng)
        if cuda_rng is not None:
            torch.cuda.set_rng_state_all(cuda_rng)
