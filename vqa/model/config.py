"""The VQA model's configuration: one frozen dataclass per part, and their flat checkpoint form.

A :class:`ModelConfig` is four parts -- :class:`QuestionConfig` (the LSTM encoder),
:class:`ImageConfig` (the conv image branch), :class:`FusionConfig` (how the question meets
the image, and the classifier) and :class:`PositionConfig` (the auxiliary position head) --
each validated on construction, the checks that span parts in :class:`ModelConfig` itself.

Checkpoints store the flat keyword arguments of :class:`~vqa.model.CnnLstm`
(``model_kwargs``: ``vocab_size``, ``image_size``, ..., ``num_answers``);
:meth:`ModelConfig.to_kwargs` and :meth:`ModelConfig.from_kwargs` convert, and
:data:`FLAT_NAMES` is the one table of which flat name is which part's field. The same flat
names are the model's fields of a training configuration (:data:`CHOSEN_NAMES`, in
``vqa.training.config.TrainConfig``) and its ``ane train-vqa`` flags (generated from the parts'
fields); the others, :data:`DATA_NAMES`, come from the dataset. The parts' fields are the one
place where the model's options, their defaults, documentation and checks are written. This
module itself uses no torch.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from curiosity.errors import InputError

FUSIONS: tuple[str, ...] = ("concat", "film", "product", "relational")
IMAGE_HEADS: tuple[str, ...] = ("flatten", "keypoints")
QUESTION_POOLS: tuple[str, ...] = ("last", "max")

_KEYPOINT_HEAD_NEEDS = (
    "the keypoint head needs an even image size, keypoints >= 1 and concat or product fusion"
)


def _set(obj: object, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)  # normalising a frozen dataclass's own field


def _at_least_one(values: Mapping[str, Any]) -> None:
    """Raise for the first of ``values`` (flat name -> size) below 1."""
    for name, value in values.items():
        if int(value) < 1:
            raise InputError(f"{name} must be at least 1, got {value}")


@dataclass(frozen=True)
class QuestionConfig:
    """The question encoder: clevr-iep's ``LstmEncoder`` (embedding -> LSTM)."""

    vocab_size: int
    """Question vocabulary size (``<NULL>`` = 0)."""
    wordvec_dim: int = 300
    """Word embedding size (clevr-iep: 300)."""
    rnn_dim: int = 256
    """LSTM hidden size (256)."""
    rnn_layers: int = 2
    """LSTM layers (2)."""
    rnn_dropout: float = 0.0
    """Dropout between LSTM layers (0)."""
    forget_bias: float = 0.0
    """Initial forget-gate bias of the LSTM (0: PyTorch's default init)."""
    pool: Literal["last", "max"] = "last"
    """``last``: the top LSTM layer's output at the last non-NULL token (clevr-iep); ``max``:
    the element-wise max of its outputs over the question."""

    def __post_init__(self) -> None:
        _at_least_one(
            {
                "wordvec_dim": self.wordvec_dim,
                "rnn_dim": self.rnn_dim,
                "rnn_layers": self.rnn_layers,
            }
        )
        if self.pool not in QUESTION_POOLS:
            raise InputError(
                f"unknown question pooling {self.pool!r}; expected one of {QUESTION_POOLS}"
            )
        for name in ("vocab_size", "wordvec_dim", "rnn_dim", "rnn_layers"):
            _set(self, name, int(getattr(self, name)))
        _set(self, "rnn_dropout", float(self.rnn_dropout))
        _set(self, "forget_bias", float(self.forget_bias))


@dataclass(frozen=True)
class ImageConfig:
    """The image branch, trained from pixels."""

    size: int = 64
    """Square input resolution in pixels (a power of two >= ``2**layers`` for ``flatten``)."""
    head: Literal["flatten", "keypoints"] = "flatten"
    """``flatten`` (the baseline: conv blocks, projection, flattened) or ``keypoints``
    (spatial soft-argmax)."""
    layers: int = 4
    """Conv blocks (4: 64 -> 4 pixels with the flatten head)."""
    channels: int = 128
    """Channels of each conv block (128)."""
    proj_dim: int = 512
    """Channels of the 1x1 projection of the flatten head (512); 0 skips it."""
    keypoints: int = 16
    """Heat maps of the keypoint head (16)."""
    coords: bool = False
    """Append x/y coordinate channels to the image input."""

    def __post_init__(self) -> None:
        _at_least_one({"cnn_layers": self.layers, "cnn_channels": self.channels})
        if self.head not in IMAGE_HEADS:
            raise InputError(f"unknown image head {self.head!r}; expected one of {IMAGE_HEADS}")
        size, layers = int(self.size), int(self.layers)
        if self.head == "flatten" and (size % (2**layers) or size < 2**layers):
            raise InputError(f"image size {self.size} is not divisible by 2**{self.layers}")
        if self.head == "keypoints" and (size % 2 or self.keypoints < 1):
            raise InputError(_KEYPOINT_HEAD_NEEDS)
        for name in ("size", "layers", "channels", "proj_dim", "keypoints"):
            _set(self, name, int(getattr(self, name)))
        _set(self, "coords", bool(self.coords))

    @property
    def in_channels(self) -> int:
        """Channels of the prepared input: RGB, plus x and y with ``coords``."""
        return 3 + (2 if self.coords else 0)


