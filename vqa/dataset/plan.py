"""The plan of a dataset: its episodes (lengths, splits), held-out triples and shards.

The plan is drawn from the config's seed alone, and each episode's contents from
``(seed, episode index)`` alone, so a dataset is the same whatever the number of workers or
shards that produce it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from curiosity.errors import InputError
from vqa.dataset.config import SPLITS, GenerateConfig

_PLAN_STREAM = 0
_EPISODE_STREAM = 1


@dataclass(frozen=True)
class Plan:
    """Episodes and held-out triples of a dataset.

    Attributes:
        lengths: Frames per episode (the last episode may be cut short to hit ``frames``).
        splits: Split index (0 train, 1 val, 2 test) per episode.
        starts: First frame index of each episode.
        heldout: Held-out (anchor colour, relation, target colour) triples.
    """

    lengths: NDArray[np.int64]
    splits: NDArray[np.int64]
    starts: NDArray[np.int64]
    heldout: frozenset[tuple[str, str, str]]

    @property
    def num_episodes(self) -> int:
        """Number of episodes."""
        return int(self.lengths.size)

    def shard(self, index: int, count: int) -> range:
        """The episodes of shard ``index`` of ``count`` (contiguous, balanced by frames)."""
        if not 0 <= index < count:
            raise InputError(f"shard index must be in 0..{count - 1}, got {index}")
        total = int(self.lengths.sum())
        ends = self.starts + self.lengths
        lo = int(np.searchsorted(ends, total * index / count, side="right"))
        hi = int(np.searchsorted(ends, total * (index + 1) / count, side="right"))
        if index == count - 1:
            hi = self.num_episodes
        return range(lo, hi)


def make_plan(config: GenerateConfig) -> Plan:
    """Draw the plan of ``config`` from its seed."""
    from curiosity.lang import COLORS, RELATIONS

    rng = np.random.default_rng([config.seed, _PLAN_STREAM])
    lengths: list[int] = []
    total = 0
    while total < config.frames:
        pushes = int(rng.integers(config.min_pushes, config.max_pushes + 1))
        length = min(pushes + 1, config.frames - total)
        lengths.append(length)
        total += length
    n = len(lengths)
    splits = _assign_splits(n, config.split_fractions, rng)
    triples = [(a, r, b) for a in COLORS for r in RELATIONS for b in COLORS if a != b]
    count = int(round(config.holdout_fraction * len(triples)))
    chosen: NDArray[np.int64] | list[int] = (
        rng.choice(len(triples), size=count, replace=False) if count else []
    )
    length_array = np.asarray(lengths, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(length_array)[:-1]]).astype(np.int64)
    return Plan(length_array, splits, starts, frozenset(triples[int(i)] for i in chosen))


def _assign_splits(
    n: int, fractions: tuple[float, float, float], rng: np.random.Generator
) -> NDArray[np.int64]:
    """Split indices for ``n`` episodes: exact counts, at least one val/test episode if n >= 3."""
    counts = [int(np.floor(f * n)) for f in fractions]
    if n >= len(SPLITS):
        for k in (1, 2):
            if fractions[k] > 0 and counts[k] == 0:
                counts[k] = 1
    counts[0] = n - counts[1] - counts[2]
    labels = np.repeat(np.arange(len(SPLITS)), counts)
    return rng.permutation(labels).astype(np.int64)


def episode_rng(config: GenerateConfig, episode: int) -> np.random.Generator:
    """The generator of one episode's contents (env seed, pushes, questions)."""
    return np.random.default_rng([config.seed, _EPISODE_STREAM, episode])
