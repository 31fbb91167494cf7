"""The CNN+LSTM VQA model, built from a config of parts (:mod:`vqa.model.cnn_lstm`).

Modules: :mod:`~vqa.model.config` (the frozen configs of the parts and their flat checkpoint
form), :mod:`~vqa.model.question` (the LSTM encoder), :mod:`~vqa.model.image` (the conv stem:
flatten or keypoint head), :mod:`~vqa.model.fusion` (FiLM blocks, the classifier MLP),
:mod:`~vqa.model.positions` (the auxiliary position head), :mod:`~vqa.model.cnn_lstm` (the
model), :mod:`~vqa.model.folding` (BatchNorm folding) and :mod:`~vqa.model.inference` (the
answerers' fast path, :meth:`CnnLstm.for_inference`).
"""

from __future__ import annotations

from vqa.model.cnn_lstm import CnnLstm, build_model, count_parameters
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
from vqa.model.folding import fold_batchnorm, fold_stem
from vqa.model.fusion import FiLMBlock, FusionMLP, film_blocks, film_generator
from vqa.model.image import KeypointEncoder, build_stem, conv_block, coordinate_channels
from vqa.model.inference import DTYPES, InferenceModel
from vqa.model.positions import position_head
from vqa.model.question import QuestionEncoder

_coordinate_channels = coordinate_channels  # the name this function had in vqa/model.py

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