@dataclass(frozen=True)
class FusionConfig:
    """How the question meets the image, and the classifier MLP after it."""

    kind: Literal["concat", "film", "product", "relational"] = "concat"
    """``concat`` (the baseline), ``film`` (the question modulates the last conv blocks),
    ``product`` (Hadamard product of the question and image projections) or ``relational``
    (a learned parser and pair-relation module on the predicted positions,
    :mod:`vqa.model.relational`; needs ``position_features``)."""
    film_layers: int = 1
    """With ``film``: how many of the last conv blocks the question modulates."""
    fc_dims: tuple[int, ...] = (1024,)
    """Hidden sizes of the classifier MLP ((1024,)); with ``relational``, of the pair-relation
    MLP."""
    dropout: float = 0.0
    """Dropout before each hidden layer of the MLP (0)."""
    answers: int = 2
    """Logits (2: no, yes)."""

    def __post_init__(self) -> None:
        if self.kind not in FUSIONS:
            raise InputError(f"unknown fusion {self.kind!r}; expected one of {FUSIONS}")
        _set(self, "film_layers", int(self.film_layers))
        _set(self, "fc_dims", tuple(int(d) for d in self.fc_dims))
        _set(self, "dropout", float(self.dropout))
        _set(self, "answers", int(self.answers))

    @property
    def modulated_layers(self) -> int:
        """Conv blocks the question modulates: ``film_layers`` with FiLM, else 0."""
        return self.film_layers if self.kind == "film" else 0


@dataclass(frozen=True)
class PositionConfig:
    """The auxiliary head predicting the objects' table positions from per-frame features."""

    outputs: int = 0
    """Outputs of the position head (0: none; ``2 * objects``)."""
    hidden: tuple[int, ...] = ()
    """Hidden sizes of the position head (empty: one Linear layer)."""
    features: bool = False
    """Append the head's outputs to the image features the classifier sees (needs the head:
    in training, ``aux_positions`` > 0)."""
    detach: bool = False
    """With ``position_features``: append them without gradient, so only the auxiliary loss
    trains the position head."""
    refine: int = 0
    """Side in pixels of the glimpse that refines each predicted position (0: no refiner;
    :mod:`vqa.model.refine`; odd, needs ``position_features``); the classifier then reads the
    refined positions."""
    camera: tuple[float, ...] = ()
    """With ``refine``: the camera's plane homography (9 numbers, row-major), table (x, y) of
    the object centres -> normalised image coordinates."""

    def __post_init__(self) -> None:
        for name, value in (("position_features", self.features), ("position_hidden", self.hidden)):
            if value and not self.outputs:
                raise InputError(f"{name} needs a position head (position_outputs > 0)")
        if any(int(d) < 1 for d in self.hidden):
            raise InputError(f"position_hidden sizes must be at least 1, got {list(self.hidden)}")
        if self.refine and not (self.features and self.outputs % 2 == 0):
            raise InputError(
                "position_refine refines the positions the classifier reads: it "
                "needs position_features (and (x, y) outputs)"
            )
        if self.refine and (self.refine < 3 or self.refine % 2 == 0):
            raise InputError(f"position_refine must be odd and at least 3, got {self.refine}")
        if self.refine and len(self.camera) != 9:
            raise InputError("position_refine needs the camera's homography (9 numbers)")
        _set(self, "refine", int(self.refine))
        _set(self, "camera", tuple(float(c) for c in self.camera))
        _set(self, "outputs", int(self.outputs))
        _set(self, "hidden", tuple(int(d) for d in self.hidden))
        _set(self, "features", bool(self.features))
        _set(self, "detach", bool(self.detach))


