"""The model's fast inference path: B frames x Q questions with caches, BatchNorm folded.

:class:`InferenceModel` (from :meth:`vqa.model.CnnLstm.for_inference`) holds a frozen copy of
a model in eval mode, with every BatchNorm of its conv stem folded into the convolution and its
image branch in channels-last memory (the same function up to float rounding), optionally in
bf16 (faster on CPUs with AMX/AVX-512 bf16; answers may differ on rows at the decision
boundary). It computes through the copy's own methods -- the ones the training forward pass
uses -- so a variant of the model is written once:

* question features do not depend on the frame, so each question's LSTM state and its half of
  the first classifier layer are computed once and kept in an LRU cache keyed by the
  question's text (what the model reads);
* each frame goes through the image branch once per call, or once while it is in the frame
  cache (by content; answers are the same as without it);
* the B x Q logits are then one broadcast add (a product with ``fusion="product"``) and a small
  matrix product (:meth:`~vqa.model.CnnLstm.classify_grid`); with FiLM the image features
  depend on the question, so the B x Q rows go through the modulated blocks.

Everything runs under ``torch.inference_mode``.
"""

from __future__ import annotations

import copy
from collections import OrderedDict
from collections.abc import Callable, Hashable, Sequence
from typing import TYPE_CHECKING, Generic, TypeVar

import numpy as np
import torch
from numpy.typing import NDArray

from curiosity.lang.answerer import CacheInfo
from vqa.model.folding import fold_stem
from vqa.model.fusion import FusionMLP

if TYPE_CHECKING:
    from vqa.model.cnn_lstm import CnnLstm

DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16}
"""The image branch's dtypes, by name."""

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class LRUCache(Generic[K, V]):
    """The values of keys, computed for the missing ones at once; least recently used out."""

    def __init__(self, maxsize: int) -> None:
        self.maxsize = int(maxsize)
        self.items: OrderedDict[K, V] = OrderedDict()

    def lookup(
        self, keys: Sequence[K], compute: Callable[[list[K]], Sequence[V]]
    ) -> tuple[list[V], int]:
        """``(values of keys, how many distinct keys were missing)``; ``compute(missing)``
        gives the missing keys' values (each key once, in order of first appearance)."""
        missing = [k for k in dict.fromkeys(keys) if k not in self.items]
        if missing:
            for key, value in zip(missing, compute(missing), strict=True):
                self.items[key] = value
        values = [self.items[k] for k in keys]
        for key in keys:
            self.items.move_to_end(key)
        while len(self.items) > self.maxsize:
            self.items.popitem(last=False)
        return values, len(missing)


Tokenize = Callable[[list[str]], torch.Tensor]
"""Question texts -> ``(R, L)`` int64 tokens (called for the texts not in the cache only)."""


