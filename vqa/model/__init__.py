"""The CNN+LSTM VQA model, built from a config of parts (:mod:`vqa.model.cnn_lstm`).

Modules: :mod:`~vqa.model.config` (the frozen configs of the parts and their flat checkpoint
form), :mod:`~vqa.model.question` (the LSTM encoder), :mod:`~vqa.model.image` (the conv stem:
flatten or keypoint head), :mod:`~vqa.model.fusion` (FiLM blocks, the classifier MLP),
:mod:`~vqa.model.positions` (the auxiliary position head), :mod:`~vqa.model.cnn_lstm` (the
model), :mod:`~vqa.model.folding` (BatchNorm folding) and :mod:`~vqa.model.inference` (the
answerers' fast path, :meth:`CnnLstm.for_inference`). The config is imported with the
package; the modules that need torch on first use of one of their names, so
``vqa.model.config`` (and the training config and command line built on it) loads no torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from vqa.model.config import (
    FLAT_NAMES,
    FUSIONS,
    IMAGE_HEADS,
    QUESTION_POOLS,
    FusionConfig,
    ImageConfig,
    ModelConfig,
    PositionConfig,
    QuestionConfig,
)

if TYPE_CHECKING:
    from vqa.model.cnn_lstm import CnnLstm, build_model, count_parameters
    from vqa.model.folding import fold_batchnorm, fold_stem
    from vqa.model.fusion import FiLMBlock, FusionMLP, film_blocks, film_generator
    from vqa.model.image import KeypointEncoder, build_stem, conv_block, coordinate_channels
    from vqa.model.inference import DTYPES, InferenceModel
    from vqa.model.positions import position_head
    from vqa.model.question import QuestionEncoder

_LAZY: dict[str, tuple[str, str]] = {
    **{name: ("cnn_lstm", name) for name in ("CnnLstm", "build_model", "count_parameters")},
    **{name: ("folding", name) for name in ("fold_batchnorm", "fold_stem")},
    **{
        name: ("fusion", name)
        for name in ("FiLMBlock", "FusionMLP", "film_blocks", "film_generator")
    },
    **{
        name: ("image", name)
        for name in ("KeypointEncoder", "build_stem", "conv_block", "coordinate_channels")
    },
    **{name: ("inference", name) for name in ("DTYPES", "InferenceModel")},
    "position_head": ("positions", "position_head"),
    "QuestionEncoder": ("question", "QuestionEncoder"),
    "_coordinate_channels": ("image", "coordinate_channels"),  # its name in vqa/model.py
}
"""The torch modules' names, imported on first use (so the config imports without torch)."""


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module, attribute = _LAZY[name]
    value = getattr(importlib.import_module(f"{__name__}.{module}"), attribute)
    globals()[name] = value
    return value


__all__ = [
    "DTYPES",
    "FLAT_NAMES",
    "FUSIONS",
    "IMAGE_HEADS",
    "QUESTION_POOLS",
    "CnnLstm",
    "FiLMBlock",
    "FusionConfig",
    "FusionMLP",
    "ImageConfig",
    "InferenceModel",
    "KeypointEncoder",
    "ModelConfig",
    "PositionConfig",
    "QuestionConfig",
    "QuestionEncoder",
    "build_model",
    "build_stem",
    "conv_block",
    "coordinate_channels",
    "count_parameters",
    "film_blocks",
    "film_generator",
    "fold_batchnorm",
    "fold_stem",
    "position_head",
]
