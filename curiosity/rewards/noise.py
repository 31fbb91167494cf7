"""Answer noise: the ground truth with errors of a documented kind (a deviation, for the
``noise`` study: what do answer errors do to the Ask & Explore bonus?).

Two kinds (``--answer-noise``):

* ``symmetric``: every answer is wrong with probability ``rate`` (``--noise-rate``),
  independently of the question and the scene;
* ``band``: an answer whose question's margin (:func:`curiosity.lang.margin.question_margins`:
  the distance of its pair to the edge of the relation's region) is below ``band`` metres
  (``--noise-band``) is a fair coin flip; every other answer is the truth. This puts the errors
  where a learned answerer makes them: 93% of the default VQA model's one-hop errors lie within
  0.02 m of a relation's edge (docs/vqa/grounded/idle-default/eval-multihop-fresh-10k-test.txt).

The noise is a fixed pseudo-random function of the run's seed, the question and the scene's
exact centres, not a draw per call: asked again about the same state (the state after step t
is the state before step t + 1), a question gets the same answer, as from a deterministic
learned answerer, so a sphere that does not move never flips an answer. Nothing is drawn from
an RNG, so a run with noise is reproduced (and resumed) exactly from its seed.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from curiosity.lang.answerer import Answerer, SceneBatch
from curiosity.lang.margin import question_margins
from curiosity.lang.question import Question

NoiseKind = Literal["symmetric", "band"]
NOISE_KINDS: tuple[str, ...] = ("symmetric", "band")

_MIX = (np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB))


def _mix(x: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """SplitMix64's finaliser: a bijection of uint64 that spreads every input bit."""
    x = x ^ (x >> np.uint64(30))
    x = x * _MIX[0]
    x = x ^ (x >> np.uint64(27))
    x = x * _MIX[1]
    return x ^ (x >> np.uint64(31))


def _digest(data: bytes) -> np.uint64:
    return np.frombuffer(hashlib.blake2b(data, digest_size=8).digest(), np.uint64)[0]


class NoisyAnswerer:
    """Ground-truth answers with ``symmetric`` or threshold-``band`` errors.

    Args:
        truth: The exact answerer (positions).
        kind: ``symmetric`` or ``band``.
        rate: ``symmetric``: the probability that an answer is wrong, in (0, 0.5].
        band: ``band``: margin in metres below which an answer is a coin flip (> 0).
        seed: Seeds the noise (the run's seed).

    Raises:
        ValueError: An unknown kind, or a rate or band out of range.
    """

    requires: frozenset[str] = frozenset({"positions"})

    def __init__(
        self, truth: Answerer, kind: str, *, rate: float = 0.0, band: float = 0.0, seed: int = 0
    ) -> None:
        if kind not in NOISE_KINDS:
            raise ValueError(f"unknown answer noise {kind!r}; expected one of {NOISE_KINDS}")
        if kind == "symmetric" and not 0.0 < rate <= 0.5:
            raise ValueError(f"symmetric answer noise needs a rate in (0, 0.5], got {rate}")
        if kind == "band" and not band > 0.0:
            raise ValueError(f"band answer noise needs a band > 0 metres, got {band}")
        self.truth = truth
        self.kind = kind
        self.rate = float(rate)
        self.band = float(band)
        self.seed = int(seed)
        self._keys: dict[str, np.uint64] = {}

    def _question_keys(self, questions: Sequence[Question]) -> NDArray[np.uint64]:
        keys = []
        for question in questions:
            key = question.program.key
            if key not in self._keys:
                self._keys[key] = _digest(f"{self.seed}:{key}".encode())
            keys.append(self._keys[key])
        return np.array(keys, dtype=np.uint64)

    def uniforms(self, questions: Sequence[Question], positions: NDArray[np.float64]) -> NDArray:
        """``(B, Q)`` numbers in [0, 1): the fixed pseudo-random draw of each question about
        each scene (a function of the seed, the question's program and the centres' bytes)."""
        p = np.ascontiguousarray(positions, dtype=np.float64)
        scenes = np.array([_digest(row.tobytes()) for row in p], dtype=np.uint64)
        with np.errstate(over="ignore"):
            mixed = _mix(_mix(scenes[:, None]) ^ self._question_keys(questions)[None, :])
        return (mixed >> np.uint64(11)).astype(np.float64) / float(1 << 53)

    def answer(self, questions: Sequence[Question], scenes: SceneBatch) -> NDArray[np.bool_]:
        """``(B, Q)`` noisy answers."""
        truth = self.truth.answer(questions, scenes)
        assert scenes.positions is not None  # required
        u = self.uniforms(questions, scenes.positions)
        if self.kind == "symmetric":
            return truth ^ (u < self.rate)
        near = question_margins(questions, scenes.positions) < self.band
        return np.where(near, u < 0.5, truth)
