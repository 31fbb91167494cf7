"""The learned answerer: a trained CNN+LSTM behind the same interface as the ground truth.

:class:`VQAAnswerer` implements :class:`curiosity.lang.answerer.Answerer`: ``answer(questions,
SceneBatch(frames=(B, H, W, 3) uint8)) -> (B, Q) bool``, so a caller can swap it for
:class:`~curiosity.lang.answerer.GroundTruthAnswerer` (which reads ``positions`` instead; a
caller that fills both fields of the SceneBatch serves either).

The computation is the model's own inference path (:meth:`vqa.model.CnnLstm.for_inference`:
BatchNorm folded, question encodings and frame features cached, an optional bf16 image
branch); the answerer adds the vocabulary (question text -> tokens, with errors that name the
unknown words) and the checks of the frames.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from curiosity.errors import InputError
from curiosity.lang.answerer import CacheInfo, SceneBatch
from curiosity.lang.question import Question
from vqa.model import CnnLstm
from vqa.vocab import Vocabulary, VocabularyError


def _question_text(question: Question | str) -> str:
    return question if isinstance(question, str) else question.text


class VQAAnswerer:
    """Answers yes/no questions about frames with a trained :class:`~vqa.model.CnnLstm`.

    Args:
        model: The trained model (put in eval mode on ``device``; answers come from its
            frozen inference copy, :attr:`inference`).
        vocab: Its question vocabulary.
        device: Where to run.
        dtype: The image branch's dtype (:class:`~vqa.model.inference.InferenceModel`).
        cache_size: Question encodings kept (:class:`~vqa.model.inference.InferenceModel`).
        frame_cache: Frames' image features kept, by content (0: none; see
            :class:`~vqa.model.inference.InferenceModel`).

    Raises:
        ValueError: A bad ``dtype``, ``cache_size`` or ``frame_cache``.
        InputError: A vocabulary of another size than the model's.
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
        vocab_size = model.config.question.vocab_size
        if len(vocab) != vocab_size:  # checked before the model is copied and folded
            raise InputError(
                f"the vocabulary has {len(vocab)} tokens; the model expects {vocab_size}"
            )
        self.device = torch.device(device)
        self.inference = model.for_inference(
            device=self.device, dtype=dtype, cache_size=cache_size, frame_cache=frame_cache
        )
        """The model's fast path (:class:`~vqa.model.InferenceModel`): caches, folded copy."""
        self.model = model.to(self.device).eval()
        self.vocab = vocab
        self.dtype = self.inference.dtype
        self.image_size = model.image_size
        self.checkpoint: dict[str, Any] | None = None
        """The loaded checkpoint dict (set by :meth:`from_checkpoint`)."""

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        device: str = "cpu",
        threads: int | None = None,
        *,
        dtype: str = "float32",
        cache_size: int = 4096,
        frame_cache: int = 0,
    ) -> VQAAnswerer:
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
        from vqa.training.checkpoint import load_checkpoint, model_from_checkpoint

        if threads is not None:
            torch.set_num_threads(int(threads))
        data = load_checkpoint(path)
        model = model_from_checkpoint(data, device)
        answerer = cls(
            model,
            Vocabulary.from_json(data["vocab"]),
            device=device,
            dtype=dtype,
            cache_size=cache_size,
            frame_cache=frame_cache,
        )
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

    def _tokens(self, texts: list[str]) -> torch.Tensor:
        """Checked ``(R, L)`` int64 tokens of question texts."""
        self.check_questions(texts)
        return torch.from_numpy(self.vocab.encode_many(texts).astype(np.int64))

    def _frame_array(self, scenes: SceneBatch) -> NDArray[np.uint8]:
        """The checked ``(B, H, W, 3)`` uint8 frames of ``scenes``."""
        frames = scenes.frames
        if frames is None:
            raise ValueError(
                "VQAAnswerer needs scenes.frames ((B, H, W, 3) uint8 images); got a "
                "SceneBatch without frames"
            )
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
        texts = [_question_text(x) for x in questions]
        return self.inference.logits(array, texts, self._tokens)

    def positions(self, scenes: SceneBatch) -> NDArray[np.float64]:
        """``(B, N, 2)`` table (x, y) of the objects, predicted by the position head.

        Raises:
            ValueError: The model has no position head (trained without ``--aux-positions``),
                or bad frames.
        """
        if self.model.position_head is None:
            raise ValueError(
                "this VQA model has no position head (it was trained without --aux-positions)"
            )
        array = self._frame_array(scenes)
        out = self.inference.positions(array).double()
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
        return self.inference.cache_info()

    def clear_cache(self) -> None:
        """Forget the cached question encodings."""
        self.inference.clear_cache()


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
            raise ValueError(
                "this VQA model has no position head (it was trained without --aux-positions)"
            )
        self.vqa = answerer
        self.executor = GroundTruthAnswerer()

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        device: str = "cpu",
        threads: int | None = None,
        *,
        frame_cache: int = 0,
    ) -> PositionAnswerer:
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
