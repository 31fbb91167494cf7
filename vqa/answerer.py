"""The learned answerer: a trained CNN+LSTM behind the same interface as the ground truth.

:class:`VQAAnswerer` implements :class:`curiosity.lang.answerer.Answerer`: ``answer(questions,
SceneBatch(frames=(B, H, W, 3) uint8)) -> (B, Q) bool``, so a caller can swap it for
:class:`~curiosity.lang.answerer.GroundTruthAnswerer` (which reads ``positions`` instead; a
caller that fills both fields of the SceneBatch serves either).

Speed: question features do not depend on the frame, so each question's LSTM state -- and its
half of the first classifier layer -- is computed once and kept in an LRU cache keyed by the
question's text (what the model reads). Each call encodes each frame once, with BatchNorm folded
into the convolutions and channels-last memory (the same function up to float rounding), under
``torch.inference_mode``; the B x Q answers are then one broadcast add (a product with
``fusion="product"``) and a small matrix product. ``dtype="bfloat16"`` runs the image branch in
bf16 (faster on CPUs with AMX/AVX-512 bf16, answers may differ on rows at the decision
boundary).
"""

from __future__ import annotations

import copy
from collections import OrderedDict
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from curiosity.lang.answerer import CacheInfo, SceneBatch
from curiosity.lang.question import Question
from vqa.model import CnnLstm, KeypointEncoder
from vqa.vocab import Vocabulary, VocabularyError

DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16}


def fold_batchnorm(block: nn.Sequential) -> nn.Sequential:
    """``conv -> BatchNorm (eval) -> ReLU`` as ``conv' -> ReLU`` (the same function)."""
    conv, norm, relu = block[0], block[1], block[2]
    assert isinstance(conv, nn.Conv2d) and isinstance(norm, nn.BatchNorm2d)
    assert norm.running_mean is not None and norm.running_var is not None  # tracked statistics
    scale = norm.weight / torch.sqrt(norm.running_var + norm.eps)
    # torch annotates these on _ConvNd as tuple[int, ...]; a Conv2d's are pairs
    kernel_size = cast("tuple[int, int]", conv.kernel_size)
    stride = cast("tuple[int, int]", conv.stride)
    padding = cast("str | tuple[int, int]", conv.padding)
    fused = nn.Conv2d(conv.in_channels, conv.out_channels, kernel_size, stride, padding,
                      bias=True)  # fmt: skip
    with torch.no_grad():
        assert fused.bias is not None  # made with bias=True
        fused.weight.copy_(conv.weight * scale[:, None, None, None])
        bias = conv.bias if conv.bias is not None else torch.zeros_like(norm.running_mean)
        fused.bias.copy_((bias - norm.running_mean) * scale + norm.bias)
    return nn.Sequential(fused, relu)


def fold_stem(stem: nn.Module) -> nn.Module:
    """A copy of the model's conv stem (eval mode) with every BatchNorm folded into its conv."""
    stem = copy.deepcopy(stem).eval()
    if isinstance(stem, KeypointEncoder):
        convs = list(stem.convs)
        stem.convs = nn.Sequential(*(fold_batchnorm(nn.Sequential(*convs[i : i + 3]))
                                     for i in range(0, len(convs), 3)))  # fmt: skip
        return stem
    # the other stem is a Sequential of conv blocks (each a Sequential)
    return nn.Sequential(*(fold_batchnorm(b) for b in cast("Iterable[nn.Sequential]", stem)))


def _question_text(question: Question | str) -> str:
    return question if isinstance(question, str) else question.text