class InferenceModel:
    """A frozen, folded copy of a :class:`~vqa.model.CnnLstm` answering frames x questions.

    Args:
        model: The trained model (copied; not modified).
        device: Where to run (default: where ``model`` is).
        dtype: ``"float32"`` (default) or ``"bfloat16"`` for the image branch.
        cache_size: How many question encodings to keep (least recently used first out).
        frame_cache: How many frames' image features to keep, by frame content (0: none).
            Ask & Explore asks about the state after step t and again, with new questions,
            about the same state before step t + 1: with a cache each frame goes through the
            image branch once. Answers are the same as without it.

    Raises:
        ValueError: An unknown dtype, ``cache_size < 1`` or ``frame_cache < 0``.
    """

    def __init__(
        self,
        model: CnnLstm,
        *,
        device: str | torch.device | None = None,
        dtype: str = "float32",
        cache_size: int = 4096,
        frame_cache: int = 0,
    ) -> None:
        if dtype not in DTYPES:
            raise ValueError(f"dtype must be one of {tuple(DTYPES)}, got {dtype!r}")
        if cache_size < 1:
            raise ValueError(f"cache_size must be at least 1, got {cache_size}")
        if frame_cache < 0:
            raise ValueError(f"frame_cache must be at least 0, got {frame_cache}")
        if device is None:
            device = next(model.parameters()).device
        self.device = torch.device(device)
        self.dtype = DTYPES[dtype]
        self.model: CnnLstm = self._frozen_copy(model)
        """The copy the answers come from (its image branch folded, channels-last, in
        ``dtype``; the question branch and the classifier's other layers as trained)."""
        self._questions: LRUCache[str, tuple[torch.Tensor, torch.Tensor]] = LRUCache(cache_size)
        self._hits = 0
        self._misses = 0
        self._frames: LRUCache[bytes, torch.Tensor] = LRUCache(frame_cache)

    def _frozen_copy(self, model: CnnLstm) -> CnnLstm:
        frozen = copy.deepcopy(model).to(self.device).eval()
        channels_last = torch.channels_last
        frozen.stem = fold_stem(frozen.stem).to(self.device, self.dtype)
        frozen.stem.to(memory_format=channels_last)
        if frozen.fusion != "film":  # the per-frame image branch (FiLM's tail sees B x Q rows)
            frozen.proj.to(self.device, self.dtype).to(memory_format=channels_last)
            if isinstance(frozen.classifier, FusionMLP):  # relational runs in float32
                frozen.classifier.image_proj.to(self.device, self.dtype)
            if frozen.position_head is not None:
                frozen.position_head.to(self.device, self.dtype)
        return frozen

    @property
    def image_size(self) -> int:
        """The frames' side in pixels."""
        return self.model.image_size

    @property
    def num_answers(self) -> int:
        """Logits per question."""
        return self.model.config.fusion.answers

    def question_features(
        self, texts: Sequence[str], tokenize: Tokenize
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(Q, rnn_dim)`` LSTM states and ``(Q, hidden)`` question halves of the first
        classifier layer, from the cache where possible (``tokenize`` encodes the others)."""

        def encode(missing: list[str]) -> list[tuple[torch.Tensor, torch.Tensor]]:
            tokens = tokenize(missing)
            with torch.inference_mode():
                states = self.model.encode_questions(tokens.to(self.device))
                first = self.model.classifier.question_half(states)
            return [(states[i].clone(), first[i].clone()) for i in range(len(missing))]

        pairs, missing = self._questions.lookup(texts, encode)
        self._misses += missing
        self._hits += len(texts) - missing
        return torch.stack([p[0] for p in pairs]), torch.stack([p[1] for p in pairs])

    def _to_tensor(self, frames: NDArray[np.uint8]) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(frames)).to(self.device)

    def _maps(self, frames: torch.Tensor) -> torch.Tensor:
        """``(B, H, W, 3)`` uint8 frames -> the folded stem's output (in ``dtype``)."""
        x = frames.permute(0, 3, 1, 2).to(self.dtype).div_(255.0)
        if self.model.coords:
            x = self.model.prepare_images(x.float()).to(self.dtype)
        return self.model.stem(x.contiguous(memory_format=torch.channels_last))

    def frame_features(self, frames: NDArray[np.uint8]) -> torch.Tensor:
        """``(B, F)`` flattened image-branch features of ``(B, H, W, 3)`` uint8 frames (not for
        FiLM models), each frame through the branch at most once while it is in the frame
        cache."""
        with torch.inference_mode():
            if not self._frames.maxsize:
                return self.model.project(self._maps(self._to_tensor(frames)))
            keys = [frame.tobytes() for frame in frames]

            def encode(missing: list[bytes]) -> Sequence[torch.Tensor]:
                index = {k: i for i, k in enumerate(keys)}
                fresh = frames[[index[k] for k in missing]]
                return list(self.model.project(self._maps(self._to_tensor(fresh))))

            rows, _ = self._frames.lookup(keys, encode)
            return torch.stack(rows)

    def logits(
        self, frames: NDArray[np.uint8], texts: Sequence[str], tokenize: Tokenize
    ) -> torch.Tensor:
        """``(B, Q, num_answers)`` float32 logits of question ``texts`` on ``(B, H, W, 3)``
        uint8 frames (checked by the caller)."""
        b = frames.shape[0]
        if not texts:
            return torch.zeros((b, 0, self.num_answers))
        states, first = self.question_features(texts, tokenize)
        with torch.inference_mode():
            if self.model.fusion == "film":
                maps = self._maps(self._to_tensor(frames)).float().contiguous()
                return self.model.classify_grid(maps, states).float()
            image = self.model.readout(self.frame_features(frames), self._refiner_input(frames))
            return self.model.classify_grid(image, states, first).float()

    def positions(self, frames: NDArray[np.uint8]) -> torch.Tensor:
        """``(B, position_outputs)`` outputs of the position head (in ``dtype``), refined by the
        model's glimpse refiner where it has one.

        Raises:
            ValueError: The model has no position head.
        """
        with torch.inference_mode():
            features = self.frame_features(frames)
            if self.model.refiner is None:
                return self.model.locate(features)
            image = self.model.readout(features, self._refiner_input(frames))
            return self.model.classifier_positions(image)

    def _refiner_input(self, frames: NDArray[np.uint8]) -> torch.Tensor | None:
        """The float frames a glimpse refiner samples (None: the model has none)."""
        if self.model.refiner is None:
            return None
        return self._to_tensor(frames).permute(0, 3, 1, 2).float().div_(255.0)

    def cache_info(self) -> CacheInfo:
        """Hits, misses and size of the question cache (per question, not per call)."""
        return CacheInfo(
            self._hits, self._misses, len(self._questions.items), self._questions.maxsize
        )

    def clear_cache(self) -> None:
        """Forget the cached question encodings."""
        self._questions.items.clear()