@dataclass(frozen=True)
class ModelConfig:
    """The CNN+LSTM VQA model: its four parts (defaults: clevr-iep's baseline)."""

    question: QuestionConfig
    """The question encoder (the only part without defaults: it needs the vocabulary size)."""
    image: ImageConfig = field(default_factory=ImageConfig)
    """The image branch."""
    fusion: FusionConfig = field(default_factory=FusionConfig)
    """Fusion and classifier."""
    positions: PositionConfig = field(default_factory=PositionConfig)
    """The auxiliary position head."""

    def __post_init__(self) -> None:
        if self.image.head == "keypoints" and self.fusion.kind == "film":
            raise InputError(_KEYPOINT_HEAD_NEEDS)
        layers = self.image.layers
        if self.fusion.kind == "film" and not 1 <= self.fusion.film_layers <= layers:
            raise InputError(f"film_layers must be in 1..{layers}, got {self.fusion.film_layers}")
        if self.positions.outputs and self.fusion.kind == "film":
            raise InputError("the position head needs per-frame image features (not FiLM fusion)")
        if self.fusion.kind == "relational" and not (
            self.positions.features and self.positions.outputs % 2 == 0
        ):
            raise InputError(
                "relational fusion answers from the predicted positions: it needs "
                "position_features (and an even number of position outputs)"
            )

    def to_kwargs(self) -> dict[str, Any]:
        """The flat :class:`~vqa.model.CnnLstm` keyword arguments (plain types, tuples as
        lists), in the order of :data:`FLAT_NAMES`: what a checkpoint stores."""
        out: dict[str, Any] = {}
        for flat, (part, name) in FLAT_NAMES.items():
            value = getattr(getattr(self, part), name)
            out[flat] = list(value) if isinstance(value, tuple) else value
        return out

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any]) -> ModelConfig:
        """The config of flat keyword arguments (a checkpoint's ``model_kwargs``; missing
        ones take their defaults, ``vocab_size`` is required).

        Raises:
            TypeError: An unknown argument, or no ``vocab_size``.
            InputError: An invalid combination (see the parts).
        """
        unknown = [k for k in kwargs if k not in FLAT_NAMES]
        if unknown:
            raise TypeError(f"unknown model arguments: {', '.join(map(repr, unknown))}")
        if "vocab_size" not in kwargs:
            raise TypeError("the model arguments need vocab_size")
        parts: dict[str, dict[str, Any]] = {part: {} for part in PARTS}
        for flat, value in kwargs.items():
            part, name = FLAT_NAMES[flat]
            parts[part][name] = value
        # Built in the order the constructor used to check them: fusion, image, positions.
        fusion = FusionConfig(**parts["fusion"])
        image = ImageConfig(**parts["image"])
        positions = PositionConfig(**parts["positions"])
        return cls(QuestionConfig(**parts["question"]), image, fusion, positions)


FLAT_NAMES: dict[str, tuple[str, str]] = {
    "vocab_size": ("question", "vocab_size"),
    "image_size": ("image", "size"),
    "wordvec_dim": ("question", "wordvec_dim"),
    "rnn_dim": ("question", "rnn_dim"),
    "rnn_layers": ("question", "rnn_layers"),
    "rnn_dropout": ("question", "rnn_dropout"),
    "rnn_forget_bias": ("question", "forget_bias"),
    "question_pool": ("question", "pool"),
    "cnn_layers": ("image", "layers"),
    "cnn_channels": ("image", "channels"),
    "cnn_proj_dim": ("image", "proj_dim"),
    "image_head": ("image", "head"),
    "keypoints": ("image", "keypoints"),
    "position_outputs": ("positions", "outputs"),
    "position_hidden": ("positions", "hidden"),
    "position_features": ("positions", "features"),
    "position_detach": ("positions", "detach"),
    "position_refine": ("positions", "refine"),
    "position_camera": ("positions", "camera"),
    "coords": ("image", "coords"),
    "fusion": ("fusion", "kind"),
    "film_layers": ("fusion", "film_layers"),
    "fc_dims": ("fusion", "fc_dims"),
    "classifier_dropout": ("fusion", "dropout"),
    "num_answers": ("fusion", "answers"),
}
"""Flat keyword argument -> (part, field): the checkpoint form of a :class:`ModelConfig`."""

DATA_NAMES: tuple[str, ...] = (
    "vocab_size",
    "image_size",
    "position_outputs",
    "position_camera",
    "num_answers",
)
"""The flat arguments a training run takes from its dataset and the camera (the vocabulary, the
frame size, two outputs per object, the plane homography, yes/no), not from its configuration."""

CHOSEN_NAMES: tuple[str, ...] = tuple(name for name in FLAT_NAMES if name not in DATA_NAMES)
"""The flat arguments a training configuration chooses: the model's fields of
``vqa.training.config.TrainConfig`` and its ``ane train-vqa`` flags, in :data:`FLAT_NAMES`'
order."""

PARTS: dict[str, type] = {
    "question": QuestionConfig,
    "image": ImageConfig,
    "fusion": FusionConfig,
    "positions": PositionConfig,
}
"""Part name (a field of :class:`ModelConfig`) -> its config class."""


def flat_field(name: str) -> tuple[type, dataclasses.Field[Any]]:
    """The part class and the dataclass field behind a flat argument (:data:`FLAT_NAMES`)."""
    part, attribute = FLAT_NAMES[name]
    cls = PARTS[part]
    return cls, next(f for f in dataclasses.fields(cls) if f.name == attribute)


def flat_defaults(names: Iterable[str] = CHOSEN_NAMES) -> dict[str, Any]:
    """Each flat argument's default (its part's), in plain types (tuples as lists).

    Example:
        >>> flat_defaults(["cnn_layers", "fc_dims"])
        {'cnn_layers': 4, 'fc_dims': [1024]}
    """
    out: dict[str, Any] = {}
    for name in names:
        default = flat_field(name)[1].default
        out[name] = list(default) if isinstance(default, tuple) else default
    return out