class VQAAnswerer:
    """Answers yes/no questions about frames with a trained :class:`~vqa.model.CnnLstm`.

    Args:
        model: The trained model (put in eval mode; not modified).
        vocab: Its question vocabulary.
        device: Where to run.
        dtype: ``"float32"`` (default) or ``"bfloat16"`` for the image branch.
        cache_size: How many question encodings to keep (least recently used first out).
        frame_cache: How many frames' image features to keep, by frame content (0: none).
            Ask & Explore asks about the state after step t and again, with new questions,
            about the same state before step t + 1: with a cache each frame goes through the
            image branch once. Answers are the same as without it.
    """

    requires: frozenset[str] = frozenset({"frames"})

    def __init__(
        self,
        model: CnnLstm,
        vocab: Vocabulary,
        *,
        device: str | torch.device = "cpu",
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
        if len(vocab) != model.kwargs["vocab_size"]:
            raise ValueError(f"the vocabulary has {len(vocab)} tokens; the model expects "
                             f"{model.kwargs['vocab_size']}")  # fmt: skip
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.vocab = vocab
        self.dtype = DTYPES[dtype]
        self.image_size = model.image_size
        self.film = model.fusion == "film"
        self.product = model.fusion == "product"
        stem = fold_stem(model.stem)
        tail = copy.deepcopy(model.proj).eval()
        self._stem = stem.to(self.device, self.dtype).to(memory_format=torch.channels_last)
        self._proj = tail.to(self.device, self.dtype).to(memory_format=torch.channels_last)
        self._image_proj = copy.deepcopy(model.classifier.image_proj).to(self.device, self.dtype)
        self._position_head = (copy.deepcopy(model.position_head).to(self.device, self.dtype)
                               if model.position_head is not None else None)  # fmt: skip
        self._position_features = model.position_features
        self._rest = model.classifier.rest
        self.checkpoint: dict[str, Any] | None = None
        """The loaded checkpoint dict (set by :meth:`from_checkpoint`)."""
        self._maxsize = int(cache_size)
        self._cache: OrderedDict[str, tuple[torch.Tensor, torch.Tensor]] = OrderedDict()
        self._hits = 0
        self._misses = 0
        self._frame_max = int(frame_cache)
        self._frame_cache: OrderedDict[bytes, torch.Tensor] = OrderedDict()

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", threads: int | None = None,
                        *, dtype: str = "float32", cache_size: int = 4096,
                        frame_cache: int = 0) -> VQAAnswerer:  # fmt: skip
        """Load ``best.pt`` (or a run folder holding one).

        Args:
            path: The checkpoint file or run folder.
            device: Where to run.
            threads: If given, ``torch.set_num_threads(threads)`` (process-wide; 1 for RL
                workers that answer one frame at a time).
            dtype: See the class.
            cache_size: See the class.
            frame_cache: See the class.

        Raises:
            CheckpointError: Missing path, not a checkpoint, other format version.
        """
        from vqa.checkpoint import load_checkpoint, model_from_checkpoint

        if threads is not None:
            torch.set_num_threads(int(threads))
        data = load_checkpoint(path)
        model = model_from_checkpoint(data, device)
        answerer = cls(model, Vocabulary.from_json(data["vocab"]), device=device, dtype=dtype,
                       cache_size=cache_size, frame_cache=frame_cache)  # fmt: skip
        answerer.checkpoint = data
        return answerer

    def check_questions(self, questions: Iterable[Question | str]) -> None:
        """Raise :class:`~vqa.vocab.VocabularyError` naming every word of ``questions`` the
        model's vocabulary cannot encode (call before training starts)."""
        missing: dict[str, list[str]] = {}
        for question in questions:
            text = _question_text(question)
            for word in self.vocab.unknown_words(text):
                missing.setdefault(word, []).append(text)
        if missing:
            words = ", ".join(repr(w) for w in missing)
            example = next(iter(missing.values()))[0]
            raise VocabularyError(
                f"the VQA model's vocabulary cannot encode {words} (e.g. in {example!r}); "
                "train it on a dataset of this question language or ask other questions"
            )

    def _encode(self, texts: Sequence[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """``(Q, rnn_dim)`` LSTM states and ``(Q, hidden)`` question halves of the first
        classifier layer, from the cache where possible."""
        missing = [t for t in dict.fromkeys(texts) if t not in self._cache]
        if missing:
            self.check_questions(missing)
            tokens = torch.from_numpy(self.vocab.encode_many(missing).astype(np.int64))
            with torch.inference_mode():
                states = self.model.encode_questions(tokens.to(self.device))
                first = self.model.classifier.q_proj(states)
            for i, text in enumerate(missing):
                self._cache[text] = (states[i].clone(), first[i].clone())
        self._misses += len(missing)
        self._hits += len(texts) - len(missing)
        pairs = [self._cache[t] for t in texts]
        for text in texts:
            self._cache.move_to_end(text)
        while len(self._cache) > self._maxsize:
            self._cache.popitem(last=False)
        return torch.stack([p[0] for p in pairs]), torch.stack([p[1] for p in pairs])

    def _to_tensor(self, array: NDArray[np.uint8]) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(array)).to(self.device)

    def _frame_array(self, scenes: SceneBatch) -> NDArray[np.uint8]:
        """The checked ``(B, H, W, 3)`` uint8 frames of ``scenes``."""
        frames = scenes.frames
        if frames is None:
            raise ValueError("VQAAnswerer needs scenes.frames ((B, H, W, 3) uint8 images); got a "
                             "SceneBatch without frames")  # fmt: skip
        array = np.asarray(frames)
        if array.ndim == 3:
            array = array[None]
        if array.dtype != np.uint8:
            raise ValueError(f"frames must be uint8 RGB images, got dtype {array.dtype}")
        if array.ndim != 4 or array.shape[3] != 3:
            raise ValueError(f"frames must be (B, H, W, 3), got shape {array.shape}")
        if array.shape[1:3] != (self.image_size, self.image_size):
            raise ValueError(
                f"the VQA model was trained on {self.image_size}x{self.image_size} frames, got "
                f"{array.shape[1]}x{array.shape[2]}"
            )
        return array

    def logits(self, questions: Sequence[Question | str], scenes: SceneBatch) -> torch.Tensor:
        """``(B, Q, num_answers)`` float32 logits (0 = no, 1 = yes)."""
        array = self._frame_array(scenes)
        b, q = array.shape[0], len(questions)
        if q == 0:
            return torch.zeros((b, 0, self.model.kwargs["num_answers"]))
        states, first = self._encode([_question_text(x) for x in questions])
        with torch.inference_mode():
            if self.film:
                x = self._stem_features(self._to_tensor(array))
                rows = torch.arange(b, device=self.device).repeat_interleave(q)
                out = self.model.classify(x.float().contiguous(), states.repeat(b, 1), rows)
                return out.view(b, q, -1).float()
            image = self._image_features(array)
            if self._position_features:  # append the predicted positions
                assert self._position_head is not None  # position features need the head
                image = torch.cat([image, self._position_head(image)], dim=1)
            image = self._image_proj(image).float()
            if self.product:
                hidden = image[:, None, :] * first[None, :, :]
            else:
                hidden = image[:, None, :] + first[None, :, :]
            return self._rest(hidden).float()

    def _image_features(self, array: NDArray[np.uint8]) -> torch.Tensor:
        """``(B, F)`` flattened image-branch features of checked uint8 frames (the non-FiLM
        models), each frame through the branch at most once while it is in the frame cache."""
        if not self._frame_max:
            return self._proj(self._stem_features(self._to_tensor(array))).flatten(1)
        keys = [frame.tobytes() for frame in array]
        missing = list(dict.fromkeys(k for k in keys if k not in self._frame_cache))
        if missing:
            index = {k: i for i, k in enumerate(keys)}
            fresh = array[[index[k] for k in missing]]
            features = self._proj(self._stem_features(self._to_tensor(fresh))).flatten(1)
            for key, row in zip(missing, features, strict=True):
                self._frame_cache[key] = row
        for key in keys:
            self._frame_cache.move_to_end(key)
        out = torch.stack([self._frame_cache[k] for k in keys])
        while len(self._frame_cache) > self._frame_max:
            self._frame_cache.popitem(last=False)
        return out

    def _stem_features(self, frames: torch.Tensor) -> torch.Tensor:
        x = frames.permute(0, 3, 1, 2).to(self.dtype).div_(255.0)
        if self.model.coords:
            x = self.model.prepare_images(x.float()).to(self.dtype)
        return self._stem(x.contiguous(memory_format=torch.channels_last))

    def positions(self, scenes: SceneBatch) -> NDArray[np.float64]:
        """``(B, N, 2)`` table (x, y) of the objects, predicted by the position head.

        Raises:
            ValueError: The model has no position head (trained without ``--aux-positions``),
                or bad frames.
        """
        if self._position_head is None:
            raise ValueError("this VQA model has no position head (it was trained without "
                             "--aux-positions)")  # fmt: skip
        array = self._frame_array(scenes)
        with torch.inference_mode():
            out = self._position_head(self._image_features(array)).double()
        return out.view(array.shape[0], -1, 2).cpu().numpy()

    def probabilities(
        self, questions: Sequence[Question | str], scenes: SceneBatch
    ) -> NDArray[np.float32]:
        """``(B, Q)`` probability of "yes"."""
        return self.logits(questions, scenes).softmax(-1)[..., 1].cpu().numpy()

    def answer(self, questions: Sequence[Question | str], scenes: SceneBatch) -> NDArray[np.bool_]:
        """``(B, Q)`` answers; a ``(H, W, 3)`` frame counts as ``B = 1``.

        Raises:
            ValueError: No frames, frames not uint8 ``(B, H, W, 3)`` or of another size than
                the model's.
            VocabularyError: A question has words the model cannot encode.
        """
        logits = self.logits(questions, scenes)
        return (logits[..., 1] > logits[..., 0]).cpu().numpy()

    def cache_info(self) -> CacheInfo:
        """Hits, misses and size of the question cache (per question, not per call)."""
        return CacheInfo(self._hits, self._misses, len(self._cache), self._maxsize)

    def clear_cache(self) -> None:
        """Forget the cached question encodings."""
        self._cache.clear()


class PositionAnswerer:
    """Learned perception, exact reasoning: the question executor on predicted positions.

    The frames go through a trained model's image branch and position head (the auxiliary head
    of ``ane train-vqa --aux-positions``); the questions are answered by
    :class:`~curiosity.lang.answerer.GroundTruthAnswerer` on those positions, so only the
    perception is learned (as in neuro-symbolic VQA). Same interface as the other answerers:
    ``requires = {"frames"}``, ``answer(questions, SceneBatch(frames=...)) -> (B, Q) bool``.

    Args:
        answerer: A :class:`VQAAnswerer` whose model has a position head.

    Raises:
        ValueError: The model has no position head.
    """

    requires: frozenset[str] = frozenset({"frames"})

    def __init__(self, answerer: VQAAnswerer) -> None:
        from curiosity.lang.answerer import GroundTruthAnswerer

        if answerer.model.position_head is None:
            raise ValueError("this VQA model has no position head (it was trained without "
                             "--aux-positions)")  # fmt: skip
        self.vqa = answerer
        self.executor = GroundTruthAnswerer()

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", threads: int | None = None,
                        *, frame_cache: int = 0) -> PositionAnswerer:  # fmt: skip
        """Load ``best.pt`` (or its run folder); see :meth:`VQAAnswerer.from_checkpoint`."""
        return cls(VQAAnswerer.from_checkpoint(path, device, threads, frame_cache=frame_cache))

    def answer(self, questions: Sequence[Question | str], scenes: SceneBatch) -> NDArray[np.bool_]:
        """``(B, Q)`` answers on the predicted positions (texts are parsed first)."""
        from curiosity.lang.parser import parse_question

        parsed = [q if isinstance(q, Question) else parse_question(q) for q in questions]
        positions = self.vqa.positions(scenes)
        if not parsed:
            return np.zeros((positions.shape[0], 0), dtype=bool)
        return self.executor.answer(parsed, SceneBatch(positions=positions))
